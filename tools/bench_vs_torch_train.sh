#!/usr/bin/env bash
# dyad's training throughput next to the PyTorch anchor's (../shared/bench/torch_train_step.py),
# on the same machine, in interleaved rounds; prints one table with the ratios (issue 25).
# Called as `tools/bench_vs_torch.sh --train [runs]` (or directly).
#
# One round runs, for every size and thread count: `dyad bench --train` with the anchor's
# objective (`--loss anchor`: MSE on x0 + 0.5 x frame-difference MSE) and with dyad's own
# (`--loss dyad`: L_samp and the FK terms), once per dyad matmul of MATMULS, then the anchor in
# f32 and with `--bf16` (PyTorch's own autocast). A ratio is dyad's windows/s over the f32
# anchor's of the same round; the table shows the median over rounds with the range. Every
# process runs under /usr/bin/time, whose maximum resident set size is the peak-RSS column (the
# same measure for both; dyad also reports its own VmHWM).
#
#   tools/bench_vs_torch.sh --train [runs]     (default $RUNS or 5 timed steps per block)
#
# Environment:
#   TORCH_PY     python with torch; default .venv-torch/bin/python (../shared/bench/README.md)
#   ANCHOR       default ../shared/bench/torch_train_step.py
#   SIZES        default "paper" (also camdm, tiny for dyad only: the anchor has no tiny)
#   THREADS      default "2"
#   BATCH        windows per step, default 64
#   WARMUP       untimed steps per block, default 2
#   ROUNDS       default 3
#   LOSSES       dyad's objectives, default "anchor dyad"
#   MATMULS      dyad's training matmuls, default "default f32" (the process default, and
#                DYAD_MATMUL=f32); rows whose results are identical are still run separately
#   TORCH_BF16   1 (default) also runs the anchor with --bf16; 0 skips it
#   PROFILE      cargo profile for dyad, default dev (the test build)
#
# Run it on a quiet machine (load average well below the core count, nothing else running):
# every block reports the CPU share other processes used while it ran, niced ones included, and
# the table lists the blocks above 5 %.
set -euo pipefail

cd "$(dirname "$0")/.."
RUNS="${1:-${RUNS:-5}}"
TORCH_PY="${TORCH_PY:-.venv-torch/bin/python}"
ANCHOR="${ANCHOR:-../shared/bench/torch_train_step.py}"
SIZES="${SIZES:-paper}"
THREADS="${THREADS:-2}"
BATCH="${BATCH:-64}"
WARMUP="${WARMUP:-2}"
ROUNDS="${ROUNDS:-3}"
LOSSES="${LOSSES:-anchor dyad}"
MATMULS="${MATMULS:-default f32}"
TORCH_BF16="${TORCH_BF16:-1}"
PROFILE="${PROFILE:-dev}"

if [[ ! -x "$TORCH_PY" ]]; then
    echo "error: no python with torch at $TORCH_PY: set TORCH_PY or follow ../shared/bench/README.md" >&2
    exit 1
fi
if [[ ! -f "$ANCHOR" ]]; then
    echo "error: anchor script $ANCHOR not found: set ANCHOR" >&2
    exit 1
fi
if [[ ! -x /usr/bin/time ]]; then
    echo "error: /usr/bin/time not found (Debian package 'time'): it measures the peak RSS" >&2
    exit 1
fi

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
cores="$(nproc)"
if awk -v c="$cores" '{ exit !($1 > c / 4) }' /proc/loadavg; then
    echo "WARNING: load average $(cut -d' ' -f1 /proc/loadavg) on $cores cores: the machine is not quiet" >&2
fi
cargo build --profile "$PROFILE" >&2
dir="debug"
[[ "$PROFILE" != "dev" ]] && dir="$PROFILE"
DYAD="target/$dir/dyad"

OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
# Runs "$@" under /usr/bin/time; appends its JSON line with the round, the peak RSS (MiB) and
# the extra fields of $EXTRA to $OUT/$file.
measured() {
    local file="$1" extra="$2"
    shift 2
    /usr/bin/time -f '%M' -o "$OUT/rss" "$@" >"$OUT/line"
    local rss_kib
    rss_kib="$(tail -n1 "$OUT/rss")"
    python3 - "$OUT/line" "$rss_kib" "$extra" >>"$OUT/$file" <<'EOF'
import json, sys
line = [l for l in open(sys.argv[1]) if l.startswith("{")][-1]
r = json.loads(line)
r["max_rss_mib"] = int(sys.argv[2]) / 1024
r.update(json.loads(sys.argv[3]))
print(json.dumps(r))
EOF
}

for round in $(seq 1 "$ROUNDS"); do
    for size in $SIZES; do
        for threads in $THREADS; do
            for loss in $LOSSES; do
                for matmul in $MATMULS; do
                    echo "[round $round/$ROUNDS] [dyad, loss $loss, matmul $matmul] $size, $threads thread(s), batch $BATCH" >&2
                    extra="{\"round\": $round, \"size\": \"$size\", \"matmul_choice\": \"$matmul\"}"
                    args=(bench --train --size "$size" --threads "$threads" --batch "$BATCH"
                        --loss "$loss" --runs "$RUNS" --warmup "$WARMUP" --json)
                    if [[ "$matmul" == default ]]; then
                        measured dyad.jsonl "$extra" env -u DYAD_MATMUL "$DYAD" "${args[@]}"
                    else
                        measured dyad.jsonl "$extra" env DYAD_MATMUL="$matmul" "$DYAD" "${args[@]}"
                    fi
                done
            done
            [[ "$size" == tiny ]] && continue
            for bf16 in 0 $([[ "$TORCH_BF16" == 1 ]] && echo 1); do
                flag=""
                [[ "$bf16" == 1 ]] && flag="--bf16"
                echo "[round $round/$ROUNDS] [anchor${flag:+ $flag}] $size, $threads thread(s), batch $BATCH" >&2
                measured torch.jsonl "{\"round\": $round}" env OMP_NUM_THREADS="$threads" \
                    "$TORCH_PY" "$ANCHOR" --size "$size" --threads "$threads" --batch "$BATCH" \
                    --runs "$RUNS" --warmup "$WARMUP" $flag
            done
        done
    done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2

python3 - "$OUT/dyad.jsonl" "$OUT/torch.jsonl" <<'EOF'
import json, os, statistics, sys

read = lambda p: [json.loads(l) for l in open(p) if l.strip()] if os.path.exists(p) else []
dyad, torch = read(sys.argv[1]), read(sys.argv[2])
noisy = []

def load(r, who):
    other = (r.get("other_cpu_frac") or 0) + (r.get("niced_cpu_frac") or 0)
    if other > 0.05:
        noisy.append(f"round {r['round']} {r['size']} {r['threads']}t {who} "
                     f"(other processes: {other:.0%} of the CPU)")

for r in dyad:
    load(r, f"dyad loss {r['loss']} matmul {r['matmul_choice']}")
for r in torch:
    load(r, f"torch{' bf16' if r['bf16'] else ''}")

def anchor(size, threads, rnd, bf16):
    for t in torch:
        if (t["size"], t["threads"], t["round"], t["bf16"]) == (size, threads, rnd, bf16):
            return t
    return None

def med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None

def ratio(values):
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    m = statistics.median(values)
    return f"{m:.2f}x ({min(values):.2f}-{max(values):.2f})" if len(values) > 1 else f"{m:.2f}x"

fmt = lambda v, f="{:.2f}": f.format(v) if v is not None else "-"
rows = {}
for r in dyad:
    rows.setdefault((r["size"], r["threads"], r["loss"], r["matmul_choice"], r["matmul"]), []).append(r)
print("| size | threads | batch | dyad loss | dyad matmul | dyad windows/s | dyad step ms | torch f32 windows/s | dyad / torch f32 | torch bf16 windows/s | dyad / torch bf16 | dyad peak RSS MiB | torch f32 peak RSS MiB |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for k in sorted(rows, key=lambda k: (k[0] != "paper", k[0], -k[1], k[2], k[3])):
    rs = rows[k]
    f32 = [anchor(k[0], k[1], r["round"], False) for r in rs]
    bf = [anchor(k[0], k[1], r["round"], True) for r in rs]
    over = lambda a, b: a["windows_per_s"] / b["windows_per_s"] if a and b else None
    print(f"| {k[0]} | {k[1]} | {rs[0]['batch']} | {k[2]} | {k[4]} "
          f"| {fmt(med([r['windows_per_s'] for r in rs]))} | {fmt(med([r['step_ms_median'] for r in rs]), '{:.0f}')} "
          f"| {fmt(med([t['windows_per_s'] for t in f32 if t]))} | {ratio([over(r, t) for r, t in zip(rs, f32)])} "
          f"| {fmt(med([t['windows_per_s'] for t in bf if t]))} | {ratio([over(r, t) for r, t in zip(rs, bf)])} "
          f"| {fmt(med([r['max_rss_mib'] for r in rs]), '{:.0f}')} "
          f"| {fmt(med([t['max_rss_mib'] for t in f32 if t]), '{:.0f}')} |")
n = max((len(v) for v in rows.values()), default=0)
print()
print(f"Cells: the median over {n} round(s) of each block's median step; windows/s = batch / median")
print("step time. Ratios: dyad's windows/s over the anchor's of the same round (> 1: dyad faster),")
print("median over rounds (range). dyad loss anchor: the anchor's objective (MSE on x0 + 0.5 x")
print("frame-difference MSE); dyad: dyad's own (L_samp + FK position, velocity, smoothness, foot")
print("terms). Both trainers: dropout 0.2, partner masking 0.15, clipping at 1.0, AdamW, EMA 0.999.")
print("Peak RSS: /usr/bin/time's maximum resident set size of the whole process (warm-up and")
print("timed steps). torch bf16: the anchor's --bf16 (torch.autocast on the CPU).")
if noisy:
    print()
    print("WARNING: the machine was not quiet; these blocks are contaminated:")
    for n in noisy:
        print(f"  - {n}")
    print("Rerun when nothing else is running.")
EOF
