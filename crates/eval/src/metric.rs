//! The metrics by name: each [`Metric`] knows its label, unit and which [`Direction`] is
//! better, so results files, summaries and tables agree on one definition (SPEC 7 and the
//! quality battery of `docs/metrics.md`).

use serde::{Deserialize, Serialize};

/// Which way a metric improves; tables render it as an arrow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Lower,
    Higher,
    /// Closest to the ground truth is better (the quality battery: a model can be too
    /// smooth as well as too jittery); as a ratio to the ground truth, closest to 1.
    Target,
}

impl Direction {
    /// The table arrow: `↓` (lower is better), `↑` or `≈` (closest to the ground truth).
    pub fn arrow(self) -> &'static str {
        match self {
            Direction::Lower => "↓",
            Direction::Higher => "↑",
            Direction::Target => "≈",
        }
    }

    /// The LaTeX arrow, as the paper writes it.
    pub fn latex_arrow(self) -> &'static str {
        match self {
            Direction::Lower => "$\\downarrow$",
            Direction::Higher => "$\\uparrow$",
            Direction::Target => "$\\approx$",
        }
    }

    /// Whether `a` is strictly better than `b`, given the target (the ground truth's value,
    /// which only [`Direction::Target`] reads; without one nothing is better).
    pub fn better(self, a: f64, b: f64, target: Option<f64>) -> bool {
        match self {
            Direction::Lower => a < b,
            Direction::Higher => a > b,
            Direction::Target => target.is_some_and(|t| (a - t).abs() < (b - t).abs()),
        }
    }
}

/// The paper's metrics (sec. 4, SPEC 7), BA's chance level and the motion-quality battery
/// (issue 22, [`crate::metrics::quality`]). The serde names are the keys of results files and
/// table definitions; `docs/metrics.md` defines each with its unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Frechet pose distance ([`crate::metrics::pose::fpd`]).
    Fpd,
    /// Beat alignment ([`crate::metrics::beat_align::beat_align`]).
    Ba,
    /// Motion diversity ([`crate::metrics::diversity::diversity`]).
    Div,
    /// Dynamics: root path length per 10 s ([`crate::metrics::dynamics::dynamics`]).
    Dyn,
    /// Foot sliding ([`crate::metrics::foot_sliding::foot_sliding`]).
    FootSlid,
    /// Frechet distance-matrix distance ([`crate::metrics::interaction::fdd`]).
    Fdd,
    /// Interaction diversity ([`crate::metrics::interaction::interaction_diversity`]).
    InteractionDiv,
    /// Inference time per 100 two-person frames
    /// ([`crate::metrics::inference_time::InferenceTime`]).
    InfTime,
    /// BA against uniformly drawn onsets ([`crate::metrics::beat_chance`]).
    BaRand,
    /// BA - BA_rand ([`crate::metrics::beat_chance`]).
    BaGain,
    /// Median upper-body joint jerk ([`crate::metrics::quality::jitter`]).
    JerkP50,
    /// 95th percentile of the upper-body joint jerk.
    JerkP95,
    /// Median upper-body joint acceleration ([`crate::metrics::quality::jitter`]).
    AccelP50,
    /// 95th percentile of the upper-body joint acceleration.
    AccelP95,
    /// Median smoothed root-relative hand speed ([`crate::metrics::quality::gesture`]).
    HandSpeedP50,
    /// 95th percentile of the smoothed root-relative hand speed.
    HandSpeedP95,
    /// Hand speed while the own voice is active over while it is not
    /// ([`crate::metrics::quality::gesture::speak_listen_ratio`]).
    SpeakListen,
    /// Fraction of person-frames standing ([`crate::metrics::quality::locomotion`]).
    Standing,
    /// Mean smoothed root floor speed ([`crate::metrics::quality::locomotion`]).
    RootSpeed,
    /// Median support-toe height ([`crate::metrics::quality::feet`]).
    ToeHeightP50,
    /// 95th percentile of the support-toe height.
    ToeHeightP95,
    /// Fraction of person-frames with a toe below -1 cm ([`crate::metrics::quality::feet`]).
    BelowFloor,
    /// Fraction of support-toe contact frames that skate ([`crate::metrics::quality::feet`]).
    Skate,
    /// The pair's midpoint drift per 10 s ([`crate::metrics::quality::pair`]).
    Drift,
    /// Speed-weighted cosine of the two root velocities ([`crate::metrics::quality::pair`]).
    VelocityCosine,
    /// Fraction of pair-frames with the roots under 0.3 m apart
    /// ([`crate::metrics::quality::pair`]).
    Close,
    /// Fraction of person-frames facing the partner within 45 deg
    /// ([`crate::metrics::quality::facing`]).
    Facing,
    /// Fraction of one-speaker frames on which the listener faces the speaker
    /// ([`crate::metrics::quality::facing`]).
    ListenerFacing,
    /// Fraction of turn changes on which the new listener turns towards the new speaker
    /// ([`crate::metrics::quality::turns`]).
    TurnResponse,
}

impl Metric {
    pub const ALL: [Metric; 29] = [
        Metric::Fpd,
        Metric::Ba,
        Metric::Div,
        Metric::Dyn,
        Metric::FootSlid,
        Metric::Fdd,
        Metric::InteractionDiv,
        Metric::InfTime,
        Metric::BaRand,
        Metric::BaGain,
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
        Metric::Drift,
        Metric::VelocityCosine,
        Metric::Close,
        Metric::Facing,
        Metric::ListenerFacing,
        Metric::TurnResponse,
    ];

    /// The paper's eight metrics (SPEC 7), in [`Metric::ALL`] order.
    pub const PAPER: [Metric; 8] = [
        Metric::Fpd,
        Metric::Ba,
        Metric::Div,
        Metric::Dyn,
        Metric::FootSlid,
        Metric::Fdd,
        Metric::InteractionDiv,
        Metric::InfTime,
    ];

    /// The key in results files and table definitions (`fpd`, `foot_slid`, ...).
    pub fn key(self) -> &'static str {
        match self {
            Metric::Fpd => "fpd",
            Metric::Ba => "ba",
            Metric::Div => "div",
            Metric::Dyn => "dyn",
            Metric::FootSlid => "foot_slid",
            Metric::Fdd => "fdd",
            Metric::InteractionDiv => "interaction_div",
            Metric::InfTime => "inf_time",
            Metric::BaRand => "ba_rand",
            Metric::BaGain => "ba_gain",
            Metric::JerkP50 => "jerk_p50",
            Metric::JerkP95 => "jerk_p95",
            Metric::AccelP50 => "accel_p50",
            Metric::AccelP95 => "accel_p95",
            Metric::HandSpeedP50 => "hand_speed_p50",
            Metric::HandSpeedP95 => "hand_speed_p95",
            Metric::SpeakListen => "speak_listen",
            Metric::Standing => "standing",
            Metric::RootSpeed => "root_speed",
            Metric::ToeHeightP50 => "toe_height_p50",
            Metric::ToeHeightP95 => "toe_height_p95",
            Metric::BelowFloor => "below_floor",
            Metric::Skate => "skate",
            Metric::Drift => "drift",
            Metric::VelocityCosine => "velocity_cosine",
            Metric::Close => "close",
            Metric::Facing => "facing",
            Metric::ListenerFacing => "listener_facing",
            Metric::TurnResponse => "turn_response",
        }
    }

    /// The label of a column in a table without the paper's group headings: the paper's
    /// label, but Interaction Div's, which the paper writes "Div." under its "Interaction"
    /// heading, is "Int. Div." (so that a flat table does not head two columns "Div.").
    pub fn column_label(self) -> &'static str {
        match self {
            Metric::InteractionDiv => "Int. Div.",
            m => m.label(),
        }
    }

    /// Parses a key (see [`Metric::key`]).
    pub fn from_key(key: &str) -> Option<Metric> {
        Metric::ALL.into_iter().find(|m| m.key() == key)
    }

    /// The column label the paper uses (the battery's: short labels of our own).
    pub fn label(self) -> &'static str {
        match self {
            Metric::Fpd => "FPD",
            Metric::Ba => "BA",
            Metric::Div => "Div.",
            Metric::Dyn => "Dyn.",
            Metric::FootSlid => "Foot.Slid.",
            Metric::Fdd => "FDD",
            Metric::InteractionDiv => "Div.",
            Metric::InfTime => "Inf.Time",
            Metric::BaRand => "BA_rand",
            Metric::BaGain => "BA_gain",
            Metric::JerkP50 => "Jerk p50",
            Metric::JerkP95 => "Jerk p95",
            Metric::AccelP50 => "Acc. p50",
            Metric::AccelP95 => "Acc. p95",
            Metric::HandSpeedP50 => "Hand p50",
            Metric::HandSpeedP95 => "Hand p95",
            Metric::SpeakListen => "Speak/Listen",
            Metric::Standing => "Standing",
            Metric::RootSpeed => "Root speed",
            Metric::ToeHeightP50 => "Toe p50",
            Metric::ToeHeightP95 => "Toe p95",
            Metric::BelowFloor => "Below floor",
            Metric::Skate => "Skate",
            Metric::Drift => "Drift",
            Metric::VelocityCosine => "cos(vA, vB)",
            Metric::Close => "Close",
            Metric::Facing => "Facing",
            Metric::ListenerFacing => "Listener facing",
            Metric::TurnResponse => "Turn response",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Metric::Fpd => "m^2",
            Metric::Ba | Metric::BaRand => "score in [0, 1]",
            Metric::BaGain => "score difference in [-1, 1]",
            Metric::Div => "m (L1 over a 60-frame window)",
            Metric::Dyn => "m per 10 s",
            Metric::FootSlid => "m/frame",
            Metric::Fdd => "(standardised units)^2",
            Metric::InteractionDiv => "m (L1 over a 60-frame window)",
            Metric::InfTime => "ms per 100 two-person frames",
            Metric::JerkP50 | Metric::JerkP95 => "m/s^3",
            Metric::AccelP50 | Metric::AccelP95 => "m/s^2",
            Metric::HandSpeedP50 | Metric::HandSpeedP95 | Metric::RootSpeed => "m/s",
            Metric::SpeakListen => "ratio of mean hand speeds",
            Metric::Standing | Metric::BelowFloor | Metric::Skate | Metric::Close => {
                "fraction of frames"
            }
            Metric::Facing | Metric::ListenerFacing => "fraction of frames",
            Metric::TurnResponse => "fraction of turn changes",
            Metric::ToeHeightP50 | Metric::ToeHeightP95 => "m",
            Metric::Drift => "m per 10 s",
            Metric::VelocityCosine => "cosine in [-1, 1]",
        }
    }

    /// Which way is better; for the paper's metrics these are the paper's arrows
    /// (Tables 2-5), for the battery closest to the ground truth except where the ground
    /// truth is 0 by construction (toes below the floor, skating).
    pub fn direction(self) -> Direction {
        match self {
            Metric::Fpd | Metric::FootSlid | Metric::Fdd | Metric::InfTime => Direction::Lower,
            Metric::BelowFloor | Metric::Skate => Direction::Lower,
            Metric::Ba | Metric::Div | Metric::Dyn | Metric::InteractionDiv => Direction::Higher,
            Metric::BaGain => Direction::Higher,
            _ => Direction::Target,
        }
    }

    /// Decimals shown in tables (the paper's precision).
    pub fn decimals(self) -> usize {
        match self {
            Metric::FootSlid => 4,
            Metric::InfTime => 1,
            Metric::ToeHeightP50 | Metric::ToeHeightP95 => 3,
            Metric::BelowFloor | Metric::Skate | Metric::Close => 3,
            Metric::JerkP50 | Metric::JerkP95 | Metric::AccelP50 | Metric::AccelP95 => 1,
            _ => 2,
        }
    }

    /// The smallest ground-truth magnitude a ratio to the ground truth is taken against: a
    /// figure whose ground truth is about 0 by construction (feet on the floor, a pair that
    /// stays in place, no skating) has no meaningful ratio, so below its resolution — 1 mm
    /// for toe heights, 1 cm per 10 s for drift, 0.1 % for fractions — there is none.
    pub fn ratio_floor(self) -> f64 {
        match self {
            Metric::ToeHeightP50 | Metric::ToeHeightP95 => 1e-3,
            Metric::Drift => 1e-2,
            Metric::Standing
            | Metric::BelowFloor
            | Metric::Skate
            | Metric::Close
            | Metric::Facing
            | Metric::ListenerFacing
            | Metric::TurnResponse => 1e-3,
            _ => 1e-9,
        }
    }

    /// Whether the figure belongs to the quality battery (and has a ratio to the ground
    /// truth in results files).
    pub fn is_quality(self) -> bool {
        crate::metrics::quality::figures().contains(&self)
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_two_metrics_share_a_column_label() {
        let mut labels: Vec<&str> = Metric::ALL.iter().map(|m| m.column_label()).collect();
        labels.sort_unstable();
        let n = labels.len();
        labels.dedup();
        assert_eq!(labels.len(), n, "{labels:?}");
        assert_eq!(
            Metric::InteractionDiv.label(),
            "Div.",
            "the paper's label stays"
        );
    }

    #[test]
    fn keys_round_trip_and_match_serde() {
        for m in Metric::ALL {
            assert_eq!(Metric::from_key(m.key()), Some(m));
            assert_eq!(
                serde_json::to_string(&m).unwrap(),
                format!("\"{}\"", m.key())
            );
        }
        assert_eq!(Metric::from_key("fid"), None);
    }

    #[test]
    fn directions_follow_the_paper() {
        assert_eq!(Metric::Fpd.direction(), Direction::Lower);
        assert_eq!(Metric::Ba.direction(), Direction::Higher);
        assert!(Direction::Lower.better(1.0, 2.0, None));
        assert!(!Direction::Higher.better(1.0, 2.0, None));
        // Closest to the target: 1.9 beats 2.5 against 2; no target, no winner.
        assert!(Direction::Target.better(1.9, 2.5, Some(2.0)));
        assert!(!Direction::Target.better(2.5, 1.9, Some(2.0)));
        assert!(!Direction::Target.better(1.9, 2.5, None));
        assert_eq!(Metric::BaGain.direction(), Direction::Higher);
        assert_eq!(Metric::JerkP50.direction(), Direction::Target);
    }
}
