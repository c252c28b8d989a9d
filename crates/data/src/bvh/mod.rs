//! BVH reading and writing for any skeleton (SPEC 3.1).
//!
//! In: BVH text ([`parse`]) or a file ([`read`]). Out: a [`Bvh`] — the joint hierarchy in file
//! (depth-first) order plus the raw motion table — and back again ([`to_string`], [`write`]).
//! [`inspect::report`] summarises a [`Bvh`] for `dyad inspect`.
//!
//! This module only stores what the file says; it does not interpret Euler angles (that is
//! the job of the rotation and FK code). Semantics kept from the format:
//! - Joints are listed depth-first, so a joint's `parent` index is always smaller than its own.
//!   Index 0 is the single `ROOT`; a file with several `ROOT`s is rejected.
//! - Each joint has its own channel list in file order (any order, any subset of the six
//!   channels, at most once each; 0, 3 and 6 are the usual counts). A joint without a
//!   `CHANNELS` line has no channels.
//! - `motion` is row-major `[num_frames][num_channels]`, columns in joint order and, inside a
//!   joint, in that joint's channel order ([`Bvh::channel_offsets`]). Position channels replace
//!   the joint's OFFSET; rotation values are degrees.
//! - `End Site` blocks are kept as `end_site` (the end-site offset of that joint).
//!
//! Decisions on edge cases:
//! - `Frames: 0` is allowed (a hierarchy-only rest pose); no motion lines may follow it.
//! - More motion lines than `Frames:` declares is an error, and so is fewer: a short file is
//!   a truncated file, and silently returning part of it would hide the damage.
//! - Every motion line must hold exactly [`Bvh::num_channels`] finite numbers; blank lines
//!   anywhere are ignored. NaN and infinities are errors wherever they appear.
//! - `Frame Time:` must be a finite number > 0.
//! - Keywords (`HIERARCHY`, `ROOT`, `JOINT`, `End Site`, `OFFSET`, `CHANNELS`, `MOTION`,
//!   `Frames:`, `Frame Time:`) and channel names are matched case-insensitively; joint names
//!   are single whitespace-free tokens and may contain `:` (`mixamorig:Hips`).
//!
//! Every parse error carries a 1-based line number ([`BvhError::line`]); the parser is
//! iterative (no recursion), so nesting depth cannot overflow the stack.
//!
//! ```
//! let text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n \
//!             End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n1 2 3\n";
//! let bvh = dyad_data::bvh::parse(text).unwrap();
//! assert_eq!(bvh.num_channels(), 3);
//! assert_eq!(bvh.frame(0), &[1.0, 2.0, 3.0]);
//! let again = dyad_data::bvh::parse(&dyad_data::bvh::to_string(&bvh)).unwrap();
//! assert_eq!(again, bvh);
//! ```

mod channel;
mod error;
pub mod inspect;
mod lexer;
mod motion;
mod parse;
mod write;

pub use channel::{Channel, UnknownChannel};
pub use error::BvhError;
pub use parse::{parse, read};
pub use write::{to_string, write};

/// One joint of a BVH hierarchy.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    /// The name after `ROOT`/`JOINT`, verbatim (prefixes such as `mixamorig:` kept).
    pub name: String,
    /// Index of the parent joint in [`Bvh::joints`]; `None` only for the root (index 0).
    pub parent: Option<usize>,
    /// Rest offset from the parent, in file units.
    pub offset: [f64; 3],
    /// This joint's channels in file order; their values are consecutive motion columns.
    pub channels: Vec<Channel>,
    /// Offset of the `End Site` block of this joint, if it has one.
    pub end_site: Option<[f64; 3]>,
}

/// A parsed BVH file: hierarchy and motion, exactly as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    /// Joints in file (depth-first) order; parents come before their children.
    pub joints: Vec<BvhJoint>,
    /// Seconds per frame (`Frame Time:`), > 0.
    pub frame_time: f64,
    /// Number of frames (`Frames:`).
    pub num_frames: usize,
    /// Row-major `[num_frames][num_channels]`, channels in joint order.
    pub motion: Vec<f64>,
}

impl Bvh {
    /// Total number of channels (motion columns) over all joints.
    pub fn num_channels(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// First motion column of each joint (one entry per joint; a joint without channels
    /// gets the column where its channels would start).
    pub fn channel_offsets(&self) -> Vec<usize> {
        let mut next = 0;
        self.joints
            .iter()
            .map(|j| {
                let first = next;
                next += j.channels.len();
                first
            })
            .collect()
    }

    /// The motion values of frame `i` (`num_channels` of them).
    ///
    /// # Panics
    /// If `i >= num_frames` or the motion table is shorter than `num_frames * num_channels`
    /// (a [`Bvh`] that fails [`Bvh::validate`]); [`Bvh::try_frame`] is the checked form.
    pub fn frame(&self, i: usize) -> &[f64] {
        self.try_frame(i).unwrap_or_else(|| {
            panic!(
                "frame {i} requested from a BVH with {} frames of {} channels ({} values)",
                self.num_frames,
                self.num_channels(),
                self.motion.len()
            )
        })
    }

    /// The motion values of frame `i`, or `None` when there is no such frame.
    pub fn try_frame(&self, i: usize) -> Option<&[f64]> {
        if i >= self.num_frames {
            return None;
        }
        let n = self.num_channels();
        let start = i.checked_mul(n)?;
        self.motion.get(start..start.checked_add(n)?)
    }

    /// Frames per second, `1 / frame_time`.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Duration in seconds, `num_frames * frame_time` (each frame lasts one frame time).
    pub fn duration(&self) -> f64 {
        self.num_frames as f64 * self.frame_time
    }

    /// Index of the first joint called `name` (exact, case-sensitive match).
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Checks the invariants the reader guarantees, for a [`Bvh`] built or edited in code:
    /// at least one joint, joint 0 is the only root, joints are in depth-first order (each
    /// joint's parent is the previous joint or one of its ancestors, so parents come first),
    /// names are single tokens (non-empty, no whitespace, not a brace), channels are
    /// distinct per joint, `motion.len() == num_frames * num_channels`, all numbers finite, `frame_time > 0`.
    pub fn validate(&self) -> Result<(), BvhError> {
        let invalid = |msg: String| Err(BvhError::Invalid(msg));
        if self.joints.is_empty() {
            return invalid("the hierarchy has no joints; a BVH needs a ROOT".into());
        }
        // The path from the root to the previous joint; a joint's parent must be on it.
        let mut chain: Vec<usize> = Vec::new();
        for (i, joint) in self.joints.iter().enumerate() {
            let who = format!("joint {i} '{}'", joint.name);
            let braces = joint.name == "{" || joint.name == "}";
            if joint.name.is_empty() || braces || joint.name.chars().any(char::is_whitespace) {
                return invalid(format!(
                    "{who}: a joint name must be one non-empty token without whitespace, not a brace"
                ));
            }
            match (i, joint.parent) {
                (0, None) => {}
                (0, Some(p)) => return invalid(format!("{who}: the root cannot have parent {p}")),
                (_, None) => {
                    return invalid(format!(
                        "{who} has no parent: only joint 0 may be a root (one ROOT per file)"
                    ));
                }
                (_, Some(p)) if p >= i => {
                    return invalid(format!(
                        "{who}: parent {p} must come before the joint (depth-first order)"
                    ));
                }
                (_, Some(p)) => {
                    while chain.last().is_some_and(|&top| top != p) {
                        chain.pop();
                    }
                    if chain.is_empty() {
                        return invalid(format!(
                            "{who}: parent {p} is not joint {} or one of its ancestors, so the \
                             joints are not in depth-first (file) order",
                            i - 1
                        ));
                    }
                }
            }
            chain.push(i);
            for (k, c) in joint.channels.iter().enumerate() {
                if joint.channels[..k].contains(c) {
                    return invalid(format!("{who}: channel {c} listed twice"));
                }
            }
            let finite = joint.offset.iter().chain(joint.end_site.iter().flatten());
            if !finite.into_iter().all(|v| v.is_finite()) {
                return invalid(format!("{who}: OFFSET or End Site has a non-finite value"));
            }
        }
        if !(self.frame_time.is_finite() && self.frame_time > 0.0) {
            return invalid(format!(
                "frame_time {} must be a finite number of seconds > 0",
                self.frame_time
            ));
        }
        let expected = self.num_frames.checked_mul(self.num_channels());
        if expected != Some(self.motion.len()) {
            return invalid(format!(
                "motion has {} values but {} frames x {} channels need {}",
                self.motion.len(),
                self.num_frames,
                self.num_channels(),
                expected.map_or_else(|| "more than fit in memory".to_string(), |e| e.to_string())
            ));
        }
        if let Some(k) = self.motion.iter().position(|v| !v.is_finite()) {
            let n = self.num_channels().max(1);
            return invalid(format!(
                "motion value {} (frame {}, column {}) is not finite",
                self.motion[k],
                k / n,
                k % n
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_joint() -> Bvh {
        Bvh {
            joints: vec![
                BvhJoint {
                    name: "Hips".into(),
                    parent: None,
                    offset: [0.0; 3],
                    channels: vec![
                        Channel::Xposition,
                        Channel::Yposition,
                        Channel::Zposition,
                        Channel::Zrotation,
                        Channel::Yrotation,
                        Channel::Xrotation,
                    ],
                    end_site: None,
                },
                BvhJoint {
                    name: "Spine".into(),
                    parent: Some(0),
                    offset: [0.0, 10.0, 0.0],
                    channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
                    end_site: Some([0.0, 5.0, 0.0]),
                },
            ],
            frame_time: 1.0 / 30.0,
            num_frames: 2,
            motion: (0..18).map(f64::from).collect(),
        }
    }

    #[test]
    fn layout_helpers() {
        let b = two_joint();
        assert_eq!(b.num_channels(), 9);
        assert_eq!(b.channel_offsets(), vec![0, 6]);
        assert_eq!(
            b.frame(1),
            &[9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0]
        );
        assert_eq!(b.try_frame(2), None);
        assert!((b.fps() - 30.0).abs() < 1e-12);
        assert!((b.duration() - 2.0 / 30.0).abs() < 1e-12);
        assert_eq!(b.joint_index("Spine"), Some(1));
        assert_eq!(b.joint_index("spine"), None);
        b.validate().unwrap();
    }

    #[test]
    fn validate_rejects_each_broken_invariant() {
        type Break = Box<dyn Fn(&mut Bvh)>;
        let cases: Vec<(&str, Break)> = vec![
            ("no joints", Box::new(|b| b.joints.clear())),
            ("has no parent", Box::new(|b| b.joints[1].parent = None)),
            (
                "must come before",
                Box::new(|b| b.joints[1].parent = Some(1)),
            ),
            (
                "cannot have parent",
                Box::new(|b| b.joints[0].parent = Some(0)),
            ),
            (
                "depth-first",
                Box::new(|b| {
                    let mut leaf = b.joints[1].clone();
                    leaf.parent = Some(1);
                    let mut sibling = b.joints[1].clone();
                    sibling.parent = Some(0);
                    sibling.channels.clear();
                    b.joints.push(sibling);
                    b.joints.push(leaf);
                }),
            ),
            (
                "listed twice",
                Box::new(|b| b.joints[1].channels[1] = Channel::Zrotation),
            ),
            (
                "non-finite",
                Box::new(|b| b.joints[1].end_site = Some([f64::NAN, 0.0, 0.0])),
            ),
            ("frame_time", Box::new(|b| b.frame_time = 0.0)),
            (
                "motion has 17 values",
                Box::new(|b| {
                    b.motion.pop();
                }),
            ),
            (
                "frame 1, column 3",
                Box::new(|b| b.motion[12] = f64::INFINITY),
            ),
            (
                "one non-empty token",
                Box::new(|b| b.joints[1].name = "Left Arm".into()),
            ),
        ];
        for (needle, break_it) in cases {
            let mut b = two_joint();
            break_it(&mut b);
            let err = b.validate().expect_err(needle).to_string();
            assert!(err.contains(needle), "{needle:?} not in {err:?}");
        }
    }
}
