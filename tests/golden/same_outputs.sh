#!/usr/bin/env bash
# same_outputs.sh: the proof that a refactoring changed nothing. It runs every shipped study and
# scenario (paper.sh's two cases, ieee39.sh, families.sh --quick, delay_sweep.sh on a few
# values and its --critical bisection, the test data scenarios and a case9 grid, each over DDS
# and through vsm-reference) and keeps, per run, trajectory.csv, coi.csv, events.csv and
# summary.json without the fields that depend on timing or identity (run_id, wall_seconds,
# startup_seconds, latency, pids, paths). Two records of the same code are byte-identical; a
# refactoring must keep them so.
#
#   tests/golden/same_outputs.sh record DIR      run everything, write the normalised record
#   tests/golden/same_outputs.sh compare A B     exit 0 if two records are byte-identical
#   tests/golden/same_outputs.sh check DIR       record into a temporary directory, compare
#
# Not part of the test suite (it takes several minutes); run it before and after a change that
# must not change behaviour. Exit status: 0 same, 1 different or a run failed, 2 usage error.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
LS=$repo/launch_scripts
DOMAIN=${VSM_DOMAIN:-61}
prog=same_outputs.sh
PY=/usr/bin/python3

usage() {
  sed -n '2,15p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
}
die() { echo "$prog: error: $*" >&2; exit 2; }

# The normalised copy of one run directory: the CSVs as they are, summary.json without the
# timing and identity fields, keys sorted.
normalise() { # SRC DST
  local src=$1 dst=$2 f
  mkdir -p "$dst"
  for f in trajectory.csv coi.csv events.csv; do
    [[ -f $src/$f ]] && cp "$src/$f" "$dst/$f"
  done
  [[ -f $src/summary.json ]] && "$PY" - "$src/summary.json" "$dst/summary.json" <<'EOF'
import json, os, sys
drop = {"run_id", "wall_seconds", "startup_seconds", "latency", "pid", "pids", "host"}
def clean(v):
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items() if k not in drop}
    if isinstance(v, list):
        return [clean(x) for x in v]
    return v
d = clean(json.load(open(sys.argv[1])))
if "scenario_file" in d:
    d["scenario_file"] = os.path.basename(d["scenario_file"])
json.dump(d, open(sys.argv[2], "w"), indent=1, sort_keys=True)
EOF
  return 0
}

# Every run directory under SRC (one holding a summary.json), normalised under DST with the same
# relative path.
collect() { # SRC DST
  local src=$1 dst=$2 s rel
  while IFS= read -r s; do
    rel=${s#"$src"/}
    rel=${rel%/summary.json}
    normalise "$(dirname "$s")" "$dst/$rel"
  done < <(find "$src" -name summary.json | sort)
}

record() { # DIR
  local out=$1 raw
  raw=$(mktemp -d "${TMPDIR:-/tmp}/vsm-golden.XXXXXX")
  local fail=0
  echo "$prog: running the studies in $raw" >&2
  VSM_DOMAIN=$DOMAIN "$LS/paper.sh" --out "$raw/paper" >/dev/null 2>&1 || { echo "$prog: paper.sh failed" >&2; fail=1; }
  VSM_DOMAIN=$DOMAIN "$LS/ieee39.sh" --out "$raw/ieee39" --t-end 2 --domain "$DOMAIN" --no-build >/dev/null 2>&1 ||
    { echo "$prog: ieee39.sh failed" >&2; fail=1; }
  "$LS/families.sh" --out "$raw/families" --quick --domain "$DOMAIN" --jobs 2 --no-build >/dev/null 2>&1 ||
    { echo "$prog: families.sh failed" >&2; fail=1; }
  # (--domain-base: the caller's domains DOMAIN and DOMAIN+1, not VSM_DOMAIN+100 lowered to 228-229)
  VSM_DOMAIN=$DOMAIN "$LS/delay_sweep.sh" "$repo/tests/data/scenarios/sweep_short.json" --param coupling \
    --values 0,0.05,0.12 --out "$raw/sweep" --jobs 2 --domain-base "$DOMAIN" >/dev/null 2>&1 ||
    { echo "$prog: delay_sweep.sh failed" >&2; fail=1; }
  # the --critical bisection: its runs, critical.json, the table and each controller's progress
  # lines without the wall times and domains
  VSM_DOMAIN=$DOMAIN "$LS/delay_sweep.sh" "$repo/tests/data/scenarios/sweep_coarse.json" --param coupling \
    --critical --max-delay 1.0 --out "$raw/critical" --jobs 2 --domain-base "$DOMAIN" \
    >"$raw/critical.out" 2>"$raw/critical.err" || { echo "$prog: delay_sweep.sh --critical failed" >&2; fail=1; }
  "$BUILD_DIR/vsm-grid" "$repo/cases/case9.m" --out "$raw/case9.json" --t-end 3 --controller pi_washout --kp 0.5 --ki 0.5 --tau 1 >/dev/null 2>&1 ||
    { echo "$prog: vsm-grid case9 failed" >&2; fail=1; }
  local s name
  # (seed-zoh: the zero-order hold without an algebraic law, which no other scenario has)
  for s in "$repo"/tests/data/scenarios/*.json "$raw/case9.json" "$repo/tests/data/fuzz/corpus/seed-zoh.json"; do
    name=$(basename "$s" .json)
    case $name in bad_* | ref_bad_*) continue ;; esac
    "$LS/run_scenario.sh" "$s" --out "$raw/scen/$name/dds" --quiet --domain "$DOMAIN" >/dev/null 2>&1 ||
      { echo "$prog: run_scenario.sh $name failed" >&2; fail=1; }
    "$BUILD_DIR/vsm-reference" "$s" --out "$raw/scen/$name/ref" --quiet >/dev/null 2>&1 ||
      { echo "$prog: vsm-reference $name failed" >&2; fail=1; }
  done
  rm -rf "$out"
  mkdir -p "$out"
  collect "$raw" "$out"
  # the study tables, without the columns that are wall times
  [[ -f $raw/sweep/sweep.csv ]] && cut -d, -f1-7 "$raw/sweep/sweep.csv" >"$out/sweep/sweep.csv"
  [[ -f $raw/families/results.csv ]] && cut -d, -f1-14 "$raw/families/results.csv" >"$out/families/results.csv"
  if [[ -f $raw/critical/critical.json ]]; then
    mkdir -p "$out/critical"
    cp "$raw/critical/critical.json" "$out/critical/critical.json"
    sed "s#$raw#RAW#g" "$raw/critical.out" >"$out/critical/stdout.txt"
    local c
    for c in none pi_washout; do
      grep "critical $c:" "$raw/critical.err" | sed -E 's/ \([0-9.]+ s\)$//; s/, domain [0-9]+\)/)/' \
        >"$out/critical/progress-$c.txt" || true
    done
  fi
  local n
  n=$(find "$out" -name summary.json | wc -l)
  echo "$prog: $n runs recorded in $out" >&2
  rm -rf "$raw"
  return $fail
}

compare() { # A B
  if diff -r "$1" "$2" >/dev/null; then
    echo "$prog: same: $1 and $2 are byte-identical ($(find "$1" -type f | wc -l) files)"
    return 0
  fi
  echo "$prog: DIFFERENT: $1 and $2" >&2
  diff -rq "$1" "$2" >&2 || true
  return 1
}

[[ $# -ge 1 ]] || { usage >&2; exit 2; }
case $1 in
  record) [[ $# -eq 2 ]] || die "record needs DIR"; record "$2" ;;
  compare) [[ $# -eq 3 ]] || die "compare needs A B"; compare "$2" "$3" ;;
  check)
    [[ $# -eq 2 ]] || die "check needs DIR (the earlier record)"
    [[ -d $2 ]] || die "$2: no such record"
    tmp=$(mktemp -d "${TMPDIR:-/tmp}/vsm-golden-now.XXXXXX")
    rc=0
    record "$tmp" || rc=1
    compare "$2" "$tmp" || rc=1
    exit $rc
    ;;
  -h | --help) usage ;;
  *) die "unknown command $1 (record, compare, check)" ;;
esac
