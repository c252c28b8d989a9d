#!/usr/bin/env python3
"""Golden onsets for the evaluator's beat alignment, computed with librosa.

Writes crates/data/tests/fixtures/audio/onsets_golden.json, read by
`offline_onsets_match_librosa` in crates/data/tests/audio_golden.rs. CI never runs this
script; rerun it by hand after changing a test signal:

    python3 -m venv out/venv && out/venv/bin/pip install librosa==0.11.0
    out/venv/bin/python tools/onset_golden.py

What BA reads (crates/eval/src/metrics/beat_align.rs, as BEAT / EMAGE compute it): the
speech at 16 kHz, `librosa.onset.onset_detect(y=y, sr=16000, hop_length=512, units=...)`
with every other argument at its default (n_fft 2048, whole-clip normalisation, default
peak picking). The signals are the ones of tools/audio_golden.py (the same LCG, quantised to
16-bit integers, checksummed), rebuilt bit-exactly in Rust; the two long ones are 20 s of
the speech-like signal (the length of a synthetic test clip) with other seeds.
"""
import json
import os
import sys

import librosa
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from audio_golden import checksum, click_track, quantise, speech_like  # noqa: E402

SR = 16000
HOP = 512


def signals():
    return {
        "clicks": click_track(SR, 3.0, [0.2, 0.55, 0.9, 1.3, 1.45, 2.0, 2.35, 2.7]),
        "speech": speech_like(SR, 3.0, 12345),
        "speech_20s_a": speech_like(SR, 20.0, 4242),
        "speech_20s_b": speech_like(SR, 20.0, 4243),
    }


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, "..", "crates", "data", "tests", "fixtures", "audio", "onsets_golden.json")
    out = {
        "generator": "tools/onset_golden.py",
        "librosa": librosa.__version__,
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "sample_rate": SR,
        "hop": HOP,
        "signals": {},
    }
    for name, x in signals().items():
        q = quantise(x)
        y = (q / 32768.0).astype(np.float32)
        frames = librosa.onset.onset_detect(y=y, sr=SR, hop_length=HOP, units="frames")
        times = librosa.onset.onset_detect(y=y, sr=SR, hop_length=HOP, units="time")
        out["signals"][name] = {
            "seconds": len(q) / SR,
            "len": int(len(q)),
            "checksum": checksum(q),
            "frames": [int(f) for f in frames],
            "times": [float(t) for t in times],
        }
    with open(path, "w") as f:
        json.dump(out, f, separators=(",", ":"))
    print(f"wrote {os.path.normpath(path)} ({os.path.getsize(path)} bytes) with librosa {librosa.__version__}")


if __name__ == "__main__":
    main()
