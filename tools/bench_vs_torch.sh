#!/usr/bin/env bash
# dyad's window timing next to the PyTorch / ONNX Runtime anchor, on the same machine, one
# after the other; prints one table with the ratios (issue 11).
#
#   tools/bench_vs_torch.sh [runs]            (default $RUNS or 10 timed runs per measurement)
#
# The machine's speed drifts by tens of percent over minutes (the same PyTorch window measured
# 508, 720 and 540 ms within one hour here), so one dyad block next to one anchor block is
# not a fair ratio. The script runs ROUNDS rounds (default 3), each round every size and
# thread count with dyad and the anchor back to back; a ratio is taken within a round (dyad
# next to the anchor block it ran beside) and the table shows the median over rounds, with
# the range, and the median of each cell's block medians.
#
# Environment:
#   TORCH_PY     python with torch (+ onnxruntime for the ORT column); default
#                .venv-torch/bin/python (set up as ../shared/bench/README.md says)
#   ANCHOR       the anchor script; default ../shared/bench/torch_denoiser.py
#   THREADS      thread counts to run, default "2 1"
#   SIZES        anchor sizes, default "paper camdm" (d_model 512 and 256)
#   ROUNDS       rounds of the whole set, default 3
#   PROFILE      cargo profile for dyad, default dev (reuses the test build: dependencies are
#                fully optimised there; only dyad's own glue runs at opt-level 1)
#
# Run it on a quiet machine: PyTorch's 2-thread mode slows 3-40x when another process is
# busy, and so does Flex's. Every timed block reports the CPU share other processes used while
# it ran; the table marks blocks above 5 % and the script warns. Nothing is installed here.
set -euo pipefail

cd "$(dirname "$0")/.."
RUNS="${1:-${RUNS:-10}}"
TORCH_PY="${TORCH_PY:-.venv-torch/bin/python}"
ANCHOR="${ANCHOR:-../shared/bench/torch_denoiser.py}"
THREADS="${THREADS:-2 1}"
SIZES="${SIZES:-paper camdm}"
PROFILE="${PROFILE:-dev}"
ROUNDS="${ROUNDS:-3}"

if [[ ! -x "$TORCH_PY" ]]; then
    echo "error: no python with torch at $TORCH_PY: set TORCH_PY or follow ../shared/bench/README.md" >&2
    exit 1
fi
if [[ ! -f "$ANCHOR" ]]; then
    echo "error: anchor script $ANCHOR not found: set ANCHOR" >&2
    exit 1
fi
ONNX=""
if "$TORCH_PY" -c "import onnxruntime, onnx" 2>/dev/null; then ONNX="--onnx"; fi

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
if awk '{ exit !($1 > 0.5) }' /proc/loadavg; then
    echo "WARNING: load average $(cut -d' ' -f1 /proc/loadavg) > 0.5: the machine is not quiet" >&2
fi
cargo build --workspace --examples --profile "$PROFILE" >&2
dir="debug"
[[ "$PROFILE" != "dev" ]] && dir="$PROFILE"
DYAD="target/$dir/examples/window_timing"

OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
for round in $(seq 1 "$ROUNDS"); do
    for size in $SIZES; do
        for threads in $THREADS; do
            echo "[round $round/$ROUNDS] [dyad] $size, $threads thread(s)" >&2
            RAYON_NUM_THREADS="$threads" "$DYAD" "$size" "$RUNS" \
                | sed "s/^{/{\"round\": $round, /" >>"$OUT/dyad.jsonl"
            echo "[round $round/$ROUNDS] [anchor] $size, $threads thread(s)" >&2
            OMP_NUM_THREADS="$threads" "$TORCH_PY" "$ANCHOR" --size "$size" --threads "$threads" \
                --runs "$RUNS" --gemm $ONNX | sed "s/^{/{\"round\": $round, /" >>"$OUT/torch.jsonl"
        done
    done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2

python3 - "$OUT/dyad.jsonl" "$OUT/torch.jsonl" <<'EOF'
import json, statistics, sys

dyad = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
torch = [json.loads(l) for l in open(sys.argv[2]) if l.strip()]
key = lambda r: (r["size"], str(r["threads"]))
rounds = {}
for side, rows in (("dyad", dyad), ("torch", torch)):
    for r in rows:
        rounds.setdefault(key(r), {}).setdefault(r["round"], {})[side] = r
noisy = []

def block(r, side, name):
    b = r.get(side, {}).get(name)
    if not b:
        return None
    other = b.get("other_cpu_frac")
    if other is not None and other == other and other > 0.05:
        noisy.append(f"round {r[side]['round']} {r[side]['size']} {r[side]['threads']}t "
                     f"{side} {name} (other processes: {other:.0%} of the CPU)")
    return b

def med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None

def cell(blocks):
    ms = med([b["median_ms"] for b in blocks if b])
    gf = med([b["gflops"] for b in blocks if b])
    return f"{ms:.0f} ms / {gf:.0f}" if ms else "-"

def ratio(values):
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    m = statistics.median(values)
    return f"{m:.2f}x ({min(values):.2f}-{max(values):.2f})" if len(values) > 1 else f"{m:.2f}x"

print("| size | threads | PyTorch eager | ONNX Runtime | dyad full | dyad cached | full / torch | cached / torch | cached % of ceiling | cached % of dyad matmul | dyad matmul | torch matmul (ceiling) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for k in sorted(rounds, key=lambda k: (k[0] != "paper", k[0], -int(k[1]))):
    rs = list(rounds[k].values())
    torch_w = [block(r, "torch", "torch_window") for r in rs]
    ort_w = [block(r, "torch", "ort_window") for r in rs]
    full = [block(r, "dyad", "window") for r in rs]
    cached = [block(r, "dyad", "window_cached") for r in rs]
    over = lambda a, b: a["median_ms"] / b["median_ms"] if a and b else None
    peaks = [r.get("torch", {}).get("gemm_peak_gflops") for r in rs]
    share = med([c["gflops"] / p if c and p else None for c, p in zip(cached, peaks)])
    peak = med(peaks)
    dyad_mm = med([r["dyad"]["matmul_2048"]["gflops"] for r in rs if "dyad" in r])
    own = [r.get("dyad", {}).get("matmul_2048", {}).get("gflops") for r in rs]
    own_share = med([c["gflops"] / p if c and p else None for c, p in zip(cached, own)])
    print(f"| {k[0]} | {k[1]} | {cell(torch_w)} | {cell(ort_w)} | {cell(full)} | {cell(cached)} "
          f"| {ratio([over(f, t) for f, t in zip(full, torch_w)])} "
          f"| {ratio([over(c, t) for c, t in zip(cached, torch_w)])} "
          f"| {f'{share:.0%}' if share else '-'} | {f'{own_share:.0%}' if own_share else '-'} "
          f"| {f'{dyad_mm:.0f}' if dyad_mm else '-'} "
          f"| {f'{peak:.0f}' if peak else '-'} |")
n = max(len(v) for v in rounds.values())
print()
print(f"Cells: the median over {n} round(s) of each block's median ms per two-person window (8 steps,")
print("guidance) / GFLOP/s on the work done; the cached window does about a third of the full")
print("window's FLOPs. Ratios: dyad time over the PyTorch eager time of the same round (< 1: dyad")
print("faster), median over rounds (range); goals: full <= 1.11x, cached <= 0.33x. matmul: 2048^2")
print("fp32 GFLOP/s (torch: best of 2048/4096, the machine's ceiling); cached % of ceiling: the")
print("cached window's GFLOP/s on the work it does over that round's ceiling (goal >= 70 %); of")
print("dyad matmul: the same over dyad's own 2048^2 matmul (Flex's gemm) in that round, what the")
print("window reaches of the matmul kernel it runs on.")
if noisy:
    print()
    print("WARNING: the machine was not quiet; these blocks are contaminated:")
    for n in noisy:
        print(f"  - {n}")
    print("Rerun when nothing else is running.")
EOF
