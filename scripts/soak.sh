#!/usr/bin/env bash
# Soak (issue 9; not part of scripts/test.sh): the renewing tissue, pinned (scenes/soak.toml), for
# HOURS of model time (default 1000 h = 10^6 steps) with a checkpoint every HOURS/10, in the release
# build. It samples the process's resident set (VmRSS, VmHWM) every few seconds, and at the end checks
# that every value of the time series is finite, that the epithelial cell count stayed steady (the mean
# of the last tenth of the samples within 15% of the mean of the first tenth after 10% of the run), that
# the last checkpoint loads (it resumes the run from it for one more sample period), and that the peak
# RSS at the end is within 20% (plus 4 MB) of the peak RSS early in the run.
#
#   bash scripts/soak.sh [HOURS] [OUT]      # e.g. bash scripts/soak.sh 50 for a shortened run
set -euo pipefail
cd "$(dirname "$0")/.."
hours="${1:-1000}"
out="${2:-out/soak}"
every=$(python3 -c "print($hours / 10)")
cargo build -j1 --release --locked --bin epithelium
rm -rf "$out"
mkdir -p "$out"
echo "scripts/soak.sh: $hours h of scenes/soak.toml ($(python3 -c "print(int(round($hours / 0.001)))") steps), checkpoint every $every h, into $out"
start=$(date +%s)
nice -n 10 target/release/epithelium run scenes/soak.toml --out "$out" --duration "$hours" \
  --checkpoint-every "$every" --no-frames --threads 1 > "$out/run.log" 2>&1 &
pid=$!
echo "t_s,vmrss_kb,vmhwm_kb" > "$out/rss.csv"
while kill -0 "$pid" 2>/dev/null; do
  if [ -r "/proc/$pid/status" ]; then
    rss=$(awk '/^VmRSS/{print $2}' "/proc/$pid/status" 2>/dev/null || true)
    hwm=$(awk '/^VmHWM/{print $2}' "/proc/$pid/status" 2>/dev/null || true)
    [ -n "$rss" ] && echo "$(( $(date +%s) - start )),$rss,$hwm" >> "$out/rss.csv"
  fi
  sleep 2
done
wait "$pid" || { echo "scripts/soak.sh: the run failed: see $out/run.log" >&2; tail -5 "$out/run.log" >&2; exit 1; }
echo "scripts/soak.sh: the run took $(( $(date +%s) - start )) s"
# Resume from the last checkpoint for one more hour of model time: it must load and continue.
cp -r "$out" "$out-resume"
nice -n 10 target/release/epithelium run scenes/soak.toml --out "$out-resume" \
  --duration "$(python3 -c "print($hours + 1)")" --checkpoint-every "$every" --no-frames --threads 1 --resume \
  > "$out-resume/run.log" 2>&1 || { echo "scripts/soak.sh: resuming from the last checkpoint failed" >&2; exit 1; }
python3 - "$out" "$out-resume" <<'PY'
import csv, math, sys
out, res = sys.argv[1], sys.argv[2]
rows = list(csv.DictReader(open(f"{out}/soak/r0.csv")))
bad = [(r["t"], k) for r in rows for k, v in r.items() if not math.isfinite(float(v))]
epi = [int(r["epithelial"]) for r in rows]
n = len(epi)
first = epi[n // 10 : n // 5] or epi[:1]
last = epi[-max(1, n // 10):]
m0, m1 = sum(first) / len(first), sum(last) / len(last)
rss = list(csv.DictReader(open(f"{out}/rss.csv")))
hwm = [int(r["vmhwm_kb"]) for r in rss]
early = hwm[min(len(hwm) - 1, max(1, len(hwm) // 10))] if hwm else 0
end = hwm[-1] if hwm else 0
resumed = list(csv.DictReader(open(f"{res}/soak/r0.csv")))
print(f"samples {n}, t from {rows[0]['t']} to {rows[-1]['t']} h; non-finite values: {len(bad)}")
print(f"epithelial cells: min {min(epi)}, max {max(epi)}, mean of samples 10-20% {m0:.1f}, of the last 10% {m1:.1f}")
print(f"divisions {rows[-1]['divisions']}, apoptosis onsets {rows[-1]['apoptosis_onsets']}, "
      f"apoptotic removals {rows[-1]['apoptotic_removals']}, anoikis {rows[-1]['anoikis_removals']}, "
      f"rebuilds {rows[-1]['rebuilds']}")
print(f"peak RSS (VmHWM): {early / 1024:.1f} MB at 10% of the run, {end / 1024:.1f} MB at the end "
      f"({len(hwm)} samples; VmRSS at the end {int(rss[-1]['vmrss_kb']) / 1024:.1f} MB)" if hwm else "no RSS samples")
print(f"resumed from the last checkpoint to t = {resumed[-1]['t']} h")
ok = not bad and abs(m1 - m0) <= 0.15 * m0 and end <= 1.2 * early + 4096 and len(resumed) > n
print("scripts/soak.sh: " + ("passed" if ok else "FAILED"))
sys.exit(0 if ok else 1)
PY
