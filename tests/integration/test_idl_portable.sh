#!/usr/bin/env bash
# The wire contract is portable OMG IDL (issue 12): Cyclone's idlc and eProsima's fastddsgen
# both accept idl/vsm.idl (names that differ only in case collide in OMG IDL, and keywords such
# as `in` are not names). Skips (77) when fastddsgen is not installed (Debian: fastddsgen).
source "$(dirname "$0")/lib.sh"
idl=$SRC/idl/vsm.idl
command -v idlc >/dev/null || { echo "idlc not found (Debian: cyclonedds-tools)"; exit 77; }
mkdir -p "$TMP/idlc" "$TMP/fdg"
check "idlc accepts idl/vsm.idl" bash -c 'cd "$1" && idlc "$2" >out.log 2>&1' _ "$TMP/idlc" "$idl"
check "idlc generated C code" test -s "$TMP/idlc/vsm.c"
if ! command -v fastddsgen >/dev/null; then
  echo "fastddsgen not found (Debian: apt-get install fastddsgen): only idlc checked"
  ((FAILS == 0)) && exit 77
  finish
fi
rc=0
out=$(cd "$TMP/fdg" && fastddsgen -replace "$idl" 2>&1) || rc=$?
check "fastddsgen accepts idl/vsm.idl (exit $rc)" test "$rc" = 0
check "fastddsgen reports no error: $(grep -i error <<<"$out" | head -2)" bash -c '! grep -qi "error" <<<"$1"' _ "$out"
check "fastddsgen generated the C++ types" test -s "$TMP/fdg/vsm.h"
finish
