#!/usr/bin/env bash
# test.sh: set up a machine (Debian packages), build, and run the whole test suite with ctest:
# unit tests and the multi-process integration tests that use the real launch scripts.
#   launch_scripts/test.sh [--sanitize] [ctest args...]
# --sanitize builds a separate tree with -fsanitize=address,undefined and runs the suite there.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
# shellcheck source=launch_scripts/deps.sh
source "$here/deps.sh"
build=${VSM_BUILD_DIR:-$repo/build}
extra=()
if [[ ${1:-} == --sanitize ]]; then
  build=${VSM_ASAN_BUILD_DIR:-$repo/build-asan}
  extra=(-DVSM_SANITIZE=ON)
  shift
fi
vsm_install_deps
vsm_install_deps "${VSM_TEST_PACKAGES[@]}" ||
  echo "test.sh: ${VSM_TEST_PACKAGES[*]} not installed: test_web and the numpy oracles skip" >&2
vsm_build "$repo" "$build" "${extra[@]}"
cd "$build"
ctest --output-on-failure -j2 "$@"
