//! BA's chance level: how well the same motion aligns with onsets placed at random.
//!
//! BA rewards any motion with many speed minima (white noise scores about 0.86), so a BA value
//! alone cannot say whether the motion follows the speech. **BA_rand** scores the same
//! motion (the same per-joint kinematic beats) against the same number of onsets drawn
//! uniformly without replacement from the clip's frames, averaged over K seeded draws
//! ([`BeatAlignConfig::random_draws`], 20 by default); **BA_gain = BA - BA_rand** is what the
//! real onsets add. Motion that ignores the speech (a still pose, noise, a model that does not
//! listen) has BA_gain about 0; strokes that land on the onsets give a clear gain.
//!
//! The draws of a person are seeded by [`BeatAlignConfig::random_seed`] and an FNV-1a hash of
//! its frame count and audio beats, so they do not depend on the order of a set, a clip
//! scored alone draws what it draws in its set, and the ground truth and a generated set of
//! the same clip (same speech, same length) are scored against the same random onsets.
//! Set-level values are means over the same persons as BA ([`super::beat_align::beat_align`]).

use std::collections::BTreeSet;

use dyad_data::skeleton::Skeleton;
use dyad_fs::hash::Fnv1a;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::beat_align::{BeatAlignConfig, beats_in_clip, person_kinematic_beats, score_beats};
use super::check_clips;
use crate::error::MetricError;
use crate::positions::PersonSample;

/// BA, BA_rand and BA_gain of a set of persons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeatChance {
    pub ba: f64,
    pub ba_rand: f64,
    pub ba_gain: f64,
}

/// `n` distinct frames of `0..frames`, uniformly, ascending (all of them when `n >= frames`).
pub fn random_beats(rng: &mut ChaCha8Rng, frames: usize, n: usize) -> Vec<usize> {
    if n >= frames {
        return (0..frames).collect();
    }
    let mut set = BTreeSet::new();
    while set.len() < n {
        set.insert(rng.random_range(0..frames));
    }
    set.into_iter().collect()
}

/// The seed of a person's draws (module docs).
pub fn person_seed(person: &PersonSample, seed: u64) -> u64 {
    let mut h = Fnv1a::new()
        .update(&seed.to_le_bytes())
        .update(&(person.positions.frames() as u64).to_le_bytes());
    for b in &person.audio_beats {
        h = h.update(&(*b as u64).to_le_bytes());
    }
    h.finish()
}

/// `(BA, BA_rand)` of one person; `None` when BA has nothing to average over.
pub fn person_chance(
    skeleton: &Skeleton,
    person: &PersonSample,
    config: &BeatAlignConfig,
) -> Result<Option<(f64, f64)>, MetricError> {
    if config.random_draws == 0 {
        return Err(MetricError::Invalid {
            metric: "BA_rand",
            message: "beat_align.random_draws is 0; draw at least one set of onsets".into(),
        });
    }
    let kinematic = person_kinematic_beats(skeleton, person, config)?;
    let fps = person.positions.fps();
    let audio = beats_in_clip(person);
    let Some(ba) = score_beats(&kinematic, &audio, fps, config) else {
        return Ok(None);
    };
    let mut rng = ChaCha8Rng::seed_from_u64(person_seed(person, config.random_seed));
    let frames = person.positions.frames();
    let mut total = 0.0;
    for _ in 0..config.random_draws {
        let drawn = random_beats(&mut rng, frames, audio.len());
        total += score_beats(&kinematic, &drawn, fps, config).unwrap_or(0.0);
    }
    Ok(Some((ba, total / config.random_draws as f64)))
}

/// BA, BA_rand and BA_gain (module docs), means over the persons that have audio beats.
pub fn beat_chance(
    skeleton: &Skeleton,
    persons: &[&PersonSample],
    config: &BeatAlignConfig,
) -> Result<BeatChance, MetricError> {
    check_clips("BA_rand", skeleton, persons.iter().map(|p| &p.positions))?;
    let (mut ba, mut rand, mut n) = (0.0, 0.0, 0usize);
    for p in persons {
        if let Some((b, r)) = person_chance(skeleton, p, config)? {
            ba += b;
            rand += r;
            n += 1;
        }
    }
    if n == 0 {
        return Err(MetricError::TooFew {
            metric: "BA_rand",
            what: "persons with audio beats",
            need: 1,
            got: 0,
        });
    }
    let (ba, ba_rand) = (ba / n as f64, rand / n as f64);
    Ok(BeatChance {
        ba,
        ba_rand,
        ba_gain: ba - ba_rand,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::beat_align::beat_align;
    use crate::metrics::quality::testing::{noise, posed, rest_frames};
    use crate::positions::JointPositions;
    use dyad_data::rotation::Vec3;

    /// 30 s of onsets 20 to 44 frames apart (seeded).
    fn onsets() -> Vec<usize> {
        let mut out = vec![15];
        for i in 0.. {
            let next = out[out.len() - 1] + 20 + ((noise(11, i) + 1.0) * 12.0) as usize;
            if next > 860 {
                break;
            }
            out.push(next);
        }
        out
    }

    fn person(positions: JointPositions, beats: Vec<usize>) -> PersonSample {
        let frames = positions.frames();
        PersonSample {
            positions,
            audio_beats: beats,
            voice: vec![false; frames],
        }
    }

    #[test]
    fn noise_and_a_still_pose_gain_nothing() {
        let rig = Skeleton::mixamo();
        let config = BeatAlignConfig::default();
        let beats = onsets();
        let still = JointPositions::from_frames(rig.len(), 30.0, &rest_frames(&rig, 900));
        let c = beat_chance(&rig, &[&person(still, beats.clone())], &config).unwrap();
        assert_eq!((c.ba, c.ba_rand, c.ba_gain), (0.0, 0.0, 0.0));
        let jitter = posed(&rig, 900, |f, j, p| {
            let k = (f * 100 + j) as u64 * 3;
            p + Vec3::new(noise(1, k), noise(1, k + 1), noise(1, k + 2)) * 0.01
        });
        let c = beat_chance(&rig, &[&person(jitter, beats)], &config).unwrap();
        // Noise has many speed minima: BA and BA_rand are both high, the gain about 0.
        assert!(c.ba > 0.7, "{c:?}");
        assert!(c.ba_gain.abs() < 0.03, "{c:?}");
    }

    #[test]
    fn strokes_on_the_onsets_gain_clearly_and_ba_matches_beat_align() {
        let rig = Skeleton::mixamo();
        let config = BeatAlignConfig::default();
        let beats = onsets();
        // Back-and-forth strokes of 10 cm between consecutive knots (the onsets plus the
        // clip's two ends; smoothstep): the speed is 0 exactly on each onset and peaks
        // between them.
        let mut knots = vec![0];
        knots.extend(&beats);
        knots.push(899);
        let position = |f: usize| -> f64 {
            let k = knots.partition_point(|&b| b <= f).clamp(1, knots.len() - 1);
            let (a, b) = (knots[k - 1], knots[k]);
            let u = ((f - a) as f64 / (b - a) as f64).min(1.0);
            let s = u * u * (3.0 - 2.0 * u);
            0.1 * if k % 2 == 0 { s } else { 1.0 - s }
        };
        let strokes = posed(&rig, 900, |f, _, p| p + Vec3::new(position(f), 0.0, 0.0));
        let p = person(strokes, beats);
        let c = beat_chance(&rig, &[&p], &config).unwrap();
        assert!(c.ba > 0.95, "{c:?}");
        assert!(c.ba_gain > 0.2, "{c:?}");
        assert!((c.ba - beat_align(&rig, &[&p], &config).unwrap()).abs() < 1e-12);
        // Seeded: the same draws again, another seed other draws.
        assert_eq!(beat_chance(&rig, &[&p], &config).unwrap(), c);
        let other = BeatAlignConfig {
            random_seed: 5,
            ..config.clone()
        };
        assert_ne!(beat_chance(&rig, &[&p], &other).unwrap().ba_rand, c.ba_rand);
    }

    #[test]
    fn draws_are_distinct_sorted_frames() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let d = random_beats(&mut rng, 50, 20);
        assert_eq!(d.len(), 20);
        assert!(d.windows(2).all(|w| w[0] < w[1]) && *d.last().unwrap() < 50);
        assert_eq!(random_beats(&mut rng, 4, 9), vec![0, 1, 2, 3]);
    }
}
