//! The BVH writer: [`Bvh`] in, text or file out.
//!
//! In: a [`Bvh`] (for [`write`] it must pass [`Bvh::validate`]). Out: BVH text that
//! [`super::parse`] reads back to the same joints, channels and frame count, with OFFSETs and
//! motion values rounded to 6 decimals (`{:.6}`, the precision Mixamo and most exporters
//! use) and the frame time written exactly (shortest round-trip form). Indentation is one tab
//! per depth; lines end with `\n`.
//!
//! [`write`] is atomic: it writes a temporary file next to the target, syncs it and renames
//! it over the target, so a crash never leaves a half-written BVH behind.

use std::fmt::Write as _;
use std::path::Path;

use super::{Bvh, BvhError};

/// Decimal places for OFFSET and motion values.
const DECIMALS: usize = 6;

/// Formats `bvh` as BVH text. Joints are written in their stored order, which is the file
/// order for any [`Bvh`] that passes [`Bvh::validate`]; for one that does not, the text
/// is still produced (never a panic) but may not read back the same.
pub fn to_string(bvh: &Bvh) -> String {
    let width = bvh.num_channels();
    let mut out = String::with_capacity(1024 + bvh.motion.len() * 11);
    out.push_str("HIERARCHY\n");
    // Joints whose block is open, innermost last.
    let mut open: Vec<usize> = Vec::new();
    for (i, joint) in bvh.joints.iter().enumerate() {
        while let Some(&top) = open.last() {
            if Some(top) == joint.parent {
                break;
            }
            open.pop();
            close_joint(&mut out, bvh, top, open.len());
        }
        let depth = open.len();
        let keyword = if depth == 0 { "ROOT" } else { "JOINT" };
        indent(&mut out, depth);
        let _ = writeln!(out, "{keyword} {}", joint.name);
        indent(&mut out, depth);
        out.push_str("{\n");
        indent(&mut out, depth + 1);
        out.push_str("OFFSET");
        push_values(&mut out, &joint.offset);
        out.push('\n');
        indent(&mut out, depth + 1);
        let _ = write!(out, "CHANNELS {}", joint.channels.len());
        for c in &joint.channels {
            let _ = write!(out, " {c}");
        }
        out.push('\n');
        open.push(i);
    }
    while let Some(top) = open.pop() {
        close_joint(&mut out, bvh, top, open.len());
    }
    let _ = writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {}",
        bvh.num_frames, bvh.frame_time
    );
    if width > 0 {
        for row in bvh.motion.chunks(width).take(bvh.num_frames) {
            let mut values = String::new();
            push_values(&mut values, row);
            // push_values puts a space before each value; drop the first.
            out.push_str(values.strip_prefix(' ').unwrap_or(&values));
            out.push('\n');
        }
    }
    out
}

/// Validates `bvh` and writes it to `path` atomically ([`dyad_fs::atomic::write_atomic`]:
/// temporary file in the same folder, sync, rename).
pub fn write(path: &Path, bvh: &Bvh) -> Result<(), BvhError> {
    bvh.validate().map_err(|e| e.in_file(path))?;
    if path.file_name().is_none() {
        return Err(BvhError::Invalid(format!(
            "cannot write to {}: the path does not name a file",
            path.display()
        )));
    }
    let text = to_string(bvh);
    dyad_fs::atomic::write_atomic(path, text.as_bytes()).map_err(|cause| BvhError::Io {
        action: "write",
        path: path.to_path_buf(),
        cause,
    })
}

fn close_joint(out: &mut String, bvh: &Bvh, joint: usize, depth: usize) {
    if let Some(site) = bvh.joints.get(joint).and_then(|j| j.end_site) {
        indent(out, depth + 1);
        out.push_str("End Site\n");
        indent(out, depth + 1);
        out.push_str("{\n");
        indent(out, depth + 2);
        out.push_str("OFFSET");
        push_values(out, &site);
        out.push('\n');
        indent(out, depth + 1);
        out.push_str("}\n");
    }
    indent(out, depth);
    out.push_str("}\n");
}

fn indent(out: &mut String, depth: usize) {
    out.extend(std::iter::repeat_n('\t', depth));
}

/// Appends ` v` for each value, rounded to [`DECIMALS`] places with trailing zeros dropped
/// (`0.500000` -> `0.5`, `-0.000000` -> `0`): the same values, files about half the size.
fn push_values(out: &mut String, values: &[f64]) {
    let mut buf = String::with_capacity(24);
    for v in values {
        buf.clear();
        let _ = write!(buf, "{v:.DECIMALS$}");
        let trimmed = if buf.contains('.') {
            buf.trim_end_matches('0').trim_end_matches('.')
        } else {
            buf.as_str()
        };
        out.push(' ');
        out.push_str(if trimmed == "-0" { "0" } else { trimmed });
    }
}

#[cfg(test)]
mod tests {
    use super::super::{BvhJoint, Channel, parse};
    use super::*;

    fn chain() -> Bvh {
        let joint = |name: &str, parent, end_site| BvhJoint {
            name: name.into(),
            parent,
            offset: [1.0, 2.5e-7, -3.0],
            channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
            end_site,
        };
        Bvh {
            joints: vec![
                joint("Hips", None, None),
                joint("LeftUpLeg", Some(0), Some([0.0, -1.0, 0.0])),
                joint("RightUpLeg", Some(0), None),
                joint("RightLeg", Some(2), Some([0.0, -2.0, 0.0])),
            ],
            frame_time: 1.0 / 120.0,
            num_frames: 1,
            motion: (0..12).map(|k| k as f64 * 0.1234567).collect(),
        }
    }

    #[test]
    fn layout_is_nested_with_end_sites_last() {
        let text = to_string(&chain());
        let expected_start = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 1 0 -3\n\t\
             CHANNELS 3 Zrotation Xrotation Yrotation\n\tJOINT LeftUpLeg\n\t{\n";
        assert!(text.starts_with(expected_start), "{text}");
        assert!(
            text.contains(
                "\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 -1 0\n\t\t}\n\t}\n\tJOINT RightUpLeg"
            )
        );
        assert!(
            text.contains("}\n}\nMOTION\nFrames: 1\nFrame Time: 0.008333333333333333\n0 0.123457")
        );
        assert!(text.ends_with("1.358024\n"));
    }

    #[test]
    fn text_reads_back_and_rewrites_identically() {
        let b = chain();
        let text = to_string(&b);
        let again = parse(&text).unwrap();
        assert_eq!(again.joints.len(), 4);
        assert_eq!(again.joints[3].parent, Some(2));
        assert_eq!(again.frame_time, b.frame_time);
        for (x, y) in again.motion.iter().zip(&b.motion) {
            assert!((x - y).abs() <= 5e-7);
        }
        assert_eq!(to_string(&again), text);
    }

    #[test]
    fn write_is_atomic_and_refuses_invalid_data() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bvh");
        write(&path, &chain()).unwrap();
        assert_eq!(super::super::read(&path).unwrap().joints.len(), 4);
        let mut bad = chain();
        bad.motion.pop();
        let err = write(&path, &bad).unwrap_err().to_string();
        assert!(
            err.contains("out.bvh") && err.contains("motion has 11 values"),
            "{err}"
        );
        // The earlier file is untouched and no temporary file is left behind.
        assert_eq!(super::super::read(&path).unwrap().motion.len(), 12);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("out.bvh")]);
        // Missing folders are created; a file in the way of one is an error naming the path.
        let nested = dir.path().join("new/dir/out.bvh");
        write(&nested, &chain()).unwrap();
        assert!(nested.is_file());
        let blocked = dir.path().join("out.bvh/x.bvh");
        let err = write(&blocked, &chain()).unwrap_err().to_string();
        assert!(err.contains("x.bvh"), "{err}");
    }
}
