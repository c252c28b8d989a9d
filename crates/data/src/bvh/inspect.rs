//! What `dyad inspect` says about a BVH file.
//!
//! In: a [`Bvh`] (any, validated or not: nothing here panics or indexes blindly).
//! Out: an [`InspectReport`] — hierarchy with depths and channels, frames, fps, duration,
//! channel layout, rest height with a unit guess, and a list of problems — whose `Display`
//! is the command's output.
//!
//! The rest height is the Y extent (max - min) of the rest-pose joint positions, obtained by
//! summing OFFSETs down the hierarchy (no rotations, no end sites). A person is 0.3-3 units tall
//! in metres or 30-300 in centimetres; anything else is reported as a likely scale error.

use std::collections::BTreeMap;
use std::fmt;

use super::{Bvh, Channel};

/// Frame rates that motion-capture and animation tools commonly use.
pub const COMMON_FPS: [f64; 10] = [
    24.0, 25.0, 30.0, 48.0, 50.0, 60.0, 90.0, 100.0, 120.0, 240.0,
];

/// One line of the hierarchy listing.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSummary {
    pub name: String,
    /// 0 for the root.
    pub depth: usize,
    pub channels: Vec<Channel>,
    pub has_end_site: bool,
}

/// How many joints share one channel order.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutGroup {
    pub channels: Vec<Channel>,
    /// Names of the joints (other than the root) with exactly this channel list.
    pub joints: Vec<String>,
}

/// The unit the rest height suggests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitGuess {
    Metres,
    Centimetres,
    /// Neither a person in metres nor in centimetres.
    Unknown,
}

/// Everything `dyad inspect` prints.
#[derive(Debug, Clone, PartialEq)]
pub struct InspectReport {
    pub joints: Vec<JointSummary>,
    pub num_frames: usize,
    pub frame_time: f64,
    pub fps: f64,
    pub duration_s: f64,
    /// The root's channels (empty when there are no joints).
    pub root_channels: Vec<Channel>,
    /// Channel orders of the other joints, most used first.
    pub layout: Vec<LayoutGroup>,
    /// Y extent of the rest pose in file units.
    pub rest_height: f64,
    pub units: UnitGuess,
    /// Human-readable problems; empty when none were found.
    pub problems: Vec<String>,
}

impl InspectReport {
    /// Rest height in metres under the unit guess (`None` when the unit is unknown).
    pub fn rest_height_m(&self) -> Option<f64> {
        match self.units {
            UnitGuess::Metres => Some(self.rest_height),
            UnitGuess::Centimetres => Some(self.rest_height / 100.0),
            UnitGuess::Unknown => None,
        }
    }
}

/// Analyses `bvh`.
pub fn report(bvh: &Bvh) -> InspectReport {
    let (depth, rest) = rest_pose(bvh);
    let rest_height = extent(&rest, 1);
    let units = match rest_height {
        h if (0.3..=3.0).contains(&h) => UnitGuess::Metres,
        h if (30.0..=300.0).contains(&h) => UnitGuess::Centimetres,
        _ => UnitGuess::Unknown,
    };
    let joints: Vec<JointSummary> = bvh
        .joints
        .iter()
        .zip(&depth)
        .map(|(j, &d)| JointSummary {
            name: j.name.clone(),
            depth: d,
            channels: j.channels.clone(),
            has_end_site: j.end_site.is_some(),
        })
        .collect();
    let root_channels = bvh
        .joints
        .first()
        .map(|j| j.channels.clone())
        .unwrap_or_default();
    let mut problems = file_problems(bvh);
    problems.extend(joint_problems(bvh, rest_height));
    problems.extend(pose_problems(
        bvh.joints.len(),
        units,
        rest_height,
        extent(&rest, 2),
    ));
    InspectReport {
        joints,
        num_frames: bvh.num_frames,
        frame_time: bvh.frame_time,
        fps: bvh.fps(),
        duration_s: bvh.duration(),
        root_channels,
        layout: layout_groups(bvh),
        rest_height,
        units,
        problems,
    }
}

/// Each joint's depth and rest position. A parent index out of range (an unvalidated Bvh) is
/// treated as no parent rather than trusted.
fn rest_pose(bvh: &Bvh) -> (Vec<usize>, Vec<[f64; 3]>) {
    let n = bvh.joints.len();
    let mut depth = vec![0usize; n];
    let mut rest = vec![[0.0f64; 3]; n];
    for (i, joint) in bvh.joints.iter().enumerate() {
        let parent = joint.parent.filter(|&p| p < i);
        let (d, base) = parent.map_or((0, [0.0; 3]), |p| (depth[p] + 1, rest[p]));
        depth[i] = d;
        rest[i] = [
            base[0] + joint.offset[0],
            base[1] + joint.offset[1],
            base[2] + joint.offset[2],
        ];
    }
    (depth, rest)
}

/// The extent of the finite rest positions along `axis` (0 when there are none).
fn extent(rest: &[[f64; 3]], axis: usize) -> f64 {
    let values = rest.iter().map(|p| p[axis]).filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if hi >= lo { hi - lo } else { 0.0 }
}

/// The non-root joints grouped by channel layout, the largest group first.
fn layout_groups(bvh: &Bvh) -> Vec<LayoutGroup> {
    let mut groups: Vec<LayoutGroup> = Vec::new();
    for j in bvh.joints.iter().skip(1) {
        match groups.iter_mut().find(|g| g.channels == j.channels) {
            Some(g) => g.joints.push(j.name.clone()),
            None => groups.push(LayoutGroup {
                channels: j.channels.clone(),
                joints: vec![j.name.clone()],
            }),
        }
    }
    groups.sort_by_key(|g| std::cmp::Reverse(g.joints.len()));
    groups
}

/// Problems of the file as a whole: validation, values, frame rate, frames, names, the root.
fn file_problems(bvh: &Bvh) -> Vec<String> {
    let mut problems = Vec::new();
    if let Err(e) = bvh.validate() {
        problems.push(e.to_string());
    }
    let bad_values = bvh.motion.iter().filter(|v| !v.is_finite()).count();
    if bad_values > 0 {
        problems.push(format!("{bad_values} motion values are NaN or infinite"));
    }
    problems.extend(fps_problem(bvh.frame_time));
    if bvh.num_frames == 0 {
        problems.push("no motion frames (Frames: 0): the file holds only a rest pose".into());
    }
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    for j in &bvh.joints {
        *seen.entry(j.name.as_str()).or_default() += 1;
    }
    let dups: Vec<String> = seen
        .iter()
        .filter(|&(_, &c)| c > 1)
        .map(|(name, c)| format!("{name} (x{c})"))
        .collect();
    if !dups.is_empty() {
        problems.push(format!("duplicate joint names: {}", list(&dups)));
    }
    if let Some(root) = bvh.joints.first()
        && !root.channels.iter().any(|c| c.is_position())
    {
        problems.push(format!(
            "root '{}' has no position channels: it cannot move",
            root.name
        ));
    }
    problems
}

/// Problems of the non-root joints: position channels, partial rotations, zero-length bones.
fn joint_problems(bvh: &Bvh, rest_height: f64) -> Vec<String> {
    let mut problems = Vec::new();
    let mut positional = Vec::new();
    let mut odd_rotations = Vec::new();
    let mut zero_bones = Vec::new();
    let tiny = 1e-6 * rest_height.max(1.0);
    for j in bvh.joints.iter().skip(1) {
        if j.channels.iter().any(|c| c.is_position()) {
            positional.push(format!("{} ({} channels)", j.name, j.channels.len()));
        }
        let rotations = j.channels.iter().filter(|c| c.is_rotation()).count();
        if rotations != 0 && rotations != 3 {
            odd_rotations.push(format!("{} ({rotations})", j.name));
        }
        let length = j.offset.iter().map(|v| v * v).sum::<f64>().sqrt();
        if length <= tiny {
            zero_bones.push(j.name.clone());
        }
    }
    if !positional.is_empty() {
        problems.push(format!(
            "non-root joints with position channels (they replace the OFFSET; usually only the \
             root has 6 channels): {}",
            list(&positional)
        ));
    }
    if !odd_rotations.is_empty() {
        problems.push(format!(
            "joints with a partial rotation (not 0 or 3 rotation channels): {}",
            list(&odd_rotations)
        ));
    }
    if !zero_bones.is_empty() {
        problems.push(format!(
            "zero-length bones (OFFSET ~ 0): {}",
            list(&zero_bones)
        ));
    }
    problems
}

/// Problems of the rest pose's size and orientation (`joints` > 1 only).
fn pose_problems(joints: usize, units: UnitGuess, rest_height: f64, depth_z: f64) -> Vec<String> {
    let mut problems = Vec::new();
    if units == UnitGuess::Unknown && joints > 1 {
        problems.push(format!(
            "rest height {rest_height:.4} does not look like a person in metres (0.3-3) or \
             centimetres (30-300): check the file's scale"
        ));
    }
    if joints > 1 && rest_height < 0.5 * depth_z {
        problems.push(format!(
            "the rest pose is taller along Z ({depth_z:.4}) than along Y ({rest_height:.4}): the \
             file may be Z-up, but BVH here is Y-up (SPEC 2)"
        ));
    }
    problems
}

fn fps_problem(frame_time: f64) -> Option<String> {
    if !(frame_time.is_finite() && frame_time > 0.0) {
        return Some(format!(
            "frame time {frame_time} is not a positive number of seconds"
        ));
    }
    let fps = 1.0 / frame_time;
    // Exporters round the frame time (0.016666667 for 60 fps), so allow 0.01 fps of slack.
    let whole = fps.round();
    if (fps - whole).abs() > 0.01 {
        return Some(format!(
            "fps {fps:.4} is not a whole number (frame time {frame_time} s)"
        ));
    }
    if !COMMON_FPS.contains(&whole) {
        return Some(format!(
            "unusual frame rate {whole} fps (common: 24, 25, 30, 60, 120)"
        ));
    }
    None
}

/// Joins names, cutting long lists.
fn list(items: &[String]) -> String {
    const SHOWN: usize = 8;
    let head = items
        .iter()
        .take(SHOWN)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    match items.len().saturating_sub(SHOWN) {
        0 => head,
        more => format!("{head} and {more} more"),
    }
}

fn channel_list(channels: &[Channel]) -> String {
    if channels.is_empty() {
        return "(no channels)".into();
    }
    channels
        .iter()
        .map(|c| c.name())
        .collect::<Vec<_>>()
        .join(" ")
}

impl fmt::Display for InspectReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "joints: {}", self.joints.len())?;
        writeln!(f, "hierarchy:")?;
        for j in &self.joints {
            let site = if j.has_end_site { " + End Site" } else { "" };
            let indent = "  ".repeat(j.depth + 1);
            writeln!(
                f,
                "{indent}{} [{}]{site}",
                j.name,
                channel_list(&j.channels)
            )?;
        }
        writeln!(f, "frames: {}", self.num_frames)?;
        writeln!(f, "fps: {:.3} (frame time {} s)", self.fps, self.frame_time)?;
        writeln!(f, "duration: {:.3} s", self.duration_s)?;
        writeln!(f, "channel layout:")?;
        if let Some(root) = self.joints.first() {
            writeln!(
                f,
                "  root {}: {}",
                root.name,
                channel_list(&self.root_channels)
            )?;
        }
        for g in &self.layout {
            let noun = if g.joints.len() == 1 {
                "joint"
            } else {
                "joints"
            };
            write!(
                f,
                "  {} {noun}: {}",
                g.joints.len(),
                channel_list(&g.channels)
            )?;
            if g.joints.len() <= 3 {
                write!(f, " ({})", g.joints.join(", "))?;
            }
            writeln!(f)?;
        }
        write!(f, "rest height: {:.4} (file units", self.rest_height)?;
        match self.units {
            UnitGuess::Centimetres => writeln!(
                f,
                "; looks like centimetres: {:.3} m)",
                self.rest_height / 100.0
            )?,
            UnitGuess::Metres => writeln!(f, "; looks like metres: {:.3} m)", self.rest_height)?,
            UnitGuess::Unknown => writeln!(f, "; neither metres nor centimetres)")?,
        }
        if self.problems.is_empty() {
            writeln!(f, "problems: none")
        } else {
            writeln!(f, "problems ({}):", self.problems.len())?;
            self.problems
                .iter()
                .try_for_each(|p| writeln!(f, "  - {p}"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::parse;
    use super::*;

    /// Root at 90 cm, a 60 cm spine up and an 85 cm leg down: rest Y spans 5..150.
    const CLEAN: &str = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 90 0\n\
        CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n\
        JOINT Spine\n{\nOFFSET 0 60 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n\
        End Site\n{\nOFFSET 0 20 0\n}\n}\n\
        JOINT Leg\n{\nOFFSET 10 -85 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n}\n}\n\
        MOTION\nFrames: 60\nFrame Time: 0.0333333\n";

    fn clean_text() -> String {
        let row = ["0"; 12].join(" ") + "\n";
        format!("{CLEAN}{}", row.repeat(60))
    }

    #[test]
    fn clean_file_has_no_problems_and_hand_computed_numbers() {
        let r = report(&parse(&clean_text()).unwrap());
        assert_eq!(r.joints.len(), 3);
        assert_eq!(
            r.joints.iter().map(|j| j.depth).collect::<Vec<_>>(),
            [0, 1, 1]
        );
        assert_eq!(r.num_frames, 60);
        assert!((r.fps - 30.0).abs() < 1e-3);
        assert!((r.duration_s - 60.0 * 0.0333333).abs() < 1e-12);
        // Y of Hips 90, Spine 150, Leg 5: the End Site (170) is not a joint.
        assert!((r.rest_height - 145.0).abs() < 1e-12);
        assert_eq!(r.units, UnitGuess::Centimetres);
        assert_eq!(r.rest_height_m(), Some(1.45));
        assert_eq!(r.layout.len(), 1);
        assert_eq!(r.layout[0].joints, ["Spine", "Leg"]);
        assert_eq!(r.problems, Vec::<String>::new());
        let text = r.to_string();
        for needle in [
            "joints: 3\n",
            "\n  Hips [Xposition Yposition Zposition Zrotation Yrotation Xrotation]\n",
            "\n    Spine [Zrotation Xrotation Yrotation] + End Site\n",
            "frames: 60\n",
            "fps: 30.000",
            "duration: 2.000 s",
            "  root Hips: Xposition Yposition Zposition Zrotation Yrotation Xrotation\n",
            "  2 joints: Zrotation Xrotation Yrotation (Spine, Leg)\n",
            "rest height: 145.0000 (file units; looks like centimetres: 1.450 m)",
            "problems: none",
        ] {
            assert!(text.contains(needle), "{needle:?} not in\n{text}");
        }
    }

    #[test]
    fn metres_are_recognised() {
        let mut b = parse(&clean_text()).unwrap();
        for j in &mut b.joints {
            j.offset = j.offset.map(|v| v / 100.0);
        }
        let r = report(&b);
        assert_eq!(r.units, UnitGuess::Metres);
        assert!(r.problems.is_empty(), "{:?}", r.problems);
    }

    #[test]
    fn each_problem_is_reported() {
        let broken = clean_text()
            .replace(
                "JOINT Leg\n{\nOFFSET 10 -85 0\nCHANNELS 3",
                "JOINT Spine\n{\nOFFSET 0 0 0\nCHANNELS 3",
            )
            .replace("Frame Time: 0.0333333", "Frame Time: 0.0333667");
        let r = report(&parse(&broken).unwrap());
        let all = r.problems.join("\n");
        for needle in [
            "fps 29.9700 is not a whole number",
            "duplicate joint names: Spine (x2)",
            "zero-length bones (OFFSET ~ 0): Spine",
        ] {
            assert!(all.contains(needle), "{needle:?} not in\n{all}");
        }
        assert!(r.to_string().contains("problems (3):\n  - fps"), "{r}");

        let mut b = parse(&clean_text()).unwrap();
        b.joints[1].channels.insert(0, Channel::Yposition);
        b.joints[2].channels.pop();
        b.joints[0].channels.retain(|c| c.is_rotation());
        b.frame_time = 1.0 / 37.0;
        b.num_frames = 0;
        b.motion.clear();
        for j in &mut b.joints {
            j.offset = [j.offset[0], j.offset[2], j.offset[1]]; // Z-up
        }
        let all = report(&b).problems.join("\n");
        for needle in [
            "unusual frame rate 37 fps",
            "no motion frames",
            "root 'Hips' has no position channels",
            "position channels",
            "Spine (4 channels)",
            "partial rotation (not 0 or 3 rotation channels): Leg (2)",
            "may be Z-up",
            "does not look like a person",
        ] {
            assert!(all.contains(needle), "{needle:?} not in\n{all}");
        }
    }

    #[test]
    fn unvalidated_data_is_reported_not_a_panic() {
        let mut b = parse(&clean_text()).unwrap();
        b.joints[2].parent = Some(99);
        b.motion.truncate(5);
        b.motion[1] = f64::NAN;
        b.frame_time = f64::NAN;
        let r = report(&b);
        let all = r.problems.join("\n");
        assert!(all.contains("invalid BVH"), "{all}");
        assert!(all.contains("1 motion values are NaN or infinite"), "{all}");
        assert!(all.contains("frame time NaN"), "{all}");
        assert_eq!(r.joints[2].depth, 0);
        let _ = r.to_string();
        let empty = Bvh {
            joints: vec![],
            frame_time: 0.1,
            num_frames: 0,
            motion: vec![],
        };
        assert_eq!(report(&empty).rest_height, 0.0);
    }
}
