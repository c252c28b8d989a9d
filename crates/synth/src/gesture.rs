//! Beat gestures: where each wrist should be, in the chest frame, so that strokes land on the
//! speaker's own syllable onsets.
//!
//! In: a person's phrases and a seeded RNG. Out: a [`GesturePlan`], evaluated at any time as
//! a wrist offset in the chest (Spine2) frame for the left and the right hand.
//!
//! Per phrase the hands move from rest to a gesture centre in front of the body (a
//! preparation ending exactly at the first onset), then make one circular loop per *stroke*
//! interval and retract after the last stroke. Strokes fall on a subset of the syllable
//! onsets ([`strokes`]): the phrase's first onset, then each next onset at least
//! [`MIN_STROKE_S`] (0.27 s) after the previous stroke — a beat every one to three
//! syllables, slow enough that each stroke is a separate speed minimum at 30 fps (BA looks
//! for minima within +-7 frames) and a gesture of 1-3 Hz rather than a syllable-rate tremor.
//! Within the stroke interval `[t_k, t_{k+1}]` of length `T`, with `u = (t - t_k) / T` and
//! the eased phase `phi = 2 pi (3u^2 - 2u^3)`, the wrist is at
//! `centre + r (up (1 - cos phi) + forward sin phi)`: at the bottom of the loop exactly at
//! each stroke onset. On a circle `|dP/dphi| = r` is constant, so the speed
//! `r dphi/dt = r 12 pi u (1 - u) / T` is a single bump per interval, zero only at the
//! strokes (V-shaped minima); preparation and retraction are smoothsteps, whose speed is
//! zero only at their ends. The radius grows with the interval (`r = 0.3 T`: mean wrist
//! speed about 1.9 m/s at any stroke rate), 30 % more for a stressed stroke. Phrases closer
//! than 1.5 s are joined by one smoothstep from centre to centre (the hands stay up through a
//! short pause). One
//! phrase in three is one-handed (right hand); otherwise the left hand follows at 60 % of
//! the radius. Over a phrase the gesture centre also sways with the strokes: the hands open
//! sideways by 22-30 cm (a little up and forward too) over one stroke interval and close
//! over the next (a smoothstep, so still on each stroke onset too: the wrist's speed stays
//! exactly 0 there) — a larger, slower part of a gesture that survives the battery's
//! smoothing and makes a speaker's hands move visibly more than a listener's.
//! [`GesturePlan::stroke_phase`] lets the head
//! and torso bob on the same strokes.

use super::script::Phrase;
use dyad_data::rotation::Vec3;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

const PREPARE_S: f64 = 0.35;
const RETRACT_S: f64 = 0.45;
/// Phrases whose strokes are at most this far apart are joined: the hands stay up and move
/// from one gesture centre to the next instead of going to rest and back.
const JOIN_GAP_S: f64 = 1.5;
/// Loop radius per second of stroke interval (m/s).
const RADIUS_PER_SECOND: f64 = 0.3;
/// The shortest interval between two strokes, seconds.
pub const MIN_STROKE_S: f64 = 0.27;

/// The stroke onsets among `onsets` (ascending): the first, then each next onset at least
/// [`MIN_STROKE_S`] after the previous stroke; with their indices into `onsets`.
pub fn strokes(onsets: &[f64]) -> Vec<(usize, f64)> {
    let mut out: Vec<(usize, f64)> = Vec::new();
    for (i, &t) in onsets.iter().enumerate() {
        if out
            .last()
            .is_none_or(|&(_, last)| t - last >= MIN_STROKE_S - 1e-9)
        {
            out.push((i, t));
        }
    }
    out
}

#[derive(Debug, Clone, PartialEq)]
enum Motion {
    Move {
        from: Vec3,
        to: Vec3,
    },
    /// A stroke loop around `centre` plus the sway, from `sway[0]` at the stroke onset to
    /// `sway[1]` at the next (smoothstep).
    Loop {
        centre: Vec3,
        radius: f64,
        sway: [Vec3; 2],
    },
}

#[derive(Debug, Clone, PartialEq)]
struct Segment {
    start: f64,
    end: f64,
    motion: Motion,
}

/// Wrist offsets from the chest joint, per hand (`[left, right]`), over time.
#[derive(Debug, Clone, PartialEq)]
pub struct GesturePlan {
    rest: [Vec3; 2],
    segments: [Vec<Segment>; 2],
}

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

impl GesturePlan {
    /// Plans gestures for `phrases` (backchannels get none). `rest` is each wrist's resting
    /// offset (hanging arms) and `centre` the typical gesture centre, both in the chest frame.
    pub fn new(
        phrases: &[Phrase],
        rest: [Vec3; 2],
        centre: [Vec3; 2],
        rng: &mut ChaCha8Rng,
    ) -> GesturePlan {
        let mut segments: [Vec<Segment>; 2] = [Vec::new(), Vec::new()];
        for phrase in phrases.iter().filter(|p| !p.backchannel) {
            let one_handed = rng.random_bool(1.0 / 3.0);
            let jitter = Vec3::new(
                rng.random_range(-0.04..0.04),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.04..0.04),
            );
            let scale = rng.random_range(0.85..1.15);
            let open = rng.random_range(0.22..0.30);
            let all: Vec<f64> = phrase.syllables.iter().map(|s| s.onset).collect();
            let beats = strokes(&all);
            let onsets: Vec<f64> = beats.iter().map(|&(_, t)| t).collect();
            let first = onsets[0];
            let last = *onsets.last().expect("phrases are not empty");
            for hand in 0..2 {
                let (left, gain) = (hand == 0, if hand == 0 { 0.6 } else { 1.0 });
                if left && one_handed {
                    continue;
                }
                // Mirror the jitter's lateral part for the left hand.
                let c = centre[hand]
                    + Vec3::new(if left { -jitter.x } else { jitter.x }, jitter.y, jitter.z);
                // The hands open sideways (and a little up and forward) over the phrase.
                let sway = Vec3::new(if left { open } else { -open }, 0.4 * open, 0.2 * open);
                let segs = &mut segments[hand];
                let joined = matches!(segs.last(), Some(Segment { start, motion: Motion::Move { to, .. }, .. }) if *to == rest[hand] && *start >= first - JOIN_GAP_S);
                if joined {
                    let prev = segs.pop().expect("checked above");
                    let Motion::Move { from, .. } = prev.motion else {
                        unreachable!("matched a Move")
                    };
                    segs.push(Segment {
                        start: prev.start,
                        end: first,
                        motion: Motion::Move { from, to: c },
                    });
                } else {
                    segs.push(Segment {
                        start: first - PREPARE_S,
                        end: first,
                        motion: Motion::Move {
                            from: rest[hand],
                            to: c,
                        },
                    });
                }
                for (k, w) in onsets.windows(2).enumerate() {
                    let stress = if phrase.syllables[beats[k + 1].0].stress {
                        1.3
                    } else {
                        1.0
                    };
                    let radius = RADIUS_PER_SECOND * (w[1] - w[0]) * scale * gain * stress;
                    segs.push(Segment {
                        start: w[0],
                        end: w[1],
                        motion: Motion::Loop {
                            centre: c,
                            radius,
                            sway: [sway * (k % 2) as f64, sway * ((k + 1) % 2) as f64],
                        },
                    });
                }
                segs.push(Segment {
                    start: last,
                    end: last + RETRACT_S,
                    motion: Motion::Move {
                        from: c + sway * ((onsets.len() - 1) % 2) as f64,
                        to: rest[hand],
                    },
                });
            }
        }
        GesturePlan { rest, segments }
    }

    /// The wrist offset of `hand` (0 left, 1 right) at time `t`, in the chest frame.
    pub fn offset(&self, hand: usize, t: f64) -> Vec3 {
        let segs = &self.segments[hand];
        let i = segs.partition_point(|s| s.end <= t);
        let Some(s) = segs.get(i).filter(|s| s.start <= t) else {
            return self.rest[hand];
        };
        let u = (t - s.start) / (s.end - s.start);
        match s.motion {
            Motion::Move { from, to } => from.lerp(to, smoothstep(u)),
            Motion::Loop {
                centre,
                radius,
                sway,
            } => {
                let phi = TAU * smoothstep(u);
                centre
                    + sway[0].lerp(sway[1], smoothstep(u))
                    + Vec3::new(0.0, radius * (1.0 - phi.cos()), radius * phi.sin())
            }
        }
    }

    /// Where the right hand (the one that gestures in every phrase) is within a stroke loop
    /// at `t`: `Some(u)` with `u` in [0, 1) from one stroke onset to the next, `None`
    /// outside the loops (rest, preparation, retraction). The speaker's head and torso bob
    /// on it ([`super::head::nods`]), so they too are still exactly on each stroke onset.
    pub fn stroke_phase(&self, t: f64) -> Option<f64> {
        let segs = &self.segments[1];
        let i = segs.partition_point(|s| s.end <= t);
        let s = segs.get(i).filter(|s| s.start <= t)?;
        matches!(s.motion, Motion::Loop { .. }).then(|| (t - s.start) / (s.end - s.start))
    }

    /// The resting wrist offset of `hand`.
    pub fn rest(&self, hand: usize) -> Vec3 {
        self.rest[hand]
    }

    /// Whether `hand` is gesturing (away from rest) at `t`.
    pub fn active(&self, hand: usize, t: f64) -> bool {
        let segs = &self.segments[hand];
        let i = segs.partition_point(|s| s.end <= t);
        segs.get(i).is_some_and(|s| s.start <= t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::script::Syllable;
    use rand::SeedableRng;

    fn phrase(onsets: &[f64]) -> Phrase {
        let syllables = onsets
            .iter()
            .map(|&onset| Syllable {
                onset,
                duration: 0.1,
                stress: false,
                vowel: 0,
            })
            .collect();
        Phrase {
            syllables,
            backchannel: false,
        }
    }

    #[test]
    fn wrist_speed_is_zero_exactly_at_strokes_and_positive_between() {
        let rest = [Vec3::new(0.02, -0.5, 0.06), Vec3::new(-0.02, -0.5, 0.06)];
        let centre = [Vec3::new(0.15, -0.35, 0.3), Vec3::new(-0.15, -0.35, 0.3)];
        let onsets = [1.0, 1.2, 1.45, 1.7, 1.9];
        let plan = GesturePlan::new(
            &[phrase(&onsets), phrase(&[2.5, 2.75])],
            rest,
            centre,
            &mut ChaCha8Rng::seed_from_u64(4),
        );
        let speed = |t: f64| (plan.offset(1, t + 1e-5) - plan.offset(1, t - 1e-5)).norm() / 2e-5;
        // Strokes at least 0.27 s apart: 1.0, 1.45 and 1.9 (1.2 and 1.7 come too soon).
        let beats = [1.0, 1.45, 1.9];
        assert_eq!(
            strokes(&onsets).iter().map(|s| s.1).collect::<Vec<_>>(),
            beats
        );
        for &t in &beats {
            assert!(speed(t) < 1e-3, "speed {} at stroke {t}", speed(t));
        }
        // Strictly moving everywhere else in the phrase (away from the strokes).
        let mut t = 1.0;
        while t < 1.9 {
            if beats.iter().all(|o| (t - o).abs() > 0.03) {
                assert!(speed(t) > 0.02, "{t}: {}", speed(t));
            }
            t += 0.005;
        }
        // The stroke phase runs from 0 to 1 over each loop and is absent outside them.
        assert!((plan.stroke_phase(1.225).unwrap() - 0.5).abs() < 1e-9);
        assert_eq!(plan.stroke_phase(1.45), Some(0.0));
        assert_eq!(plan.stroke_phase(0.8), None, "preparation");
        assert_eq!(plan.stroke_phase(2.0), None, "retraction");
        assert_eq!(plan.stroke_phase(4.0), None, "rest");
        // One speed bump per interval: rising then falling, no dip in between.
        for w in beats.windows(2) {
            let v: Vec<f64> = (1..40)
                .map(|k| speed(w[0] + (w[1] - w[0]) * k as f64 / 40.0))
                .collect();
            let peak = v
                .iter()
                .cloned()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap()
                .0;
            assert!(
                v[..=peak].windows(2).all(|p| p[0] <= p[1] + 1e-9)
                    && v[peak..].windows(2).all(|p| p[0] + 1e-9 >= p[1])
            );
        }
        // Rest before the first preparation, and the short pause joins the phrases directly.
        assert_eq!(plan.offset(1, 0.2), rest[1]);
        assert!(plan.active(1, 2.2) && plan.offset(1, 2.2) != rest[1]);
        assert_eq!(plan.offset(1, 4.0), rest[1]);
    }
}
