//! The six BVH channel kinds.
//!
//! In: a channel name from a `CHANNELS` line (`Xposition` ... `Zrotation`, any letter case).
//! Out: a [`Channel`], which prints back under its canonical BVH name.

use std::fmt;
use std::str::FromStr;

/// One motion channel of a joint: a translation or an Euler rotation (degrees) about an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    /// All six channels, positions first, each in X, Y, Z order.
    pub const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// `true` for `Xposition`, `Yposition`, `Zposition`.
    pub fn is_position(self) -> bool {
        matches!(
            self,
            Channel::Xposition | Channel::Yposition | Channel::Zposition
        )
    }

    /// `true` for `Xrotation`, `Yrotation`, `Zrotation`.
    pub fn is_rotation(self) -> bool {
        !self.is_position()
    }

    /// The axis the channel acts on: 0 = X, 1 = Y, 2 = Z.
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }

    /// The canonical BVH spelling, e.g. `"Zrotation"`.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A channel name that is not one of the six BVH channels.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown channel '{0}': expected one of Xposition, Yposition, Zposition, Xrotation, \
     Yrotation, Zrotation"
)]
pub struct UnknownChannel(pub String);

impl FromStr for Channel {
    type Err = UnknownChannel;

    /// Parses a BVH channel name, ignoring letter case (`XROTATION` is `Xrotation`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Channel::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownChannel(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_classify() {
        for (i, c) in Channel::ALL.into_iter().enumerate() {
            assert_eq!(c.to_string().parse::<Channel>(), Ok(c));
            assert_eq!(c.axis(), i % 3);
            assert_eq!(c.is_position(), i < 3);
            assert_eq!(c.is_rotation(), i >= 3);
        }
        assert_eq!("zROTATION".parse::<Channel>(), Ok(Channel::Zrotation));
    }

    #[test]
    fn unknown_names_are_rejected_with_the_list() {
        let err = "Wrotation".parse::<Channel>().unwrap_err();
        assert_eq!(err.0, "Wrotation");
        assert!(err.to_string().contains("expected one of Xposition"));
        assert!("".parse::<Channel>().is_err());
    }
}
