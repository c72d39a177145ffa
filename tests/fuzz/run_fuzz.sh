#!/usr/bin/env bash
# run_fuzz.sh: build a fuzz target with clang and fuzz it for a bounded time.
#
#   tests/fuzz/run_fuzz.sh [SECONDS] [--target scenario|case] [--build DIR] [--jobs N]
#                          [--update-corpus] [--keep]
#
#   SECONDS          total fuzzing time (default 60)
#   --target T       scenario (default): fuzz_scenario.c, the scenario loader; corpus
#                    tests/data/fuzz/corpus, crashers tests/data/fuzz/crashers.
#                    case: fuzz_case.c, the MATPOWER case reader and the grid reduction;
#                    tests/data/fuzz/case_corpus and case_crashers, seeds also cases/*.m and
#                    tests/data/grid/*.m, dictionary case.dict
#   --build DIR      where the fuzzer binary goes (default <repo>/build-fuzz)
#   --jobs N         N > 1: libFuzzer fork mode with N workers, going on after crashes,
#                    timeouts and OOMs; 1 (default): one process, stops at the first finding
#   --update-corpus  afterwards minimise (-merge=1 -use_counters=0: by edge coverage, to
#                    keep it small) the run's corpus back into
#                    tests/data/fuzz/corpus (hand-made seed-* files are always kept; copies
#                    of the repository's seed files are not: the build copies those)
#   --keep           keep the scratch directory (printed) instead of removing it
#
# The run uses a scratch copy of the target's corpus plus the repository's files of its kind
# (scenarios/*.json, tests/data/scenarios/*.json; or cases/*.m, tests/data/grid/*.m) as
# seeds, with the target's dictionary.
# Every crash, timeout, leak or OOM is minimised (-minimize_crash=1) and copied to
# tests/data/fuzz/crashers/<kind>-<sha1> (unless that exact input is already kept) and its
# sanitizer summary printed. Exit status: 0 no finding, 1 findings, 2 usage or build error.
# Environment: CC (default clang), FUZZ_EXTRA_ARGS (more libFuzzer flags).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
src=$(cd "$here/../.." && pwd)
secs=60
build="$src/build-fuzz"
jobs=1
update=0
keep=0
target=scenario

usage() {
  sed -n '2,25p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

while [ $# -gt 0 ]; do
  case "$1" in
    --build) [ $# -ge 2 ] || usage; build=$2; shift 2 ;;
    --build=*) build=${1#--build=}; shift ;;
    --jobs) [ $# -ge 2 ] || usage; jobs=$2; shift 2 ;;
    --jobs=*) jobs=${1#--jobs=}; shift ;;
    --update-corpus) update=1; shift ;;
    --keep) keep=1; shift ;;
    --target) [ $# -ge 2 ] || usage; target=$2; shift 2 ;;
    --target=*) target=${1#--target=}; shift ;;
    -h|--help) usage ;;
    *[!0-9]*|'') echo "run_fuzz.sh: unknown argument '$1'" >&2; usage ;;
    *) secs=$1; shift ;;
  esac
done
case "$jobs" in ''|*[!0-9]*|0) echo "run_fuzz.sh: --jobs needs a positive integer" >&2; exit 2 ;; esac
[ "$secs" -ge 1 ] || { echo "run_fuzz.sh: SECONDS must be >= 1" >&2; exit 2; }

cc=${CC:-clang}
mkdir -p "$build"
shopt -s nullglob
case "$target" in
  scenario)
    bin="$build/fuzz_scenario"
    corpus_dir="$src/tests/data/fuzz/corpus"
    crash_dir="$src/tests/data/fuzz/crashers"
    dict="$here/scenario.dict"
    seed_globs=("$src"/scenarios/*.json "$src"/tests/data/scenarios/*.json)
    # the laws (nodes[].type): every numerics/vsm_law*.c, so a new law needs no edit here
    laws=()
    for f in "$src"/numerics/vsm_law*.c; do laws+=("numerics/${f##*/}"); done
    sources=(core/vsm_scenario.c core/vsm_plan.c core/vsm_events.c core/vsm_file.c
      numerics/vsm_status.c numerics/vsm_model.c "${laws[@]}" numerics/vsm_rk4.c
      numerics/vsm_network.c numerics/vsm_equilibrium.c numerics/vsm_metrics.c
      numerics/vsm_delay.c numerics/vsm_histo.c tests/fuzz/fuzz_scenario.c)
    ;;
  case)
    bin="$build/fuzz_case"
    corpus_dir="$src/tests/data/fuzz/case_corpus"
    crash_dir="$src/tests/data/fuzz/case_crashers"
    dict="$here/case.dict"
    seed_globs=("$src"/cases/*.m "$src"/tests/data/grid/*.m)
    sources=(core/vsm_matpower.c core/vsm_dyn.c core/vsm_case.c core/vsm_file.c
      numerics/vsm_grid.c numerics/vsm_status.c tests/fuzz/fuzz_case.c)
    ;;
  *) echo "run_fuzz.sh: --target must be scenario or case (got '$target')" >&2; exit 2 ;;
esac
mkdir -p "$corpus_dir" "$crash_dir"

# --- build ---------------------------------------------------------------------------------
echo "run_fuzz: building $bin with $cc"
(
  cd "$src"
  "$cc" -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined \
    -fno-sanitize-recover=undefined -D_POSIX_C_SOURCE=200809L -Inumerics -Icore \
    "${sources[@]}" -lcjson -lgsl -lgslcblas -lm -o "$bin"
) || { echo "run_fuzz: build failed" >&2; exit 2; }

# --- scratch corpus ------------------------------------------------------------------------
work=$(mktemp -d "${TMPDIR:-/tmp}/vsm-fuzz.XXXXXX")
# shellcheck disable=SC2317 # called by the EXIT trap
cleanup() { if [ "$keep" = 1 ]; then echo "run_fuzz: scratch kept in $work"; else rm -rf "$work"; fi; }
trap cleanup EXIT
mkdir -p "$work/corpus" "$work/artifacts" "$work/min"
shopt -s nullglob
for f in "$corpus_dir"/* "${seed_globs[@]}"; do
  cp -- "$f" "$work/corpus/"
done
seeds=("$work"/corpus/*)
echo "run_fuzz: ${#seeds[@]} seed inputs, fuzzing for ${secs}s (jobs $jobs)"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
flags=(-max_total_time="$secs" -max_len=65536 -timeout=5 -rss_limit_mb=2048 -dict="$dict"
       -artifact_prefix="$work/artifacts/" -print_final_stats=1 -use_value_profile=1)
if [ "$jobs" -gt 1 ]; then
  flags+=(-fork="$jobs" -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1)
fi
# shellcheck disable=SC2206 # word splitting of the extra flags is intended
flags+=(${FUZZ_EXTRA_ARGS:-})

set +e
(cd "$work" && "$bin" "${flags[@]}" "$work/corpus") >"$work/fuzz.log" 2>&1
fuzz_rc=$?
set -e

# --- report --------------------------------------------------------------------------------
done_line=$(grep -E '^#[0-9]+[[:space:]]+(DONE|INITED|pulse|NEW|REDUCE)' "$work/fuzz.log" | tail -n 1 || true)
echo "run_fuzz: libFuzzer exit status $fuzz_rc"
[ -n "$done_line" ] && echo "run_fuzz: last status: $done_line"
grep -E '^stat::(number_of_executed_units|average_exec_per_sec|new_units_added|peak_rss_mb)' \
  "$work/fuzz.log" | sed 's/^/run_fuzz:   /' || true
grep -E '^#[0-9]+: cov: ' "$work/fuzz.log" | tail -n 1 | sed 's/^/run_fuzz: fork: /' || true
echo "run_fuzz: corpus after the run: $(find "$work/corpus" -type f | wc -l) inputs"

found=0
for a in "$work"/artifacts/crash-* "$work"/artifacts/timeout-* "$work"/artifacts/leak-* \
         "$work"/artifacts/oom-*; do
  found=1
  base=$(basename "$a")
  kind=${base%%-*}
  min="$work/min/$base"
  echo "run_fuzz: FOUND $kind: $base ($(wc -c <"$a") bytes)"
  # Minimise; a timeout is minimised against the same time limit.
  set +e
  (cd "$work" && "$bin" -minimize_crash=1 -max_total_time=60 -timeout=5 -rss_limit_mb=2048 \
     -exact_artifact_path="$min" "$a") >"$work/min/$base.log" 2>&1
  set -e
  [ -s "$min" ] || cp -- "$a" "$min"
  sum=$(sha1sum "$min" | cut -d' ' -f1)
  dest="$crash_dir/$kind-$sum"
  dup=""
  for k in "$crash_dir"/*; do
    if cmp -s -- "$k" "$min"; then dup=$k; break; fi
  done
  if [ -n "$dup" ]; then
    echo "run_fuzz:   minimised to $(wc -c <"$min") bytes; already kept as ${dup#"$src"/}"
  else
    cp -- "$min" "$dest"
    echo "run_fuzz:   minimised to $(wc -c <"$min") bytes, kept as ${dest#"$src"/}"
  fi
  # Reproduce once more for the summary (the reason and the top frames).
  set +e
  "$bin" -runs=1 "$min" >"$work/min/$base.repro" 2>&1
  set -e
  grep -E 'ERROR: |SUMMARY: |runtime error|contract broken|^ +#[0-9] ' "$work/min/$base.repro" \
    | head -n 14 | sed 's/^/run_fuzz:     /' || true
done
# In fork mode the artifacts go where the workers put them; also list crash lines of the log.
if [ "$jobs" -gt 1 ]; then
  grep -E '^(==[0-9]+==ERROR|SUMMARY|.*contract broken)' "$work/fuzz.log" | sort | uniq -c \
    | head -n 20 | sed 's/^/run_fuzz: log: /' || true
fi

if [ "$update" = 1 ]; then
  echo "run_fuzz: minimising the corpus into ${corpus_dir#"$src"/}"
  merged="$work/merged"
  mkdir -p "$merged"
  for f in "$corpus_dir"/seed-*; do cp -- "$f" "$merged/"; done
  set +e
  (cd "$work" && "$bin" -merge=1 -use_counters=0 -max_len=65536 -timeout=5 -rss_limit_mb=2048 \
     "$merged" "$work/corpus") >"$work/merge.log" 2>&1
  mrc=$?
  set -e
  if [ "$mrc" -eq 0 ]; then
    find "$corpus_dir" -maxdepth 1 -type f ! -name 'seed-*' -delete
    for f in "$merged"/*; do
      b=$(basename "$f")
      case "$b" in seed-*) continue ;; esac
      # a repository file the run was seeded with is not kept twice (the build copies it)
      for s in "${seed_globs[@]}"; do cmp -s -- "$f" "$s" && continue 2; done
      cp -- "$f" "$corpus_dir/$b"
    done
    echo "run_fuzz: corpus now $(find "$corpus_dir" -type f | wc -l) files," \
      "$(du -sk "$corpus_dir" | cut -f1) KiB"
    grep -E 'MERGE-OUTER: [0-9]+ new files' "$work/merge.log" | sed 's/^/run_fuzz:   /' || true
  else
    echo "run_fuzz: merge failed (status $mrc), corpus left as it was" >&2
    tail -n 20 "$work/merge.log" >&2
  fi
fi

if [ "$found" = 1 ]; then
  echo "run_fuzz: findings kept in ${crash_dir#"$src"/}"
  exit 1
fi
if [ "$fuzz_rc" -ne 0 ]; then
  echo "run_fuzz: libFuzzer failed without an artifact; log tail:" >&2
  tail -n 30 "$work/fuzz.log" >&2
  exit 1
fi
echo "run_fuzz: no crash, timeout, leak or OOM found"
exit 0
