#!/usr/bin/env bash
# Fuzzes the C ABI and the scene parser with cargo-fuzz (libFuzzer + AddressSanitizer, nightly toolchain):
# each target for SECONDS (default 600), one after another, under nice. Not part of scripts/test.sh;
# `cargo test` replays the committed corpus (fuzz/corpus/<target>/) through the same target bodies.
#
#   bash scripts/fuzz.sh [SECONDS] [TARGET...]     # targets: tissue_new set_positions params_set
#                                                  #          call_sequence scene_parse (default: all)
#   FUZZ_TIMEOUT=60 bash scripts/fuzz.sh ...       # libFuzzer's per-input limit in s (default 20); slow
#                                                  # inputs found past it are kept in fuzz/findings/
#
# The working corpus grows in fuzz/corpus-full/<target>/ (seeded from fuzz/corpus/, not committed);
# crashes land in fuzz/artifacts/<target>/ (reproduce: cargo +nightly fuzz run TARGET FILE, then copy the
# file into fuzz/corpus/TARGET/ with the fix so that cargo test keeps it). Logs: fuzz/target/fuzz-*.log.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
secs="${1:-600}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(tissue_new set_positions params_set call_sequence scene_parse)
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  echo "scripts/fuzz.sh: installing cargo-fuzz (cargo install cargo-fuzz)"
  cargo install cargo-fuzz -j1
fi
CARGO_BUILD_JOBS=1 nice -n 10 cargo +nightly fuzz build
mkdir -p target
for t in "${targets[@]}"; do
  mkdir -p "corpus-full/$t"
  cp -n corpus/"$t"/* "corpus-full/$t/" 2>/dev/null || true
  echo "scripts/fuzz.sh: $t for $secs s"
  set +e
  CARGO_BUILD_JOBS=1 nice -n 10 cargo +nightly fuzz run "$t" "corpus-full/$t" -- \
    -max_total_time="$secs" -max_len=2048 -timeout="${FUZZ_TIMEOUT:-20}" -rss_limit_mb=2048 -print_final_stats=1 \
    > "target/fuzz-$t.log" 2>&1
  rc=$?
  set -e
  runs=$(grep -Eo "stat::number_of_executed_units: [0-9]+" "target/fuzz-$t.log" | grep -Eo "[0-9]+$" | tail -1)
  cov=$(grep -Eo "cov: [0-9]+ ft: [0-9]+" "target/fuzz-$t.log" | tail -1)
  echo "scripts/fuzz.sh: $t: exit $rc, ${runs:-?} executions, ${cov:-?}, corpus $(ls "corpus-full/$t" | wc -l) files"
  if [ "$rc" != 0 ]; then
    echo "scripts/fuzz.sh: $t found a failure: see fuzz/target/fuzz-$t.log and fuzz/artifacts/$t/" >&2
    grep -E "panicked at|SUMMARY|ERROR:" "target/fuzz-$t.log" | head -5 >&2 || true
  fi
done
