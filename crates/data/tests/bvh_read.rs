//! The BVH reader accepts the variants found in the wild and rejects malformed files with
//! the right line number and a message saying what was expected.

mod common;

use common::{SAMPLE, SAMPLE_FRAMES_LINE, SAMPLE_LAST_FRAME_LINE};
use dyad_data::bvh::{self, Channel};

#[test]
fn sample_is_read_with_its_structure_and_values() {
    let b = bvh::parse(SAMPLE).unwrap();
    let names: Vec<_> = b.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "mixamorig:Hips",
            "mixamorig:Spine",
            "mixamorig:Head",
            "mixamorig:LeftUpLeg",
            "mixamorig:LeftLeg"
        ]
    );
    let parents: Vec<_> = b.joints.iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(1), Some(0), Some(3)]);
    assert_eq!(b.joints[0].channels.len(), 6);
    assert_eq!(b.joints[0].channels[3], Channel::Zrotation);
    assert_eq!(
        b.joints[1].channels,
        [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation]
    );
    assert!(b.joints[4].channels.is_empty());
    assert_eq!(b.joints[2].offset, [0.0, 25.0, 0.1]);
    assert_eq!(b.joints[2].end_site, Some([0.0, 18.0, 0.0]));
    assert_eq!(b.joints[1].end_site, None);
    assert_eq!((b.num_frames, b.num_channels()), (3, 15));
    assert_eq!(b.channel_offsets(), [0, 6, 9, 12, 15]);
    assert_eq!(b.frame(1)[2], -2.1);
    assert_eq!(&b.frame(2)[..2], &[-25.0, 1e-5]);
    assert_eq!(b.frame_time, 0.0333333);
    assert_eq!(b.joint_index("mixamorig:LeftUpLeg"), Some(3));
    b.validate().unwrap();
}

#[test]
fn crlf_spaces_bom_case_and_trailing_blank_lines_read_the_same() {
    let reference = bvh::parse(SAMPLE).unwrap();
    let crlf = SAMPLE.replace('\n', "\r\n");
    let spaced = SAMPLE.replace('\t', "   ").replace(' ', " \t ");
    let cased = SAMPLE
        .replace("End Site", "end site")
        .replace("Frame Time", "FRAME  time");
    let padded = format!("\u{feff}\n\n{SAMPLE}\n\n   \n\t\n");
    let header_swapped = SAMPLE.replace(
        "Frames: 3\nFrame Time: 0.0333333",
        "Frame Time :0.0333333\n\nFrames:3",
    );
    for (what, text) in [
        ("crlf", crlf),
        ("spaced", spaced),
        ("cased", cased),
        ("padded", padded),
        ("swapped", header_swapped),
    ] {
        let got = bvh::parse(&text).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(got, reference, "{what}");
    }
}

#[test]
fn zero_frames_is_a_rest_pose() {
    let rest =
        SAMPLE.split("Frames: 3").next().unwrap().to_string() + "Frames: 0\nFrame Time: 0.01\n";
    let b = bvh::parse(&rest).unwrap();
    assert_eq!((b.num_frames, b.motion.len()), (0, 0));
    b.validate().unwrap();
}

/// Applies `edit` to SAMPLE and returns the parse error's line and message.
fn error_of(edit: impl Fn(&str) -> String) -> (Option<usize>, String) {
    let text = edit(SAMPLE);
    assert_ne!(text, SAMPLE, "the edit must change the sample");
    let err = bvh::parse(&text).expect_err("malformed text must be rejected");
    (err.line(), err.to_string())
}

fn replace(from: &'static str, to: &'static str) -> impl Fn(&str) -> String {
    move |s: &str| s.replacen(from, to, 1)
}

#[test]
fn malformed_files_name_the_line_and_what_was_expected() {
    let last = SAMPLE_LAST_FRAME_LINE;
    let cut_last_frame = |s: &str| s.lines().take(last - 1).collect::<Vec<_>>().join("\n");
    let extra_frame = |s: &str| format!("{s}1 2 3 4 5 6 7 8 9 10 11 12 13 14 15\n");
    let cut_hierarchy = |s: &str| s.lines().take(13).collect::<Vec<_>>().join("\n");
    type Edit<'a> = Box<dyn Fn(&str) -> String + 'a>;
    let cases: Vec<(&str, Edit, usize, &str)> = vec![
        ("empty", Box::new(|_| String::new()), 1, "empty file"),
        (
            "not bvh",
            Box::new(|s| s.replacen("HIERARCHY", "ply", 1)),
            1,
            "expected 'HIERARCHY'",
        ),
        (
            "no root",
            Box::new(replace("ROOT mixamorig:Hips", "JOINT mixamorig:Hips")),
            2,
            "ROOT",
        ),
        (
            "truncated hierarchy",
            Box::new(cut_hierarchy),
            13,
            "file ends inside joint 'mixamorig:Head'",
        ),
        (
            "truncated motion",
            Box::new(cut_last_frame),
            last - 1,
            "after 2 of the 3 frames",
        ),
        (
            "too many frames",
            Box::new(extra_frame),
            last + 1,
            "more motion lines than the 3 frames",
        ),
        (
            "short line",
            Box::new(replace(" 8 9\n", " 8\n")),
            last - 2,
            "has 14 values, expected 15",
        ),
        (
            "long line",
            Box::new(replace(" 8 9\n", " 8 9 10\n")),
            last - 2,
            "has 16 values, expected 15",
        ),
        (
            "nan",
            Box::new(replace(" 20 30 ", " nan 30 ")),
            last - 2,
            "Yrotation of joint 'mixamorig:Hips'",
        ),
        (
            "inf offset",
            Box::new(replace("9 -6.5 0", "9 -inf 0")),
            22,
            "not a finite number",
        ),
        (
            "word in motion",
            Box::new(replace(" 5 6 ", " five 6 ")),
            last - 2,
            "expected a number, found 'five'",
        ),
        (
            "bad channel",
            Box::new(replace(
                "Xrotation Yrotation Zrotation",
                "Xrotation Yrotation Qrotation",
            )),
            13,
            "unknown channel 'Qrotation'",
        ),
        (
            "too few channel names",
            Box::new(replace(
                "CHANNELS 3 Zrotation Xrotation Yrotation\n\t\tJOINT",
                "CHANNELS 3 Zrotation Xrotation\n\t\tJOINT",
            )),
            10,
            "channel 3 of 3",
        ),
        (
            "too many channels",
            Box::new(replace("CHANNELS 6", "CHANNELS 7")),
            5,
            "at most 6 channels",
        ),
        (
            "repeated channel",
            Box::new(replace(
                "Zrotation Xrotation Yrotation",
                "Zrotation Xrotation Zrotation",
            )),
            9,
            "listed twice",
        ),
        (
            "channel count word",
            Box::new(replace("CHANNELS 0", "CHANNELS none")),
            27,
            "whole channel count",
        ),
        (
            "unknown token",
            Box::new(replace("\t\tOFFSET 0.0 10.25", "\t\tOFSET 0.0 10.25")),
            8,
            "unknown token 'OFSET'",
        ),
        (
            "missing offset",
            Box::new(replace("\t\t\tOFFSET 0 -42 0\n", "")),
            27,
            "has no OFFSET",
        ),
        (
            "missing close brace",
            Box::new(replace("\t\t}\n\t}\n}\nMOTION", "\t\t}\n\t}\nMOTION")),
            34,
            "a '}' is missing",
        ),
        (
            "extra close brace",
            Box::new(replace("}\nMOTION", "}\n}\nMOTION")),
            35,
            "expected 'MOTION'",
        ),
        (
            "missing open brace",
            Box::new(replace(
                "JOINT mixamorig:Spine\n\t{",
                "JOINT mixamorig:Spine\n",
            )),
            8,
            "expected '{' opening joint 'mixamorig:Spine'",
        ),
        (
            "name with a space",
            Box::new(replace("JOINT mixamorig:Spine", "JOINT mixamorig: Spine")),
            6,
            "joint names are one token without spaces",
        ),
        (
            "end without site",
            Box::new(replace("\t\t\tEnd Site", "\t\t\tEnd")),
            15,
            "expected 'End Site'",
        ),
        (
            "no motion",
            Box::new(|s| s.split("MOTION").next().unwrap().to_string()),
            34,
            "expected 'MOTION'",
        ),
        (
            "second root",
            Box::new(|s| s.replacen("MOTION", "ROOT Other\n{\n}\nMOTION", 1)),
            35,
            "second ROOT",
        ),
        (
            "frames word",
            Box::new(replace("Frames: 3", "Frames: three")),
            SAMPLE_FRAMES_LINE,
            "whole number",
        ),
        (
            "negative frames",
            Box::new(replace("Frames: 3", "Frames: -3")),
            SAMPLE_FRAMES_LINE,
            "whole number",
        ),
        (
            "zero frame time",
            Box::new(replace("Frame Time: 0.0333333", "Frame Time: 0")),
            SAMPLE_FRAMES_LINE + 1,
            "must be > 0",
        ),
        (
            "nan frame time",
            Box::new(replace("Frame Time: 0.0333333", "Frame Time: NaN")),
            SAMPLE_FRAMES_LINE + 1,
            "not a finite number",
        ),
        (
            "missing frame time",
            Box::new(replace("Frame Time: 0.0333333\n", "")),
            SAMPLE_FRAMES_LINE + 1,
            "expected 'Frames: <count>' and 'Frame Time: <seconds>'",
        ),
        (
            "repeated header",
            Box::new(replace("Frame Time: 0.0333333", "Frames: 3")),
            SAMPLE_FRAMES_LINE + 1,
            "a second 'Frames:'",
        ),
        (
            "text after motion",
            Box::new(replace("MOTION", "MOTION 3")),
            35,
            "after MOTION",
        ),
    ];
    let mut wrong = Vec::new();
    for (what, edit, line, needle) in cases {
        let (got_line, message) = error_of(edit);
        let prefix_ok = message.starts_with(&format!("line {line}: "));
        if got_line != Some(line) || !prefix_ok || !message.contains(needle) {
            wrong.push(format!(
                "{what}: expected line {line} and {needle:?}, got {message:?}"
            ));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn no_channels_means_no_motion_lines() {
    let text =
        "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n\n";
    let b = bvh::parse(text).unwrap();
    assert_eq!((b.num_frames, b.num_channels(), b.motion.len()), (2, 0, 0));
    let err = bvh::parse(&format!("{text}1\n")).unwrap_err();
    assert_eq!(err.line(), Some(11));
    assert!(err.to_string().contains("no channels"), "{err}");
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let depth = 200_000;
    let text = format!(
        "HIERARCHY\nROOT r\n{{\nOFFSET 0 0 0\n{}",
        "JOINT j\n{\nOFFSET 0 0 0\n".repeat(depth)
    );
    let err = bvh::parse(&text).unwrap_err();
    assert!(
        err.to_string().contains("file ends inside joint 'j'"),
        "{err}"
    );
}

#[test]
fn huge_frame_count_is_an_error_not_an_allocation() {
    let text = SAMPLE.replace("Frames: 3", &format!("Frames: {}", usize::MAX / 2));
    let err = bvh::parse(&text).unwrap_err();
    assert_eq!(err.line(), Some(SAMPLE_FRAMES_LINE));
    assert!(
        err.to_string().contains("more values than fit in memory"),
        "{err}"
    );
    let text = SAMPLE.replace("Frames: 3", "Frames: 1000000000");
    assert!(
        bvh::parse(&text)
            .unwrap_err()
            .to_string()
            .contains("after 3 of the 1000000000 frames")
    );
}

#[test]
fn file_errors_name_the_path_and_the_line_of_bad_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.bvh");
    let mut bytes = SAMPLE.as_bytes().to_vec();
    let at = SAMPLE.find("mixamorig:Head").unwrap();
    bytes[at] = 0xff;
    std::fs::write(&path, &bytes).unwrap();
    let err = bvh::read(&path).unwrap_err();
    assert_eq!(err.line(), Some(10));
    let msg = err.to_string();
    assert!(
        msg.contains("broken.bvh") && msg.contains("invalid UTF-8"),
        "{msg}"
    );

    std::fs::write(&path, SAMPLE.replace("Frames: 3", "Frames: 4")).unwrap();
    let msg = bvh::read(&path).unwrap_err().to_string();
    assert!(msg.starts_with(&path.display().to_string()), "{msg}");
    assert!(
        msg.contains(&format!(
            "line {SAMPLE_LAST_FRAME_LINE}: the file ends after 3 of the 4"
        )),
        "{msg}"
    );

    let missing = dir.path().join("missing.bvh");
    let err = bvh::read(&missing).unwrap_err();
    assert_eq!(err.line(), None);
    assert!(err.to_string().starts_with("cannot read ") && err.to_string().contains("missing.bvh"));
}
