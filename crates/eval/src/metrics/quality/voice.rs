//! Own voice activity from the WAV energy: which motion frames a person speaks on.
//!
//! The speech is resampled to 16 kHz ([`to_pipeline_rate`]); frame `k` (at the motion's frame
//! rate) is the RMS of the `2 * hop` samples centred on sample `round(k * 16000 / fps)` (the
//! feature framing of SPEC 3.2, zeros outside the clip; about 67 ms at 30 fps). A frame is
//! *loud* when its RMS exceeds both 10 % of the clip's 95th-percentile frame RMS
//! ([`RELATIVE_THRESHOLD`]) and an absolute floor of 1e-3 (-60 dBFS, [`ABSOLUTE_FLOOR`]), so
//! a silent or noise-only clip has no active frame. Then gaps of at most 9 silent frames
//! (0.3 s at 30 fps, [`GAP_SECONDS`]) between two loud frames are filled: the pauses between
//! syllables and words stay "speaking", the pauses between turns do not.

use dyad_data::audio::AudioError;
use dyad_data::audio::resample::{PIPELINE_RATE, to_pipeline_rate};
use dyad_data::audio::stft::{Framing, copy_frame};

/// A loud frame's RMS exceeds this fraction of the clip's 95th-percentile frame RMS.
pub const RELATIVE_THRESHOLD: f64 = 0.1;
/// ... and this absolute RMS (full scale 1).
pub const ABSOLUTE_FLOOR: f64 = 1e-3;
/// Silent gaps up to this long between loud frames count as speaking, seconds.
pub const GAP_SECONDS: f64 = 0.3;

/// RMS per motion frame of 16 kHz `samples` (module docs), `frames` values.
pub fn frame_rms(samples: &[f32], framing: Framing, frames: usize) -> Vec<f64> {
    let n = (2.0 * framing.hop()).round().max(2.0) as usize;
    let mut buf = vec![0.0; n];
    (0..frames)
        .map(|k| {
            copy_frame(samples, 0, framing.centre(k), &mut buf);
            (buf.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt()
        })
        .collect()
}

/// Loud frames (module docs) from per-frame RMS.
pub fn loud_frames(rms: &[f64]) -> Vec<bool> {
    let p95 = super::signal::percentile(rms, 0.95).unwrap_or(0.0);
    let threshold = (RELATIVE_THRESHOLD * p95).max(ABSOLUTE_FLOOR);
    rms.iter().map(|&r| r > threshold).collect()
}

/// Fills runs of at most `gap` `false` frames that have a `true` frame on both sides.
pub fn fill_gaps(on: &[bool], gap: usize) -> Vec<bool> {
    let mut out = on.to_vec();
    let mut last_on: Option<usize> = None;
    for (f, &v) in on.iter().enumerate() {
        if v {
            if let Some(l) = last_on
                && f - l - 1 <= gap
            {
                out[l + 1..f].iter_mut().for_each(|b| *b = true);
            }
            last_on = Some(f);
        }
    }
    out
}

/// Own voice activity of `frames` motion frames at `fps` from speech `samples` at
/// `sample_rate` (module docs).
pub fn voice_activity(
    samples: &[f32],
    sample_rate: u32,
    fps: u32,
    frames: usize,
) -> Result<Vec<bool>, AudioError> {
    let samples = to_pipeline_rate(samples, sample_rate)?;
    let framing = Framing::new(PIPELINE_RATE, fps)?;
    let rms = frame_rms(&samples, framing, frames);
    let gap = (GAP_SECONDS * f64::from(fps)).round() as usize;
    Ok(fill_gaps(&loud_frames(&rms), gap))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::noise;

    #[test]
    fn gaps_up_to_the_limit_are_filled_and_ends_are_not() {
        let on = [
            false, true, false, false, true, false, false, false, true, false,
        ];
        assert_eq!(
            fill_gaps(&on, 2),
            [
                false, true, true, true, true, false, false, false, true, false
            ]
        );
        assert_eq!(
            fill_gaps(&on, 3),
            [false, true, true, true, true, true, true, true, true, false]
        );
    }

    #[test]
    fn a_tone_burst_is_active_and_silence_and_faint_noise_are_not() {
        // 3 s at 16 kHz: a 200 Hz tone (amplitude 0.3) from 1.0 s to 2.0 s over noise of
        // amplitude 2e-4 (below the absolute floor).
        let sr = 16_000;
        let samples: Vec<f32> = (0..3 * sr)
            .map(|i| {
                let t = i as f64 / f64::from(sr);
                let tone = if (1.0..2.0).contains(&t) {
                    0.3 * (std::f64::consts::TAU * 200.0 * t).sin()
                } else {
                    0.0
                };
                (tone + 2e-4 * noise(7, i as u64)) as f32
            })
            .collect();
        let v = voice_activity(&samples, sr as u32, 30, 90).unwrap();
        // Frames 31..=59 (1.03-1.97 s) are fully inside the tone; 0..=28 and 62.. outside.
        assert!(v[31..60].iter().all(|&b| b), "{v:?}");
        assert!(
            v[..29].iter().all(|&b| !b) && v[62..].iter().all(|&b| !b),
            "{v:?}"
        );
        let quiet: Vec<f32> = (0..sr)
            .map(|i| (2e-4 * noise(3, i as u64)) as f32)
            .collect();
        assert!(
            voice_activity(&quiet, sr as u32, 30, 30)
                .unwrap()
                .iter()
                .all(|&b| !b)
        );
        assert!(
            voice_activity(&vec![0.0; 16_000], 16_000, 30, 30)
                .unwrap()
                .iter()
                .all(|&b| !b)
        );
    }
}
