#!/usr/bin/env bash
# deps.sh: install (Debian packages) and build what vsmsync needs; sourced by paper.sh,
# test.sh and .ci/run, or run directly. Installs only what is missing; needs root for apt-get.
#   launch_scripts/deps.sh [BUILD_DIR] [extra cmake args...]

VSM_PACKAGES=(build-essential cmake pkg-config cyclonedds-dev cyclonedds-tools fastddsgen libcjson-dev libmicrohttpd-dev
  libgsl-dev gnuplot-nox iproute2 procps)

# Only the test suite needs these (test_web drives a real browser; the oracles of test_grid_oracle,
# test_analyze_laws and test_node_types are numpy/scipy under Debian's /usr/bin/python3);
# test.sh installs them and carries on without them (those tests then skip, saying why).
VSM_TEST_PACKAGES=(chromium chromium-driver python3-numpy python3-scipy)

vsm_missing_packages() {
  local p missing=()
  for p in "${@:-${VSM_PACKAGES[@]}}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep 'install ok installed' >/dev/null || missing+=("$p")
  done
  echo "${missing[@]:-}"
}

# vsm_install_deps [PACKAGE...]: the missing ones of those (default VSM_PACKAGES)
vsm_install_deps() {
  local missing
  missing=$(vsm_missing_packages "$@")
  [[ -n $missing ]] || return 0
  if ! command -v apt-get >/dev/null; then
    echo "deps.sh: error: missing packages ($missing) and no apt-get to install them" >&2
    return 1
  fi
  local sudo=()
  if [[ $(id -u) -ne 0 ]]; then
    command -v sudo >/dev/null || {
      echo "deps.sh: error: missing packages ($missing); run as root or install them: apt-get install $missing" >&2
      return 1
    }
    sudo=(sudo)
  fi
  echo "deps.sh: installing $missing" >&2
  # shellcheck disable=SC2086  # word splitting of the package list is intended
  "${sudo[@]}" apt-get update -qq && DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq $missing >&2
}

vsm_build() {
  local src=$1 build=$2
  shift 2
  cmake -S "$src" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo "$@" >/dev/null &&
    cmake --build "$build" -j"$(nproc)" >/dev/null
}

if [[ ${BASH_SOURCE[0]} == "$0" ]]; then
  set -euo pipefail
  repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
  vsm_install_deps
  build=${1:-$repo/build}
  shift || true
  vsm_build "$repo" "$build" "$@"
fi
