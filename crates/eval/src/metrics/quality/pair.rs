//! The pair on the floor: does it drift away together, walk in tandem, or stand inside each
//! other? Two-person clips only; roots projected on the floor `(x, 0, z)`.
//!
//! - **midpoint drift**: the midpoint of the two roots, `m[f] = (a[f] + b[f]) / 2`; for each
//!   window of 10 s (`W = round(10 fps)` frames) starting at frames `0, W, 2W, ...` and
//!   ending at `e = min(s + W, n - 1)`, the distance `|m[e] - m[s]|` scaled to 10 s
//!   (`* W / (e - s)`). A last window shorter than `W / 2` frames is left out, unless it is
//!   the clip's only one (a clip shorter than 5 s still contributes its end-to-end drift).
//!   So a 20 s clip (600 frames) reads both of its halves. The figure is the mean over all
//!   windows of all pairs, metres per 10 s: 0 for a pair that stays where it is (however it
//!   moves around that place), `10 v` for a pair walking side by side at `v` m/s.
//! - **A/B velocity cosine**: with `va`, `vb` the two persons' smoothed root floor velocities
//!   ([`super::locomotion::root_velocity`]), `sum_f va.vb / sum_f |va| |vb|` over all frames of
//!   all pairs: the cosine of the angle between the two walking directions, weighted by how
//!   much both walk (1 = always in tandem, -1 = always opposite, 0 = unrelated). Undefined
//!   when no frame has both persons moving.
//! - **closeness**: the fraction of pair-frames whose roots are less than 0.3 m apart on the
//!   floor ([`CLOSE_DISTANCE`]): persons standing inside each other.

use dyad_data::skeleton::Skeleton;

use super::locomotion::root_velocity;
use super::signal::floor;
use crate::error::MetricError;
use crate::metrics::interaction::PairRef;
use crate::metrics::{check_clips, root_joint};

/// Roots closer than this on the floor are "too close", metres.
pub const CLOSE_DISTANCE: f64 = 0.3;
/// The drift window, seconds.
pub const DRIFT_WINDOW_S: f64 = 10.0;

fn check(skeleton: &Skeleton, pairs: &[PairRef<'_>]) -> Result<(), MetricError> {
    check_clips("pair", skeleton, pairs.iter().flat_map(|(a, b)| [*a, *b]))?;
    if pairs.is_empty() {
        return Err(MetricError::TooFew {
            metric: "pair",
            what: "two-person clips",
            need: 1,
            got: 0,
        });
    }
    Ok(())
}

/// Midpoint drift per 10 s (module docs), metres.
pub fn midpoint_drift(skeleton: &Skeleton, pairs: &[PairRef<'_>]) -> Result<f64, MetricError> {
    check(skeleton, pairs)?;
    let root = root_joint(skeleton);
    let mut windows = Vec::new();
    for (a, b) in pairs {
        let n = a.frames().min(b.frames());
        if n < 2 {
            continue;
        }
        let mid = |f: usize| (floor(a.at(f, root)) + floor(b.at(f, root))) * 0.5;
        let w = (DRIFT_WINDOW_S * a.fps()).round() as usize;
        let mut s = 0;
        while s < n - 1 {
            let e = (s + w).min(n - 1);
            if s == 0 || 2 * (e - s) >= w {
                windows.push((mid(e) - mid(s)).norm() * w as f64 / (e - s) as f64);
            }
            s += w;
        }
    }
    super::signal::mean(&windows).ok_or(MetricError::TooFew {
        metric: "midpoint drift",
        what: "two-person clips of two or more frames",
        need: 1,
        got: 0,
    })
}

/// The speed-weighted A/B root velocity cosine (module docs), in [-1, 1].
pub fn velocity_cosine(skeleton: &Skeleton, pairs: &[PairRef<'_>]) -> Result<f64, MetricError> {
    check(skeleton, pairs)?;
    let (mut dot, mut norms) = (0.0, 0.0);
    for (a, b) in pairs {
        let (va, vb) = (root_velocity(skeleton, a), root_velocity(skeleton, b));
        for (x, y) in va.iter().zip(&vb) {
            dot += x.dot(*y);
            norms += x.norm() * y.norm();
        }
    }
    if norms <= 1e-12 {
        return Err(MetricError::TooFew {
            metric: "A/B velocity cosine",
            what: "frames on which both persons move",
            need: 1,
            got: 0,
        });
    }
    Ok(dot / norms)
}

/// The fraction of pair-frames with the roots closer than [`CLOSE_DISTANCE`] (module docs).
pub fn closeness(skeleton: &Skeleton, pairs: &[PairRef<'_>]) -> Result<f64, MetricError> {
    check(skeleton, pairs)?;
    let root = root_joint(skeleton);
    let (mut close, mut total) = (0usize, 0usize);
    for (a, b) in pairs {
        for f in 0..a.frames().min(b.frames()) {
            total += 1;
            if (floor(a.at(f, root)) - floor(b.at(f, root))).norm() < CLOSE_DISTANCE {
                close += 1;
            }
        }
    }
    if total == 0 {
        return Err(MetricError::TooFew {
            metric: "closeness",
            what: "pair frames",
            need: 1,
            got: 0,
        });
    }
    Ok(close as f64 / total as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::{FPS, placed};

    #[test]
    fn a_still_pair_has_no_drift_and_a_walking_pair_drifts_ten_v() {
        let rig = Skeleton::mixamo();
        let a = placed(&rig, 400, |_| (-0.75, 0.0, 0.0));
        let b = placed(&rig, 400, |_| (0.75, 0.0, 0.0));
        assert_eq!(midpoint_drift(&rig, &[(&a, &b)]).unwrap(), 0.0);
        assert_eq!(closeness(&rig, &[(&a, &b)]).unwrap(), 0.0);
        assert!(velocity_cosine(&rig, &[(&a, &b)]).is_err());
        // Side by side along z at 0.3 m/s: 3 m per 10 s, cosine 1. One 10 s window (frames
        // 0 and 300) fits in 400 frames.
        let walk = |x: f64| placed(&rig, 400, move |f| (x, 0.3 * f as f64 / FPS, 0.0));
        let (wa, wb) = (walk(-0.75), walk(0.75));
        let d = midpoint_drift(&rig, &[(&wa, &wb)]).unwrap();
        assert!((d - 3.0).abs() < 1e-9, "{d}");
        assert!((velocity_cosine(&rig, &[(&wa, &wb)]).unwrap() - 1.0).abs() < 1e-9);
        // Walking apart: opposite directions, the midpoint stays.
        let apart = placed(&rig, 100, |f| (0.0, -0.3 * f as f64 / FPS, 0.0));
        let ahead = placed(&rig, 100, |f| (0.0, 0.3 * f as f64 / FPS, 0.0));
        assert!(midpoint_drift(&rig, &[(&apart, &ahead)]).unwrap() < 1e-9);
        assert!((velocity_cosine(&rig, &[(&apart, &ahead)]).unwrap() + 1.0).abs() < 1e-9);
        // A 20 s clip standing still for 10 s, then walking 0.3 m/s: both halves count (the
        // second, frames 300-599, one frame short of 10 s, scaled to 10 s): (0 + 3) / 2.
        let late = |n: usize, x: f64| {
            placed(&rig, n, move |f| {
                (x, 0.3 * f.saturating_sub(300) as f64 / FPS, 0.0)
            })
        };
        let d = midpoint_drift(&rig, &[(&late(600, -0.75), &late(600, 0.75))]).unwrap();
        assert!((d - 1.5).abs() < 1e-9, "{d}");
        // The same start in 400 frames: the walk falls in a last window of 99 frames (under
        // 5 s), which is left out.
        let d = midpoint_drift(&rig, &[(&late(400, -0.75), &late(400, 0.75))]).unwrap();
        assert!(d < 1e-9, "{d}");
        // Short clip: 100 frames at 0.3 m/s, scaled to 10 s.
        let (sa, sb) = (wa.slice(0, 100), wb.slice(0, 100));
        assert!((midpoint_drift(&rig, &[(&sa, &sb)]).unwrap() - 3.0).abs() < 1e-9);
    }

    #[test]
    fn closeness_counts_frames_under_30_cm() {
        let rig = Skeleton::mixamo();
        // B walks from 1 m away through A: |x| < 0.3 on frames with |1 - f / 30| < 0.3.
        let a = placed(&rig, 61, |_| (0.0, 0.0, 0.0));
        let b = placed(&rig, 61, |f| (1.0 - f as f64 / FPS, 0.0, 0.0));
        let close = (0..61)
            .filter(|&f| (1.0 - f as f64 / FPS).abs() < 0.3)
            .count();
        let c = closeness(&rig, &[(&a, &b)]).unwrap();
        assert!((c - close as f64 / 61.0).abs() < 1e-12, "{c}");
        assert!(close > 10);
    }
}
