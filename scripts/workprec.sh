#!/usr/bin/env bash
# The work-precision report of issue 6 in one command (release build; not part of scripts/test.sh):
# both scenes against a fine reference (forward Euler at dt = 1e-7), every method at every dt or
# tolerance, down to where the 1e-5 targets are reached or the finest run stops:
#   - the relaxation scene (no turnover, 0.5 h): out/workprec-fine (about 15 min of one core);
#   - the renewing scene's deformable variant (divisions and deaths, 1 h): out/workprec-renewing-fine
#     (about 55 min).
# Each folder gets workprec.csv and workprec.png; each run prints its table (README, "Time-stepping
# methods"; BENCHMARKS.md has the printouts). With --quick, the smoke version of both (seconds).
#
#   bash scripts/workprec.sh [--quick]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build -j1 --release --locked --bin epi-workprec
bin=target/release/epi-workprec
if [ "${1:-}" = "--quick" ]; then
    "$bin" --quick --out out/workprec-quick
    "$bin" --quick --scene renewing --out out/workprec-renewing-quick
else
    "$bin" --fine --reference euler:1e-7 --out out/workprec-fine
    "$bin" --scene renewing --fine --reference euler:1e-7 --out out/workprec-renewing-fine
fi
