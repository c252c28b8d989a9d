//! Speech-like audio from a [`PersonScript`]: 16 kHz mono samples in `[-1, 1]`.
//!
//! Each voiced syllable is a harmonic source (all harmonics of f0 below 4 kHz, amplitude
//! 1/k like a glottal pulse train) shaped by three vowel formants, times a syllable envelope
//! (25 ms raised-cosine attack starting exactly at the onset, 40 ms raised-cosine release),
//! with a short noise burst just before the onset (a consonant). The pitch contour is
//! per phrase: a declination from +8 % to -8 % of the voice's f0 over the phrase, plus a 6 %
//! raise on stressed syllables. A uniform noise floor covers the whole clip.
//!
//! Formants are applied per harmonic as resonance weights `1 / (1 + ((k f0 - F) / B)^2)`
//! (a source-filter model evaluated in the frequency domain; Fant, *Acoustic Theory of Speech
//! Production*, 1960). Formant frequencies are the adult male averages of Peterson & Barney
//! (1952) for /a/ /i/ /u/ /e/ /o/, scaled per voice.

use super::script::{PersonScript, VOWELS};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Peterson & Barney (1952) F1, F2, F3 in Hz for /a/ /i/ /u/ /e/ /o/ (men).
const FORMANTS: [[f64; 3]; VOWELS] = [
    [730.0, 1090.0, 2440.0],
    [270.0, 2290.0, 3010.0],
    [300.0, 870.0, 2240.0],
    [530.0, 1840.0, 2480.0],
    [570.0, 840.0, 2410.0],
];
/// Formant bandwidths in Hz (F1, F2, F3).
const BANDWIDTHS: [f64; 3] = [90.0, 110.0, 170.0];
const MAX_HARMONIC_HZ: f64 = 4000.0;
const ATTACK: f64 = 0.025;
const RELEASE: f64 = 0.040;
const BURST: f64 = 0.015;

/// A speaker's voice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Voice {
    /// Mean fundamental frequency in Hz.
    pub f0: f64,
    /// Formant scale (1 for a long vocal tract, ~1.15 for a short one).
    pub formant_scale: f64,
    /// Peak amplitude of a stressed syllable.
    pub gain: f64,
}

impl Voice {
    /// A random voice: low (f0 100-140 Hz) or high (f0 180-240 Hz, formants x1.15).
    pub fn random(rng: &mut ChaCha8Rng) -> Voice {
        let high = rng.random_bool(0.5);
        let f0 = if high {
            rng.random_range(180.0..240.0)
        } else {
            rng.random_range(100.0..140.0)
        };
        Voice {
            f0,
            formant_scale: if high { 1.15 } else { 1.0 },
            gain: rng.random_range(0.35..0.5),
        }
    }
}

/// Raised-cosine ramp from 0 at `x = 0` to 1 at `x = 1`.
fn ramp(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    0.5 - 0.5 * (std::f64::consts::PI * x).cos()
}

/// Renders `script` with `voice` into `seconds * sample_rate` samples.
pub fn render(
    script: &PersonScript,
    voice: &Voice,
    seconds: f64,
    sample_rate: u32,
    noise: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<f32> {
    let sr = sample_rate as f64;
    let n = (seconds * sr).round() as usize;
    let mut out = vec![0.0f64; n];
    let tau = std::f64::consts::TAU;
    for phrase in &script.phrases {
        let span = phrase.span();
        for syl in &phrase.syllables {
            // Pitch at time t: declination over the phrase, raised on stress.
            let stress = if syl.stress { 1.06 } else { 1.0 };
            let f0_at = |t: f64| {
                let x = ((t - span.start) / span.len().max(1e-3)).clamp(0.0, 1.0);
                voice.f0 * (1.08 - 0.16 * x) * stress
            };
            let mid = syl.onset + 0.5 * syl.duration;
            let f0_mid = f0_at(mid);
            let harmonics = (MAX_HARMONIC_HZ / f0_mid).floor().max(1.0) as usize;
            let formants = FORMANTS[syl.vowel].map(|f| f * voice.formant_scale);
            let weights: Vec<f64> = (1..=harmonics)
                .map(|k| {
                    let f = k as f64 * f0_mid;
                    let res: f64 = formants
                        .iter()
                        .zip(BANDWIDTHS)
                        .map(|(&fk, b)| 1.0 / (1.0 + ((f - fk) / b).powi(2)))
                        .sum();
                    res / k as f64
                })
                .collect();
            let norm: f64 = weights.iter().sum::<f64>().max(1e-9);
            let amp = voice.gain * if syl.stress { 1.0 } else { 0.7 };
            let (s0, s1) = (
                ((syl.onset - BURST) * sr).floor().max(0.0) as usize,
                ((syl.onset + syl.duration) * sr).ceil() as usize,
            );
            let mut phase = rng.random_range(0.0..tau);
            for (i, o) in out.iter_mut().enumerate().take(s1.min(n)).skip(s0) {
                let t = i as f64 / sr;
                if t < syl.onset {
                    // Consonant burst: noise rising into the onset.
                    let x = (t - (syl.onset - BURST)) / BURST;
                    *o += amp * 0.12 * x * rng.random_range(-1.0..1.0);
                    continue;
                }
                let env =
                    ramp((t - syl.onset) / ATTACK) * ramp((syl.onset + syl.duration - t) / RELEASE);
                phase = (phase + tau * f0_at(t) / sr) % tau;
                // sin(k p) by the Chebyshev recurrence sin((k+1)p) = 2 cos p sin(kp) - sin((k-1)p).
                let (s, c) = phase.sin_cos();
                let (mut prev, mut cur, mut acc) = (0.0, s, 0.0);
                for w in &weights {
                    acc += w * cur;
                    let next = 2.0 * c * cur - prev;
                    prev = cur;
                    cur = next;
                }
                *o += amp * env * acc / norm;
            }
        }
    }
    out.iter()
        .map(|&v| (v + noise * rng.random_range(-0.5..0.5)).clamp(-1.0, 1.0) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::script::{Phrase, Span, Syllable};
    use rand::SeedableRng;

    fn one_syllable(onset: f64) -> PersonScript {
        let syl = Syllable {
            onset,
            duration: 0.2,
            stress: true,
            vowel: 0,
        };
        PersonScript {
            phrases: vec![Phrase {
                syllables: vec![syl],
                backchannel: false,
            }],
            turns: vec![Span::new(0.4, 0.7)],
            listener_nods: vec![],
        }
    }

    #[test]
    fn syllables_are_voiced_at_the_voice_pitch_and_silent_elsewhere() {
        let voice = Voice {
            f0: 125.0,
            formant_scale: 1.0,
            gain: 0.5,
        };
        let x = render(
            &one_syllable(0.5),
            &voice,
            1.0,
            16000,
            0.0,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        assert_eq!(x.len(), 16000);
        let rms = |a: usize, b: usize| {
            (x[a..b].iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / (b - a) as f64).sqrt()
        };
        assert_eq!(rms(0, 7500), 0.0, "silent before the burst");
        assert!(rms(8400, 10400) > 0.05, "voiced inside the syllable");
        assert_eq!(rms(11300, 16000), 0.0, "silent after");
        // Autocorrelation peak at the pitch period (16000 / ~125 Hz, with declination).
        let seg = &x[8400..10400];
        let ac = |lag: usize| {
            seg.iter()
                .zip(&seg[lag..])
                .map(|(a, b)| (*a * *b) as f64)
                .sum::<f64>()
        };
        let best = (60..250).max_by(|&a, &b| ac(a).total_cmp(&ac(b))).unwrap();
        let f0 = 16000.0 / best as f64;
        assert!((110.0..145.0).contains(&f0), "{f0}");
    }

    #[test]
    fn amplitude_rises_at_the_onset() {
        let voice = Voice {
            f0: 200.0,
            formant_scale: 1.15,
            gain: 0.5,
        };
        let x = render(
            &one_syllable(0.5),
            &voice,
            1.0,
            16000,
            0.0,
            &mut ChaCha8Rng::seed_from_u64(2),
        );
        let peak = |a: usize, b: usize| x[a..b].iter().fold(0.0f32, |m, v| m.max(v.abs()));
        // 10 ms before the onset only the weak burst; 25-50 ms after it the full vowel.
        assert!(
            peak(7840, 7960) < 0.2 * peak(8400, 8800),
            "{} vs {}",
            peak(7840, 7960),
            peak(8400, 8800)
        );
    }
}
