//! The metrics by name: each [`Metric`] knows its label, unit and which [`Direction`] is
//! better, so results files, summaries and tables agree on one definition (SPEC 7).

use serde::{Deserialize, Serialize};

/// Which way a metric improves; tables render it as an arrow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Lower,
    Higher,
}

impl Direction {
    /// The table arrow: `↓` (lower is better) or `↑`.
    pub fn arrow(self) -> &'static str {
        match self {
            Direction::Lower => "↓",
            Direction::Higher => "↑",
        }
    }

    /// The LaTeX arrow, as the paper writes it.
    pub fn latex_arrow(self) -> &'static str {
        match self {
            Direction::Lower => "$\\downarrow$",
            Direction::Higher => "$\\uparrow$",
        }
    }

    /// Whether `a` is strictly better than `b`.
    pub fn better(self, a: f64, b: f64) -> bool {
        match self {
            Direction::Lower => a < b,
            Direction::Higher => a > b,
        }
    }
}

/// The paper's metrics (sec. 4, SPEC 7). The serde names are the keys of results files and
/// table definitions.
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
}

impl Metric {
    pub const ALL: [Metric; 8] = [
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
        }
    }

    /// Parses a key (see [`Metric::key`]).
    pub fn from_key(key: &str) -> Option<Metric> {
        Metric::ALL.into_iter().find(|m| m.key() == key)
    }

    /// The column label the paper uses.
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
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Metric::Fpd => "m^2",
            Metric::Ba => "score in [0, 1]",
            Metric::Div => "m (L1 over a 60-frame window)",
            Metric::Dyn => "m per 10 s",
            Metric::FootSlid => "m/frame",
            Metric::Fdd => "(standardised units)^2",
            Metric::InteractionDiv => "m (L1 over a 60-frame window)",
            Metric::InfTime => "ms per 100 two-person frames",
        }
    }

    /// Which way is better; these are the paper's arrows (Tables 2-5).
    pub fn direction(self) -> Direction {
        match self {
            Metric::Fpd | Metric::FootSlid | Metric::Fdd | Metric::InfTime => Direction::Lower,
            Metric::Ba | Metric::Div | Metric::Dyn | Metric::InteractionDiv => Direction::Higher,
        }
    }

    /// Decimals shown in tables (the paper's precision).
    pub fn decimals(self) -> usize {
        match self {
            Metric::FootSlid => 4,
            Metric::InfTime => 1,
            _ => 2,
        }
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
        assert!(Direction::Lower.better(1.0, 2.0));
        assert!(!Direction::Higher.better(1.0, 2.0));
    }
}
