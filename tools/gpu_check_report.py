#!/usr/bin/env python3
"""The table of tools/gpu_check.sh: GPU against Flex, from the files the script wrote.

usage: gpu_check_report.py <work dir> <gpu backend> <adapter> <build s> <run s>

Reads <work>/train-<backend>-<precision>/log.jsonl, <work>/generate-<backend>/motion.npz,
<work>/bench-*.out (the `dyad bench --json` objects) and <work>/times.tsv; prints one Markdown
table, writes it to <work>/report.md and the numbers to <work>/report.json, and exits 1 when a
comparison is outside its tolerance. Pure Python (no numpy): it runs on a bare GPU machine.

Tolerances, and why:
- Training, f32: the two runs start from the same weights (drawn on Flex for every backend)
  and see the same batches, noise, steps and masks (drawn on the CPU); dropout is off. They
  differ only by the kernels' summation order (f32 rounding, ~1e-7 relative at step 1), and
  training amplifies that: measured on lavapipe (2026-12-21), the motion loss differs by
  1.6e-7 at step 1, 2e-6 at step 5, 6.5e-5 at step 10, 2.9e-3 at step 15 and 2-5e-2 after
  step 20 (a factor 30-45 per 5 steps), while the trajectory loss stays within 1e-6. The
  same growth comes from Flex alone: `train.lr` changed by 1e-7 relative gives 9e-7 at step
  10, 3.3e-5 at step 15 and 7e-4 at step 20. So the first 5 steps must agree to 1e-4: a wrong
  forward kernel moves step 1 and a wrong gradient moves step 2 by far more than that. Over
  all 30 steps the bound is 10 %: it only catches a training that goes wrong (diverges,
  stalls, NaN). The report prints both figures.
- Training, f16/bf16: each backend rounds to the half type in its own places (fused kernels,
  different accumulation), so the runs are compared against Flex at the same precision with
  the half type's own rounding as the scale: steps 1-5 within 1 % (f16, 11 significant bits)
  or 3 % (bf16, 8 bits), and 20 % / 30 % over 30 steps (the f32 run's chaotic growth, started
  from the half type's larger step-1 difference). A device that cannot compute in the type
  must refuse it with one clear line (Burn's `supports_dtype`); that counts as the expected
  result.
- Frames: both sides sample with the same CPU-drawn noise, so they differ only by f32 rounding
  carried through 8 diffusion steps per window and 40 auto-regressive windows (each window
  conditions on the last played frames). 6D rotation entries (in [-1, 1]) within 1e-2 and root
  positions within 1 cm over the whole 20 s clip; the first second is also shown.
"""

import ast
import json
import math
import os
import struct
import sys
import zipfile
from array import array

TRAIN_TOL = {  # precision: (max relative over steps 1-5, max relative over the 30 steps)
    "f32": (1e-4, 1e-1),
    "f16": (1e-2, 2e-1),
    "bf16": (3e-2, 3e-1),
}
EARLY_STEPS = 5
ROT_TOL, ROOT_TOL = 1e-2, 1e-2  # 6D entries, metres
ROT6D, ROOT = range(0, 390), range(390, 393)


def read_npy(raw):
    """(shape, float values) of a little-endian f4 .npy file's bytes."""
    if raw[:6] != b"\x93NUMPY":
        raise ValueError("not a .npy file")
    major = raw[6]
    if major == 1:
        (n,) = struct.unpack("<H", raw[8:10])
        start = 10
    else:
        (n,) = struct.unpack("<I", raw[8:12])
        start = 12
    header = ast.literal_eval(raw[start : start + n].decode("latin1"))
    if header["descr"] != "<f4" or header["fortran_order"]:
        raise ValueError(f"unsupported .npy layout {header}")
    values = array("f")
    values.frombytes(raw[start + n :])
    return tuple(header["shape"]), values


def read_npz(path):
    with zipfile.ZipFile(path) as z:
        return {name[:-4]: read_npy(z.read(name)) for name in z.namelist() if name.endswith(".npy")}


def train_log(work, backend, precision):
    """Per-step motion and trajectory losses and the validation total, or None."""
    path = os.path.join(work, f"train-{backend}-{precision}", "log.jsonl")
    if not os.path.exists(path):
        return None
    motion, trajectory, valid = [], [], None
    for line in open(path):
        if not line.strip():
            continue
        r = json.loads(line)
        if r["kind"] == "train":
            motion.append(r["motion/loss"])
            trajectory.append(r["trajectory/loss"])
        elif r["kind"] == "valid":
            valid = r.get("total")
    return {"motion": motion, "trajectory": trajectory, "valid": valid}


def failure(work, label):
    path = os.path.join(work, f"{label}.err")
    return open(path).read().strip() if os.path.exists(path) else None


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-12)


def compare_training(work, gpu, precision):
    ref, got = train_log(work, "flex", precision), train_log(work, gpu, precision)
    row = {"check": f"train 30 steps, {precision}", "precision": precision}
    err_gpu, err_flex = failure(work, f"train-{gpu}-{precision}"), failure(work, f"train-flex-{precision}")
    if err_gpu or err_flex or not ref or not got:
        message = err_gpu or err_flex or "no log"
        refused = "cannot compute in" in message
        row.update(ok=refused and precision != "f32", refused=message)
        return row
    steps = min(len(ref["motion"]), len(got["motion"]))
    first = max(
        rel(got[k][i], ref[k][i])
        for k in ("motion", "trajectory")
        for i in range(min(EARLY_STEPS, steps))
    )
    worst = max(rel(got[k][i], ref[k][i]) for k in ("motion", "trajectory") for i in range(steps))
    finite = all(math.isfinite(v) for k in ("motion", "trajectory") for v in got[k])
    tol_first, tol_all = TRAIN_TOL[precision]
    row.update(
        steps=steps,
        flex_first=ref["motion"][0],
        gpu_first=got["motion"][0],
        flex_last=ref["motion"][steps - 1],
        gpu_last=got["motion"][steps - 1],
        flex_valid=ref["valid"],
        gpu_valid=got["valid"],
        rel_first=first,
        rel_max=worst,
        tol=f"{tol_first:g} steps 1-{EARLY_STEPS}, {tol_all:g} all",
        ok=finite and steps == 30 and first <= tol_first and worst <= tol_all,
    )
    return row


def compare_frames(work, gpu):
    row = {"check": "generate 20 s, one bundle"}
    paths = [os.path.join(work, f"generate-{b}", "motion.npz") for b in ("flex", gpu)]
    err = failure(work, f"generate-{gpu}") or failure(work, "generate-flex")
    if err or not all(os.path.exists(p) for p in paths):
        row.update(ok=False, refused=err or "no motion.npz")
        return row
    ref, got = (read_npz(p) for p in paths)
    rot = root = rot_1s = root_1s = 0.0
    frames = None
    for person in ("a", "b"):
        (shape, a), (shape_b, b) = ref[person], got[person]
        if shape != shape_b:
            row.update(ok=False, refused=f"frame counts differ: {shape} vs {shape_b}")
            return row
        frames, width = shape
        for f in range(frames):
            o = f * width
            dr = max(abs(a[o + c] - b[o + c]) for c in ROT6D)
            dp = max(abs(a[o + c] - b[o + c]) for c in ROOT)
            rot, root = max(rot, dr), max(root, dp)
            if f < 30:
                rot_1s, root_1s = max(rot_1s, dr), max(root_1s, dp)
    row.update(
        frames=frames,
        rot_max=rot,
        root_max=root,
        rot_1s=rot_1s,
        root_1s=root_1s,
        tol=f"6D {ROT_TOL:g}, root {ROOT_TOL:g} m",
        ok=rot <= ROT_TOL and root <= ROOT_TOL,
    )
    return row


def bench(work, label):
    path = os.path.join(work, f"{label}.out")
    try:
        return json.loads(open(path).read().strip().splitlines()[-1])
    except (OSError, IndexError, json.JSONDecodeError):
        return None


def fmt(v, spec=".4g"):
    return "-" if v is None else format(v, spec)


def main():
    work, gpu, adapter, build_s, run_s = sys.argv[1:6]
    times = {}
    for line in open(os.path.join(work, "times.tsv")):
        label, seconds, rc = line.rstrip("\n").split("\t")
        times[label] = (float(seconds), int(rc))
    rows = [compare_training(work, gpu, p) for p in ("f32", "f16", "bf16")]
    rows.append(compare_frames(work, gpu))
    lines = [
        f"GPU check: {gpu} on {adapter} against flex (CPU); build {build_s} s, checks {run_s} s",
        "",
        "| check | flex | " + gpu + " | difference | tolerance | result |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "refused" in r:
            verdict = "ok (refused, one line)" if r["ok"] else "FAIL"
            lines.append(f"| {r['check']} | | {r['refused']} | | | {verdict} |")
        elif r["check"].startswith("train"):
            p = r["precision"]
            t = times.get(f"train-flex-{p}", (0, 0))[0], times.get(f"train-{gpu}-{p}", (0, 0))[0]
            lines.append(
                f"| {r['check']}: motion loss step 1 / 30, valid | "
                f"{fmt(r['flex_first'])} / {fmt(r['flex_last'])}, {fmt(r['flex_valid'])} ({t[0]:.0f} s) | "
                f"{fmt(r['gpu_first'])} / {fmt(r['gpu_last'])}, {fmt(r['gpu_valid'])} ({t[1]:.0f} s) | "
                f"rel. steps 1-{EARLY_STEPS} {fmt(r['rel_first'], '.2e')}, max {fmt(r['rel_max'], '.2e')} | {r['tol']} | "
                f"{'ok' if r['ok'] else 'FAIL'} |"
            )
        else:
            t = times.get("generate-flex", (0, 0))[0], times.get(f"generate-{gpu}", (0, 0))[0]
            lines.append(
                f"| {r['check']}: {r['frames']} frames x 2 | ({t[0]:.0f} s) | ({t[1]:.0f} s) | "
                f"max 6D {fmt(r['rot_max'], '.2e')}, root {fmt(r['root_max'], '.2e')} m "
                f"(first 1 s: {fmt(r['rot_1s'], '.2e')}, {fmt(r['root_1s'], '.2e')} m) | {r['tol']} | "
                f"{'ok' if r['ok'] else 'FAIL'} |"
            )
    benches = {}
    for path in ("full", "cached"):
        b = bench(work, f"bench-{path}")
        benches[path] = b
        if b is None:
            lines.append(f"| bench paper {path} window | | {failure(work, 'bench-' + path) or 'no output'} | | | FAIL |")
            continue
        d, s = b["denoiser"], b["two_person_step"]
        mem = b.get("device_memory_mib")
        lines.append(
            f"| bench paper {path} window ({b['windows']} timed) | | denoiser {d['median_ms']:.1f} ms, "
            f"two-person step {s['median_ms']:.1f} ms (RTF {s['real_time_factor']:.2f}), "
            f"pool {fmt(mem, '.0f')} MiB | | | measured |"
        )
    trains = sorted(
        (int(f[len("bench-train-") : -4]), f) for f in os.listdir(work) if f.startswith("bench-train-") and f.endswith(".out")
    )
    if not trains:
        lines.append("| bench --train | | (not in this dyad yet) | | | - |")
    for batch, f in trains:
        b = bench(work, f[:-4])
        if b is None:
            lines.append(f"| bench --train batch {batch} | | {failure(work, f[:-4]) or 'no output'} | | | FAIL |")
            continue
        wps = b.get("windows_per_s", b.get("windows_per_second"))
        mem = b.get("device_memory_mib")
        size = b.get("what", "").split("size ")[-1] or "?"
        lines.append(
            f"| bench --train {size} batch {batch} ({b.get('runs', '?')} timed steps) | | {fmt(wps, '.1f')} windows/s, "
            f"{fmt(b.get('step_ms_median'), '.0f')} ms per step, pool {fmt(mem, '.0f')} MiB | | | measured |"
        )
    table = "\n".join(lines)
    print(table)
    with open(os.path.join(work, "report.md"), "w") as f:
        f.write(table + "\n")
    with open(os.path.join(work, "report.json"), "w") as f:
        json.dump({"adapter": adapter, "rows": rows, "bench": benches, "times": times}, f, indent=1)
    bad = [r["check"] for r in rows if not r["ok"]] + [p for p, b in benches.items() if b is None]
    if bad:
        print(f"\nFAILED: {', '.join(bad)}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
