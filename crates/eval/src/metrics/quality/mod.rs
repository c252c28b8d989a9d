//! The motion-quality battery: figures of what a viewer sees, which per-frame jitter cannot
//! raise (issue 22). Each is a pure function of decoded world positions (metres, y up, floor
//! at y = 0, the motion's frame rate) and, for the speech-dependent ones, the person's own
//! voice activity; each figure is also reported as a ratio to the ground truth's
//! ([`crate::score::Scores::reference`], [`crate::results::SystemResults::ratios`]).
//! Definitions with units: `docs/metrics.md` and each file's docs.
//!
//! - [`signal`] — finite differences, Gaussian smoothing (sigma 3 frames), percentiles.
//! - [`jitter`] — median / p95 upper-body joint jerk (m/s^3) and acceleration (m/s^2).
//! - [`gesture`] — p50 / p95 smoothed root-relative hand speed (m/s) and the speak/listen
//!   hand-speed ratio.
//! - [`voice`] — own voice activity per motion frame from the WAV energy.
//! - [`locomotion`] — standing fraction and mean root speed (m/s).
//! - [`pair`] — the pair's midpoint drift per 10 s (m), the A/B root-velocity cosine and the
//!   fraction of frames with the roots under 0.3 m apart.
//! - [`facing`] — fraction of person-frames facing the partner within 45 deg, and of the
//!   listener facing the speaker.
//! - [`feet`] — support-toe height p50 / p95 (m), frames with a toe below -1 cm, skate.
//! - [`turns`] — turn taking: the fraction of turn changes on which the new listener turns
//!   towards the new speaker within 1 s.
//!
//! [`battery`] computes them all for one set of persons and pairs, as
//! [`crate::score::score_sets`] records them under their [`Metric`] keys.

pub mod facing;
pub mod feet;
pub mod gesture;
pub mod jitter;
pub mod locomotion;
pub mod pair;
pub mod signal;
pub mod turns;
pub mod voice;

#[cfg(test)]
pub(crate) mod testing;

use dyad_data::skeleton::Skeleton;

use crate::error::MetricError;
use crate::metric::Metric;
use crate::positions::{JointPositions, PersonSample};

/// The battery's figures that read one person at a time (all persons of a set pooled).
pub const PERSON_FIGURES: [Metric; 13] = [
    Metric::JerkP50,
    Metric::JerkP95,
    Metric::AccelP50,
    Metric::AccelP95,
    Metric::HandSpeedP50,
    Metric::HandSpeedP95,
    Metric::SpeakListen,
    Metric::Standing,
    Metric::RootSpeed,
    Metric::ToeHeightP50,
    Metric::ToeHeightP95,
    Metric::BelowFloor,
    Metric::Skate,
];

/// The battery's figures that read a pair (two-person clips only).
pub const PAIR_FIGURES: [Metric; 6] = [
    Metric::Drift,
    Metric::VelocityCosine,
    Metric::Close,
    Metric::Facing,
    Metric::ListenerFacing,
    Metric::TurnResponse,
];

/// Every figure of the battery (see [`battery`]).
pub fn figures() -> Vec<Metric> {
    PERSON_FIGURES.into_iter().chain(PAIR_FIGURES).collect()
}

/// Every figure of the battery for `persons` (all persons of a set) and `pairs` (its
/// two-person clips), in [`figures`] order; a figure the data does not allow comes with the
/// reason.
pub fn battery(
    skeleton: &Skeleton,
    persons: &[&PersonSample],
    pairs: &[(&PersonSample, &PersonSample)],
) -> Vec<(Metric, Result<f64, MetricError>)> {
    let pos: Vec<&JointPositions> = persons.iter().map(|p| &p.positions).collect();
    let mut out = Vec::new();
    let [jp50, jp95, ap50, ap95] = match jitter::jitter(skeleton, &pos) {
        Ok(j) => [
            Ok(j.jerk_p50),
            Ok(j.jerk_p95),
            Ok(j.accel_p50),
            Ok(j.accel_p95),
        ],
        Err(e) => std::array::from_fn(|_| Err(e.clone())),
    };
    out.extend([
        (Metric::JerkP50, jp50),
        (Metric::JerkP95, jp95),
        (Metric::AccelP50, ap50),
        (Metric::AccelP95, ap95),
    ]);
    let hands = gesture::hand_speed_percentiles(skeleton, &pos);
    let [h50, h95] = match hands {
        Ok((a, b)) => [Ok(a), Ok(b)],
        Err(e) => std::array::from_fn(|_| Err(e.clone())),
    };
    out.extend([(Metric::HandSpeedP50, h50), (Metric::HandSpeedP95, h95)]);
    out.push((
        Metric::SpeakListen,
        gesture::speak_listen_ratio(skeleton, persons),
    ));
    let loco = locomotion::locomotion(skeleton, &pos);
    out.push((Metric::Standing, loco.clone().map(|l| l.0)));
    out.push((Metric::RootSpeed, loco.map(|l| l.1)));
    match feet::feet(skeleton, &pos) {
        Ok(f) => out.extend([
            (Metric::ToeHeightP50, Ok(f.toe_height_p50)),
            (Metric::ToeHeightP95, Ok(f.toe_height_p95)),
            (Metric::BelowFloor, Ok(f.below_floor)),
            (
                Metric::Skate,
                f.skate.ok_or(MetricError::TooFew {
                    metric: "skate",
                    what: "frames with the support toe below 5 cm",
                    need: 1,
                    got: 0,
                }),
            ),
        ]),
        Err(e) => out.extend(
            [
                Metric::ToeHeightP50,
                Metric::ToeHeightP95,
                Metric::BelowFloor,
                Metric::Skate,
            ]
            .map(|m| (m, Err(e.clone()))),
        ),
    }
    let pos_pairs: Vec<(&JointPositions, &JointPositions)> = pairs
        .iter()
        .map(|(a, b)| (&a.positions, &b.positions))
        .collect();
    out.extend([
        (Metric::Drift, pair::midpoint_drift(skeleton, &pos_pairs)),
        (
            Metric::VelocityCosine,
            pair::velocity_cosine(skeleton, &pos_pairs),
        ),
        (Metric::Close, pair::closeness(skeleton, &pos_pairs)),
        (Metric::Facing, facing::facing(skeleton, &pos_pairs)),
        (
            Metric::ListenerFacing,
            facing::listener_facing(skeleton, pairs),
        ),
        (Metric::TurnResponse, turns::turn_response(skeleton, pairs)),
    ]);
    out
}
