#!/usr/bin/env bash
# Runs the C++ harness (cpp_tests/, every TEST) against the library under AddressSanitizer with
# LeakSanitizer and UndefinedBehaviorSanitizer, then under valgrind memcheck; fails on any report or leak.
# Not part of scripts/test.sh (it takes a few minutes): run it by hand after touching the C ABI.
#
#   bash scripts/sanitize.sh            # both
#   bash scripts/sanitize.sh asan       # sanitizers only
#   bash scripts/sanitize.sh valgrind   # memcheck only
#
# HARNESS_FILTER="name1 name2" runs only the tests whose names contain one of the words (both tools).
# Under valgrind the default leaves out the three finite-difference/AutoDiff sweeps over hundreds of
# tissues (forces_match_*, bending_force_matches_*: pure arithmetic, about an hour under memcheck);
# VALGRIND_ALL=1 runs them too.
#
# The harness (C++) is instrumented; the Rust library is not, but its allocations go through the same
# malloc, so LeakSanitizer and memcheck see leaks of library memory too, and ASan sees C++ code writing
# past buffers the library handed out or overrunning the library's reads of caller buffers.
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-all}"
out=target/sanitize
mkdir -p "$out"
cargo build -j1 --locked --lib
lib=target/debug
src=(cpp_tests/*.cpp)
flags=(-std=c++17 -g -O1 -Wall -Wextra -Wpedantic -pthread -Iinclude -Icpp_tests -Ibindings/cpp
       -isystem/usr/include/eigen3)
link=(-L"$lib" -lepithelium -Wl,-rpath,"$PWD/$lib" -lm)
export LD_LIBRARY_PATH="$PWD/$lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"

if [ "$what" = all ] || [ "$what" = asan ]; then
  echo "scripts/sanitize.sh: building the harness with -fsanitize=address,undefined"
  c++ "${flags[@]}" -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all \
    "${src[@]}" -o "$out/harness-asan" "${link[@]}"
  export ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:detect_stack_use_after_return=1:strict_string_checks=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  # First prove that the tools are on: a library tissue leaked on purpose must be reported by LSan.
  printf '#include "epithelium.h"\nint main(void){epi_tissue*t=0;return epi_tissue_new_lattice(4,4,2,1,0,0,1,&t);}\n' \
    > "$out/leak.c"
  cc -g -Iinclude -fsanitize=address,undefined "$out/leak.c" -o "$out/leak" "${link[@]}"
  if "$out/leak" > "$out/leak.log" 2>&1 || ! grep -q "ERROR: LeakSanitizer: detected memory leaks" "$out/leak.log"; then
    echo "scripts/sanitize.sh: LeakSanitizer did not report a deliberate leak: the check would be vacuous" >&2
    cat "$out/leak.log" >&2
    exit 1
  fi
  echo "scripts/sanitize.sh: LeakSanitizer reports a deliberately leaked tissue (self-check passed)"
  echo "scripts/sanitize.sh: running the harness (ASan + LeakSanitizer + UBSan)"
  set +e
  "$out/harness-asan" ${HARNESS_FILTER:-} > "$out/asan.log" 2>&1
  rc=$?
  set -e
  tail -n 3 "$out/asan.log"
  if [ "$rc" != 0 ] || grep -Eq "ERROR: (Address|Leak)Sanitizer|runtime error:" "$out/asan.log"; then
    echo "scripts/sanitize.sh: sanitizer reports or failures (exit $rc): see $out/asan.log" >&2
    exit 1
  fi
  echo "scripts/sanitize.sh: ASan/LSan/UBSan: no reports, no leaks"
fi

if [ "$what" = all ] || [ "$what" = valgrind ]; then
  command -v valgrind >/dev/null || { echo "scripts/sanitize.sh: valgrind is not installed" >&2; exit 1; }
  echo "scripts/sanitize.sh: building the harness without sanitizers for valgrind"
  c++ "${flags[@]}" "${src[@]}" -o "$out/harness" "${link[@]}"
  vfilter="${HARNESS_FILTER:-}"
  if [ -z "$vfilter" ] && [ -z "${VALGRIND_ALL:-}" ]; then
    vfilter="abi_ lattice arbitrary too_few new_errors queries set_positions params wrapper hard_case invariant"
    vfilter+=" user_force failing non_finite same_seed options pinned renewing threads"
  fi
  echo "scripts/sanitize.sh: running it under valgrind memcheck${vfilter:+ (tests matching: $vfilter)}"
  set +e
  valgrind --tool=memcheck --error-exitcode=99 --leak-check=full --show-leak-kinds=definite,indirect \
    --errors-for-leak-kinds=definite,indirect --track-origins=yes --log-file="$out/valgrind.log" \
    "$out/harness" $vfilter > "$out/valgrind.out" 2>&1
  rc=$?
  set -e
  tail -n 3 "$out/valgrind.out"
  grep -E "ERROR SUMMARY|definitely lost|indirectly lost|possibly lost|still reachable" "$out/valgrind.log" || true
  if [ "$rc" != 0 ]; then
    echo "scripts/sanitize.sh: valgrind reported errors or leaks, or a test failed (exit $rc): see $out/valgrind.log" >&2
    exit 1
  fi
  echo "scripts/sanitize.sh: valgrind memcheck: 0 errors, no definite or indirect leaks"
fi
