//! Feet: does the supporting foot stand on the floor (y = 0), not above or inside it, and
//! stay put while it does?
//!
//! A side's toe height at a frame is the lower of its two toe joints (`ToeBase`, `Toe_End`:
//! the joints that define contact in SPEC 2, [`Skeleton::toes`]); the *support toe* is the
//! lower of the two sides. A standing or walking person always has a support foot, so its
//! height is defined on every frame and is 0 for feet on the floor; a floating body lifts it,
//! a sinking one pushes it below 0.
//!
//! - **support-toe height p50 / p95**: median and 95th percentile of the support toe's height
//!   over person-frames, metres (the ground truth's is about 0 / a few cm).
//! - **below floor**: the fraction of person-frames on which any toe joint is more than 1 cm
//!   below the floor ([`BELOW_FLOOR`]), in [0, 1].
//! - **skate**: over the person-frames `f >= 1` whose support toe is in contact (below 5 cm,
//!   SPEC 2's contact height [`CONTACT_HEIGHT`]) at both `f - 1` and `f`, the fraction on
//!   which that toe moves faster than 0.3 m/s along the floor ([`SKATE_SPEED`], 1 cm per
//!   frame at 30 fps), in [0, 1]. Undefined without contact frames.

use dyad_data::skeleton::{Side, Skeleton};

use super::signal::{floor, percentile};
use crate::error::MetricError;
use crate::metrics::check_clips;
use crate::positions::JointPositions;

/// A toe this far below the floor is "below the floor", metres (negative: below).
pub const BELOW_FLOOR: f64 = -0.01;
/// Contact height of the support toe, metres (SPEC 2).
pub const CONTACT_HEIGHT: f64 = dyad_data::dataset::contacts::CONTACT_HEIGHT;
/// A toe in contact faster than this along the floor skates, m/s.
pub const SKATE_SPEED: f64 = 0.3;

/// The four feet figures of a set of persons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feet {
    /// Median support-toe height, metres.
    pub toe_height_p50: f64,
    /// 95th percentile of the support-toe height, metres.
    pub toe_height_p95: f64,
    /// Fraction of person-frames with a toe below -1 cm.
    pub below_floor: f64,
    /// Fraction of contact frames with a skating support toe; `None` without contact frames.
    pub skate: Option<f64>,
}

/// The feet figures (module docs) of every person in `clips`.
pub fn feet(skeleton: &Skeleton, clips: &[&JointPositions]) -> Result<Feet, MetricError> {
    check_clips("feet", skeleton, clips.iter().copied())?;
    let sides = [skeleton.toes(Side::Left), skeleton.toes(Side::Right)];
    if sides.iter().any(Vec::is_empty) {
        return Err(MetricError::MissingJoint {
            metric: "feet",
            joint: "LeftToeBase / RightToeBase".into(),
        });
    }
    let (mut heights, mut below, mut frames) = (Vec::new(), 0usize, 0usize);
    let (mut contacts, mut skating) = (0usize, 0usize);
    for c in clips {
        // Per frame: (height, joint) of the support toe.
        let support: Vec<(f64, usize)> = (0..c.frames())
            .map(|f| {
                sides
                    .iter()
                    .flatten()
                    .map(|&j| (c.at(f, j).y, j))
                    .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
            })
            .collect();
        for f in 0..c.frames() {
            frames += 1;
            heights.push(support[f].0);
            if sides.iter().flatten().any(|&j| c.at(f, j).y < BELOW_FLOOR) {
                below += 1;
            }
            if f > 0 && support[f].0 < CONTACT_HEIGHT && support[f - 1].0 < CONTACT_HEIGHT {
                let j = support[f].1;
                contacts += 1;
                let slide = floor(c.at(f, j) - c.at(f - 1, j)).norm() * c.fps();
                if slide > SKATE_SPEED {
                    skating += 1;
                }
            }
        }
    }
    let too_few = MetricError::TooFew {
        metric: "feet",
        what: "frames",
        need: 1,
        got: 0,
    };
    Ok(Feet {
        toe_height_p50: percentile(&heights, 0.5).ok_or(too_few.clone())?,
        toe_height_p95: percentile(&heights, 0.95).ok_or(too_few)?,
        below_floor: below as f64 / frames as f64,
        skate: (contacts > 0).then(|| skating as f64 / contacts as f64),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::{FPS, placed, posed};
    use dyad_data::rotation::Vec3;

    #[test]
    fn standing_on_the_floor_floating_sinking_and_sliding() {
        let rig = Skeleton::mixamo();
        let stand = placed(&rig, 30, |_| (0.0, 0.0, 0.0));
        let f = feet(&rig, &[&stand]).unwrap();
        assert!(
            f.toe_height_p50.abs() < 1e-6 && f.toe_height_p95.abs() < 1e-6,
            "{f:?}"
        );
        assert_eq!((f.below_floor, f.skate), (0.0, Some(0.0)));
        // Floating 10 cm: support toe at 0.10, no contact, nothing below the floor.
        let float = posed(&rig, 30, |_, _, p| p + Vec3::new(0.0, 0.1, 0.0));
        let f = feet(&rig, &[&float]).unwrap();
        assert!((f.toe_height_p50 - 0.1).abs() < 1e-6, "{f:?}");
        assert_eq!((f.below_floor, f.skate), (0.0, None));
        // Sunk 2 cm on the last 10 of 30 frames: a third of the frames below -1 cm.
        let sink = posed(&rig, 30, |fr, _, p| {
            p - Vec3::new(0.0, if fr >= 20 { 0.02 } else { 0.0 }, 0.0)
        });
        let f = feet(&rig, &[&sink]).unwrap();
        assert!((f.below_floor - 1.0 / 3.0).abs() < 1e-12, "{f:?}");
        assert!((f.toe_height_p95 - 0.0).abs() < 1e-6);
        // Gliding along the floor at 0.5 m/s: every contact frame skates; at 0.2 m/s none.
        let glide = |v: f64| placed(&rig, 30, move |fr| (v * fr as f64 / FPS, 0.0, 0.0));
        assert_eq!(feet(&rig, &[&glide(0.5)]).unwrap().skate, Some(1.0));
        assert_eq!(feet(&rig, &[&glide(0.2)]).unwrap().skate, Some(0.0));
    }
}
