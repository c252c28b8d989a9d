#!/usr/bin/env python3
"""Golden values for dyad's audio features, computed with librosa.

Writes crates/data/tests/fixtures/audio/librosa_golden.json, read by
crates/data/tests/audio_golden.rs. CI never runs this script; rerun it by hand after changing a
test signal:

    pip install librosa==0.11.0
    python3 tools/audio_golden.py

`python3 tools/audio_golden.py --lcg SEED N` prints the first N outputs of the LCG (needs
neither librosa nor numpy); `lcg_mirrors_the_python_generator` in audio_golden.rs holds them.

The test signals are not stored. They are regenerated bit-exactly in Rust from the parameters
stored here: every random number comes from the 64-bit LCG below (integer arithmetic, identical
in both languages) and every signal is quantised to 16-bit integers, so one-ulp differences
between numpy's and Rust's sin/exp cannot change a sample. A checksum of the quantised samples
is stored so the Rust test can prove it rebuilt the same signal.

Settings (SPEC 3.2): n_fft = 2048 at both rates (passed explicitly to librosa and to our
functions; at 48 kHz this is a 43 ms window, what matters is equal arguments), periodic Hann,
center=True with librosa 0.11's default pad_mode="constant" (zeros), 27 Slaney mel bands,
fmax 8000, natural log floored at 1e-6; onset_strength / onset_detect with librosa's defaults.
"""
import json
import math
import os
import sys

try:
    import librosa
    import numpy as np
    import scipy
    import scipy.ndimage
except ImportError:
    if sys.argv[1:2] != ["--lcg"]:
        raise

MASK = (1 << 64) - 1


class Lcg:
    """Knuth's MMIX LCG; uniform() = top 53 bits / 2^53. Mirrored in audio_golden.rs."""

    def __init__(self, seed):
        self.state = seed & MASK

    def next_u64(self):
        self.state = (self.state * 6364136223846793005 + 1442695040888963407) & MASK
        return self.state

    def uniform(self):
        return (self.next_u64() >> 11) / float(1 << 53)


def quantise(x):
    return np.clip(np.round(x * 32767.0), -32768, 32767).astype(np.int64)


def checksum(q):
    # sum over i of (i + 1) * (q_i + 40000), mod 2^61 - 1: order-sensitive, integer-exact.
    p = (1 << 61) - 1
    total = 0
    for i, v in enumerate(q.tolist()):
        total = (total + (i + 1) * (v + 40000)) % p
    return total


def click_track(sr, seconds, times):
    t = np.arange(int(sr * seconds)) / sr
    x = np.zeros_like(t)
    for t0 in times:
        d = t - t0
        m = (d >= 0) & (d < 0.05)
        x[m] += 0.8 * np.exp(-d[m] / 0.01) * np.sin(2 * np.pi * 1500.0 * d[m])
    return x


def speech_like(sr, seconds, seed):
    """Syllables of a harmonic voice (f0 120 Hz +- 30 Hz) through two formants, some with a
    noise burst in front, over faint noise. Every choice comes from the LCG."""
    rng = Lcg(seed)
    n = int(sr * seconds)
    t = np.arange(n) / sr
    noise = np.array([rng.uniform() - 0.5 for _ in range(n)])
    x = 0.002 * noise
    # phase of f0(t) = 120 + 30 sin(2 pi 0.7 t), integrated analytically
    base_phase = 2 * np.pi * (120.0 * t - 30.0 / (2 * np.pi * 0.7) * np.cos(2 * np.pi * 0.7 * t))
    start = 0.15
    while True:
        dur = 0.12 + 0.18 * rng.uniform()
        gap = 0.03 + 0.17 * rng.uniform()
        f1 = 300.0 + 600.0 * rng.uniform()
        f2 = 900.0 + 1600.0 * rng.uniform()
        loud = 0.3 + 0.7 * rng.uniform()
        fric = rng.uniform() < 0.4
        if start + dur > seconds - 0.1:
            break
        d = t - start
        m = (d >= 0) & (d < dur)
        dm = d[m]
        env = np.minimum(1.0, dm / 0.02) * np.minimum(1.0, (dur - dm) / 0.06)
        voice = np.zeros_like(dm)
        f0 = 120.0 + 30.0 * np.sin(2 * np.pi * 0.7 * t[m])
        for h in range(1, 21):
            fh = h * f0
            amp = np.exp(-(((fh - f1) / 200.0) ** 2)) + 0.5 * np.exp(-(((fh - f2) / 300.0) ** 2)) + 0.02
            voice += amp * np.sin(h * base_phase[m])
        x[m] += 0.12 * loud * env * voice
        if fric:
            fm = (d >= -0.04) & (d < 0.0)
            x[fm] += 0.15 * noise[fm] * 2.0
        start += dur + gap
    return x


def signals(sr):
    return {
        "clicks": ("clicks", click_track(sr, 3.0, [0.2, 0.55, 0.9, 1.3, 1.45, 2.0, 2.35, 2.7])),
        "speech": ("speech", speech_like(sr, 3.0, 12345)),
    }


def r6(a):
    return [round(float(v), 6) for v in np.asarray(a).ravel()]


def case(sr, fps, n_fft):
    hop = sr // fps
    assert hop * fps == sr
    out = {"sample_rate": sr, "fps": fps, "n_fft": n_fft, "hop": hop, "signals": {}}
    for name, (_, x) in signals(sr).items():
        q = quantise(x)
        y = (q / 32768.0).astype(np.float32)
        mel = librosa.feature.melspectrogram(y=y, sr=sr, n_fft=n_fft, hop_length=hop, n_mels=27,
                                             fmax=8000, htk=False)
        logmel = np.log(np.maximum(mel, 1e-6))
        env = librosa.onset.onset_strength(y=y, sr=sr, hop_length=hop, n_fft=n_fft)
        onsets = librosa.onset.onset_detect(onset_envelope=env, sr=sr, hop_length=hop, units="frames")
        rms = librosa.feature.rms(y=y, frame_length=n_fft, hop_length=hop, center=True)[0]
        impulses = np.zeros_like(rms, dtype=np.float64)
        impulses[onsets] = rms[onsets]
        smooth = scipy.ndimage.gaussian_filter1d(impulses, sigma=2.0, mode="reflect", truncate=4.0)
        rhythm = smooth / smooth.max() if smooth.max() > 0 else smooth
        out["signals"][name] = {
            "len": int(len(q)),
            "checksum": checksum(q),
            "frames": int(logmel.shape[1]),
            "log_mel": r6(logmel.T),
            "onset_strength": r6(env),
            "onsets": [int(o) for o in onsets],
            "rms": r6(rms),
            "rhythm": r6(rhythm),
        }
    return out


def peak_cases():
    rng = Lcg(777)
    cases = []
    for params in [(0, 1, 2, 3, 0, 0.07), (0, 1, 3, 4, 0, 0.07), (3, 3, 3, 5, 10, 0.5), (1, 2, 2, 1, 2, 0.05)]:
        x = np.array([rng.uniform() for _ in range(200)]) ** 3
        pre_max, post_max, pre_avg, post_avg, wait, delta = params
        peaks = librosa.util.peak_pick(x, pre_max=pre_max, post_max=post_max, pre_avg=pre_avg,
                                       post_avg=post_avg, delta=delta, wait=wait)
        cases.append({"params": list(params), "x": [float(v) for v in x], "peaks": [int(p) for p in peaks]})
    return cases


def mfcc_case():
    sr = 16000
    x = speech_like(sr, 2.0, 999)
    q = quantise(x)
    y = (q / 32768.0).astype(np.float32)
    mel = librosa.feature.melspectrogram(y=y, sr=sr, n_fft=512, hop_length=320, n_mels=40, fmax=8000)
    mfcc = librosa.feature.mfcc(S=librosa.power_to_db(mel, top_db=None), n_mfcc=13)
    delta = librosa.feature.delta(mfcc.astype(np.float64), width=9, order=1)
    return {"sample_rate": sr, "seed": 999, "seconds": 2.0, "len": int(len(q)), "checksum": checksum(q),
            "n_fft": 512, "hop": 320, "n_mels": 40, "frames": int(mfcc.shape[1]),
            "mfcc": r6(mfcc.T), "delta_interior_from": 4, "delta": r6(delta.T)}


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, "..", "crates", "data", "tests", "fixtures", "audio", "librosa_golden.json")
    data = {
        "generator": "tools/audio_golden.py",
        "librosa": librosa.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": sys.version.split()[0],
        "stft_pad_mode": "constant",
        "cases": [case(48000, 30, 2048), case(16000, 25, 2048)],
        "peak_pick": peak_cases(),
        "mfcc": mfcc_case(),
    }
    with open(path, "w") as f:
        json.dump(data, f, separators=(",", ":"))
    print(f"wrote {os.path.normpath(path)} ({os.path.getsize(path)} bytes) with librosa {librosa.__version__}")


def print_lcg(seed, n):
    rng = Lcg(seed)
    for _ in range(n):
        print(f"{rng.next_u64()}")
    print(f"uniform() of a fresh Lcg({seed}): {Lcg(seed).uniform()!r}")


if __name__ == "__main__" and sys.argv[1:2] == ["--lcg"]:
    print_lcg(int(sys.argv[2], 0), int(sys.argv[3]))
elif __name__ == "__main__":
    main()
