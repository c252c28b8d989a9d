#!/usr/bin/env bash
# dyad's window timing next to the PyTorch / ONNX Runtime anchor, on the same machine, one
# after the other; prints one table with the ratios (issue 11).
#
#   tools/bench_vs_torch.sh [runs]            (default $RUNS or 10 timed runs per measurement)
#
# Environment:
#   TORCH_PY     python with torch (+ onnxruntime for the ORT column); default
#                .venv-torch/bin/python (set up as ../shared/bench/README.md says)
#   ANCHOR       the anchor script; default ../shared/bench/torch_denoiser.py
#   THREADS      thread counts to run, default "2 1"
#   SIZES        anchor sizes, default "paper camdm" (d_model 512 and 256)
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
for size in $SIZES; do
    for threads in $THREADS; do
        echo "[dyad] $size, $threads thread(s)" >&2
        RAYON_NUM_THREADS="$threads" "$DYAD" "$size" "$RUNS" >>"$OUT/dyad.jsonl"
        echo "[anchor] $size, $threads thread(s)" >&2
        OMP_NUM_THREADS="$threads" "$TORCH_PY" "$ANCHOR" --size "$size" --threads "$threads" \
            --runs "$RUNS" --gemm $ONNX >>"$OUT/torch.jsonl"
    done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2

python3 - "$OUT/dyad.jsonl" "$OUT/torch.jsonl" <<'EOF'
import json, sys

dyad = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
torch = [json.loads(l) for l in open(sys.argv[2]) if l.strip()]
key = lambda r: (r["size"], str(r["threads"]))
torch = {key(r): r for r in torch}
noisy = []

def cell(block, label):
    if not block:
        return "-", None
    other = block.get("other_cpu_frac")
    mark = ""
    if other is not None and other == other and other > 0.05:
        mark = " *"
        noisy.append(f"{label} (other processes: {other:.0%} of the CPU)")
    return f"{block['median_ms']:.0f} ms / {block['gflops']:.0f}{mark}", block["median_ms"]

print("| size | threads | PyTorch eager | ONNX Runtime | dyad full | dyad cached | full / torch | cached / torch | cached % of ceiling | dyad matmul | torch matmul (ceiling) |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for d in dyad:
    t = torch.get(key(d), {})
    name = f"{d['size']} {d['threads']}t"
    tc, tm = cell(t.get("torch_window"), f"torch {name}")
    oc, _ = cell(t.get("ort_window"), f"ort {name}")
    fc, fm = cell(d["window"], f"dyad full {name}")
    cc, cm = cell(d["window_cached"], f"dyad cached {name}")
    ratio = lambda a: f"{a / tm:.2f}x" if a and tm else "-"
    peak = t.get("gemm_peak_gflops")
    share = f"{d['window_cached']['gflops'] / peak:.0%}" if peak else "-"
    peak = f"{peak:.0f}" if peak else "-"
    print(f"| {d['size']} | {d['threads']} | {tc} | {oc} | {fc} | {cc} | {ratio(fm)} | {ratio(cm)} "
          f"| {share} | {d['matmul_2048']['gflops']:.0f} | {peak} |")
print()
print("Cells: median ms per two-person window (8 steps, guidance) / GFLOP/s on the work done;")
print("the cached window does about a third of the full window's FLOPs. Ratios: dyad time over")
print("PyTorch eager time (< 1: dyad faster; goals: full <= 1.11x, cached <= 0.33x). matmul: 2048^2")
print("fp32 GFLOP/s (torch: best of 2048/4096, the machine's ceiling); cached % of ceiling: the cached")
print("window's GFLOP/s on the work it does over that ceiling (goal >= 70 %).")
if noisy:
    print()
    print("WARNING: the machine was not quiet; these blocks (marked *) are contaminated:")
    for n in noisy:
        print(f"  - {n}")
    print("Rerun when nothing else is running.")
EOF
