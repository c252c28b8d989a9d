#!/usr/bin/env python3
"""Write `<clip>.tokens.npy` files with the official SpeechTokenizer (SPEC 3.2, option 1).

The paper ("It Takes Two", supplementary "Speech Tokenization") uses the first RVQ layer of
SpeechTokenizer's `speechtokenizer_snake` checkpoint: one semantic token per 20 ms (50 Hz,
codebook 1024). dyad cannot bundle those weights, so users who have them run this script once
over their data; `dyad prepare` / `dyad features` then read the tokens instead of using the
built-in MFCC + k-means tokenizer.

Requirements (not needed by dyad itself):
    pip install speechtokenizer torch torchaudio numpy
    # checkpoint + config, e.g. speechtokenizer_snake from
    # https://huggingface.co/fnlp/AnyGPT-speech-modules/tree/main/speechtokenizer

Usage:
    python3 tools/speechtokenizer_export.py --config config.json --ckpt SpeechTokenizer.pt \
        data/clips/*.wav [--device cuda] [--overwrite]

For every `X.wav` it writes `X.tokens.npy` next to it: a 1-D int64 array, token t covering
audio from t*20 ms (SpeechTokenizer's encoder hop of 320 samples at 16 kHz). Stereo is
averaged to mono and audio is resampled to the model's rate, as dyad does. Files are written
atomically (temporary name, then rename), so an interrupted run never leaves a partial file.
"""
import argparse
import os
import sys


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", required=True, help="SpeechTokenizer config.json")
    parser.add_argument("--ckpt", required=True, help="SpeechTokenizer checkpoint (.pt)")
    parser.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    parser.add_argument("--overwrite", action="store_true", help="replace existing .tokens.npy files")
    parser.add_argument("wavs", nargs="+", help="WAV files")
    args = parser.parse_args()

    import numpy as np
    import torch
    import torchaudio
    from speechtokenizer import SpeechTokenizer

    model = SpeechTokenizer.load_from_checkpoint(args.config, args.ckpt).to(args.device)
    model.eval()

    for path in args.wavs:
        out = os.path.splitext(path)[0] + ".tokens.npy"
        if os.path.exists(out) and not args.overwrite:
            print(f"skip {out} (exists; pass --overwrite)")
            continue
        wav, sr = torchaudio.load(path)  # [channels, samples]
        if wav.numel() == 0:
            sys.exit(f"error: {path}: no samples")
        wav = wav.mean(dim=0, keepdim=True)  # stereo -> mean, as dyad does
        if sr != model.sample_rate:
            wav = torchaudio.functional.resample(wav, sr, model.sample_rate)
        with torch.no_grad():
            codes = model.encode(wav.unsqueeze(0).to(args.device))  # [n_q, batch, frames]
        semantic = codes[0, 0].cpu().numpy().astype(np.int64)  # first RVQ layer
        tmp = out + ".tmp.npy"
        np.save(tmp, semantic)
        os.replace(tmp, out)
        print(f"{out}: {len(semantic)} tokens ({len(semantic) / 50.0:.2f} s at 50 Hz)")


if __name__ == "__main__":
    main()
