#!/usr/bin/env bash
# Runs cyclictest (rt-tests) side by side with an ehas-hil soak at the same period and
# SCHED_FIFO priority, and prints ehas-hil's wake-up lateness over cyclictest's at p50, p99,
# p99.9 and max. On a noisy machine the OS sets the floor; a ratio near 1 means the plant
# sits on it. See docs/realtime.md, "Comparing with cyclictest".
#
#   tools/cyclictest-compare.sh --duration 10m --out out/compare
#   tools/cyclictest-compare.sh --duration 20s --out out/compare \
#       --plant-cmd "target/release/ehas-hil run --duration 20s --out out/compare/soak/plant"
#
# Options:
#   --duration D      length of both runs: 20, 20s, 10m or 1h (required)
#   --out DIR         output directory (required)
#   --priority P      SCHED_FIFO priority of cyclictest, as the plant's [rt].priority (80)
#   --interval-us US  cyclictest period, as the plant's tick (1000)
#   --affinity CPU    pin cyclictest to CPU (-a); use it when the plant's loop is pinned
#                     ([rt].cpu_affinity), on a CPU of the same kind, not the plant's own
#   --hist-us US      cyclictest histogram range; longer samples count as overflows (100000)
#   --bin PATH        the ehas-hil binary (default: ehas-hil on PATH, else target/release)
#   --plant-cmd CMD   the plant command to run instead of
#                     `<bin> soak --duration <D> --out <DIR>/soak` (run with bash -c)
#   --plant-summary F the plant's summary.json (default <DIR>/soak/plant/summary.json)
#
# Writes <DIR>/cyclictest.txt (cyclictest's histogram), <DIR>/plant.log and
# <DIR>/cyclictest-compare.json. Exit codes: 0 done; 1 error; 2 usage or cyclictest missing;
# 3 the plant command failed (the table is still written when its summary exists).
set -euo pipefail

die() {
    echo "cyclictest-compare: $*" >&2
    exit 1
}
usage() {
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//' >&2
    exit 2
}

duration=""
out=""
priority=80
interval_us=1000
affinity=""
hist_us=100000
bin=""
plant_cmd=""
plant_summary=""
while [[ $# -gt 0 ]]; do
    case "$1" in
    --duration) duration="${2:?}"; shift 2 ;;
    --out) out="${2:?}"; shift 2 ;;
    --priority) priority="${2:?}"; shift 2 ;;
    --interval-us) interval_us="${2:?}"; shift 2 ;;
    --affinity) affinity="${2:?}"; shift 2 ;;
    --hist-us) hist_us="${2:?}"; shift 2 ;;
    --bin) bin="${2:?}"; shift 2 ;;
    --plant-cmd) plant_cmd="${2:?}"; shift 2 ;;
    --plant-summary) plant_summary="${2:?}"; shift 2 ;;
    -h | --help) usage ;;
    *) echo "cyclictest-compare: unknown argument: $1" >&2; usage ;;
    esac
done
[[ -n "$duration" && -n "$out" ]] || usage
[[ "$priority" =~ ^[0-9]+$ && "$priority" -ge 1 && "$priority" -le 99 ]] ||
    die "--priority must be 1..99, not $priority"
[[ "$interval_us" =~ ^[0-9]+$ && "$interval_us" -gt 0 ]] || die "--interval-us must be > 0"
[[ "$hist_us" =~ ^[0-9]+$ && "$hist_us" -gt 0 ]] || die "--hist-us must be > 0"

# one duration in whole seconds for both tools (cyclictest and ehas-hil spell them alike, but
# a bare number is seconds only to cyclictest)
case "$duration" in
*h) secs=$(( ${duration%h} * 3600 )) ;;
*m) secs=$(( ${duration%m} * 60 )) ;;
*s) secs=${duration%s} ;;
*) secs=$duration ;;
esac
[[ "$secs" =~ ^[0-9]+$ && "$secs" -gt 0 ]] || die "--duration: whole seconds, minutes or hours (20s, 10m, 1h), not $duration"

if ! command -v cyclictest >/dev/null 2>&1; then
    echo "cyclictest-compare: cyclictest not found; install it: apt-get install rt-tests" >&2
    exit 2
fi
command -v python3 >/dev/null 2>&1 || die "python3 is needed to read the results"

mkdir -p "$out"
out=$(cd "$out" && pwd)
[[ -n "$plant_summary" ]] || plant_summary="$out/soak/plant/summary.json"
if [[ -z "$plant_cmd" ]]; then
    if [[ -z "$bin" ]]; then
        if command -v ehas-hil >/dev/null 2>&1; then
            bin=$(command -v ehas-hil)
        else
            bin="$(cd "$(dirname "$0")/.." && pwd)/target/release/ehas-hil"
        fi
    fi
    [[ -x "$bin" ]] || die "no ehas-hil binary at $bin (cargo build --release, or --bin PATH)"
    plant_cmd="$(printf '%q' "$bin") soak --duration ${secs}s --out $(printf '%q' "$out/soak")"
fi
rm -f "$plant_summary"

# cyclictest 2.x always uses clock_nanosleep and dropped -n; older ones need it
ct_args=(-m -p"$priority" -i"$interval_us" -h"$hist_us" -q -D"${secs}s")
if cyclictest --help 2>&1 | grep -qE '^ *-n( |,)'; then
    ct_args+=(-n)
fi
if [[ -n "$affinity" ]]; then
    ct_args+=(-a"$affinity")
fi

echo "cyclictest-compare: ${secs} s, SCHED_FIFO $priority, period $interval_us us"
echo "  plant:      $plant_cmd"
echo "  cyclictest: cyclictest ${ct_args[*]}"

plant_pid=""
ct_pid=""
cleanup() {
    [[ -n "$plant_pid" ]] && kill -TERM "$plant_pid" 2>/dev/null || true
    [[ -n "$ct_pid" ]] && kill -TERM "$ct_pid" 2>/dev/null || true
}
trap cleanup INT TERM

bash -c "$plant_cmd" >"$out/plant.log" 2>&1 &
plant_pid=$!
cyclictest "${ct_args[@]}" >"$out/cyclictest.txt" 2>"$out/cyclictest.err" &
ct_pid=$!

ct_rc=0
wait "$ct_pid" || ct_rc=$?
ct_pid=""
plant_rc=0
wait "$plant_pid" || plant_rc=$?
plant_pid=""
trap - INT TERM

if [[ $ct_rc -ne 0 ]]; then
    cat "$out/cyclictest.err" >&2
    die "cyclictest failed (exit $ct_rc; it needs root or an RLIMIT_RTPRIO >= $priority)"
fi
if [[ ! -s "$plant_summary" ]]; then
    tail -n 20 "$out/plant.log" >&2
    echo "cyclictest-compare: the plant command (exit $plant_rc) wrote no $plant_summary" >&2
    exit 3
fi

python3 - "$out/cyclictest.txt" "$plant_summary" "$out/cyclictest-compare.json" \
    "$hist_us" "$priority" "$interval_us" "$secs" "$plant_rc" "$plant_cmd" <<'PY'
import json
import math
import sys

ct_path, summary_path, json_path = sys.argv[1:4]
hist_us, priority, interval_us, secs, plant_rc = map(int, sys.argv[4:9])
plant_cmd = sys.argv[9]

# cyclictest -h: one "bucket count" line per us of latency, then "# Histogram Overflows",
# "# Max Latencies" (one column per thread; -q with one thread here)
buckets = {}
overflows = 0
max_us = None
for line in open(ct_path):
    f = line.split()
    if not f:
        continue
    if f[0].isdigit() and len(f) >= 2:
        n = sum(int(x) for x in f[1:])
        if n:
            buckets[int(f[0])] = buckets.get(int(f[0]), 0) + n
    elif line.startswith("# Histogram Overflows:"):
        overflows = sum(int(x) for x in f[3:])
    elif line.startswith("# Max Latencies:"):
        max_us = max(int(x) for x in f[3:])
in_range = sum(buckets.values())
total = in_range + overflows
if total == 0:
    sys.exit("cyclictest-compare: no samples in " + ct_path)


def ct_percentile(q):
    """Smallest latency with at least q of all samples (overflows included) at or below it.
    A percentile that falls among the overflows is only known to be >= the range."""
    rank = max(1, math.ceil(q * total))
    seen = 0
    for us in sorted(buckets):
        seen += buckets[us]
        if seen >= rank:
            return float(us), False
    return float(hist_us), True


summary = json.load(open(summary_path))
hists = dict((name, h) for name, h in summary["histograms"])
w = hists["wakeup_latency"]

rows = []
for label, q, key in [("p50", 0.50, "p50_us"), ("p99", 0.99, "p99_us"),
                      ("p99.9", 0.999, "p999_us"), ("max", None, "max_us")]:
    if q is None:
        ct, lower_bound = float(max_us if max_us is not None else max(buckets)), False
    else:
        ct, lower_bound = ct_percentile(q)
    ours = float(w[key])
    ratio = ours / ct if ct > 0 else None
    rows.append({"percentile": label, "ehas_hil_us": ours, "cyclictest_us": ct,
                 "cyclictest_at_least": lower_bound, "ratio": ratio})

result = {
    "duration_s": secs,
    "priority": priority,
    "interval_us": interval_us,
    "plant_command": plant_cmd,
    "plant_exit_code": plant_rc,
    "plant": {
        "summary": summary_path,
        "overrun": summary.get("overrun"),
        "wakeups": summary.get("wakeups"),
        "ticks": summary.get("ticks"),
        "misses_late_wakeup": summary.get("misses_late_wakeup"),
        "misses_compute_overrun": summary.get("misses_compute_overrun"),
        "sched_fifo": summary.get("sched_fifo"),
        "memory_locked": summary.get("memory_locked"),
        "cpu_dma_latency": summary.get("cpu_dma_latency"),
        "wakeup_latency": w,
    },
    "cyclictest": {
        "samples": total,
        "in_range": in_range,
        "overflows": overflows,
        "over_1ms": sum(n for us, n in buckets.items() if us >= 1000) + overflows,
        "histogram_range_us": hist_us,
        "max_us": max_us,
    },
    "rows": rows,
}
with open(json_path, "w") as fh:
    json.dump(result, fh, indent=2)
    fh.write("\n")

print()
print(f"{'percentile':<11}| {'ehas-hil wake-up us':>20} | {'cyclictest us':>14} | {'ratio':>6}")
print(f"{'-' * 11}|{'-' * 22}|{'-' * 16}|{'-' * 7}")
for r in rows:
    ct = (">=" if r["cyclictest_at_least"] else "") + f"{r['cyclictest_us']:.0f}"
    ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}"
    print(f"{r['percentile']:<11}| {r['ehas_hil_us']:>20.1f} | {ct:>14} | {ratio:>6}")
print()
print(f"ehas-hil: {summary.get('wakeups')} wake-ups, overrun policy {summary.get('overrun')}, "
      f"misses {summary.get('misses_late_wakeup')} late wake-up (OS) / "
      f"{summary.get('misses_compute_overrun')} compute overrun (ours); "
      f"SCHED_FIFO {summary.get('sched_fifo')}, mlockall {summary.get('memory_locked')}, "
      f"cpu_dma_latency {summary.get('cpu_dma_latency')}")
print(f"cyclictest: {total} samples, {overflows} over {hist_us} us, "
      f"{result['cyclictest']['over_1ms']} at 1 ms or more, max {max_us} us")
print(f"written: {json_path}")
PY

if [[ $plant_rc -ne 0 ]]; then
    echo "cyclictest-compare: the plant command exited $plant_rc (see $out/plant.log)" >&2
    exit 3
fi
