//! `dyad retarget` end to end: a BEAT-style 120 fps clip in cm becomes a 30 fps BVH on the
//! 65-joint rig; unknown skeletons get an error naming their joints and how to write a map;
//! a user map in TOML is honoured.

use dyad_data::bvh;
use dyad_data::motion::Motion;
use dyad_data::rotation::{Euler, EulerOrder, Vec3};
use dyad_synth::rigs;
use std::path::Path;

use crate::common::dyad_output;

/// A 1 s, 120 fps BEAT-style clip: every joint sways on its own sinusoid.
fn beat_clip(path: &Path) -> Motion {
    let rig = rigs::beat_like().scaled(0.01);
    let fps = 120.0;
    let mut rots = Vec::new();
    let mut roots = Vec::new();
    for f in 0..121 {
        let t = f as f64 / fps;
        for j in 0..rig.len() {
            let a = 20.0 * (t * (1.0 + j as f64 * 0.07) * 6.0).sin();
            rots.push(Euler::from_degrees(EulerOrder::ZYX, [a, 0.5 * a, -0.3 * a]).to_quat());
        }
        roots.push(Vec3::new(0.3 * t, rig.offset(0).y, 0.0));
    }
    let clip = Motion::new(rig, fps, rots, roots).unwrap();
    bvh::write(path, &clip.to_bvh(EulerOrder::ZYX, 100.0)).unwrap();
    clip
}

#[test]
fn retargets_a_beat_style_clip_to_30_fps_on_the_rig() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("beat.bvh"), dir.path().join("out.bvh"));
    beat_clip(&src);
    let res = dyad_output(&[
        "retarget",
        src.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.success(), "{stderr}");
    assert!(
        stderr.contains("map: beat") && stderr.contains("units: cm"),
        "{stderr}"
    );
    let back = bvh::read(&out).unwrap();
    assert_eq!(back.joints.len(), 65);
    assert_eq!(back.num_frames, 31);
    assert!((back.fps() - 30.0).abs() < 1e-3);
    assert_eq!(back.joints[0].name, "Hips");
    assert_eq!(back.joints[64].name, "LeftToe_End");

    // The same command again refuses to replace the file (docs/cli.md rule 4), and replaces
    // it with --overwrite.
    std::fs::write(&out, "earlier").unwrap();
    let args = [
        "retarget",
        src.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    let again = dyad_output(&args);
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(
        !again.status.success() && stderr.contains("--overwrite"),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "earlier");
    let replaced = dyad_output(&[&args[..], &["--overwrite"]].concat());
    assert!(replaced.status.success());
    assert_eq!(bvh::read(&out).unwrap().joints.len(), 65);
}

#[test]
fn unknown_skeleton_without_a_map_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("odd.bvh");
    std::fs::write(
        &src,
        "HIERARCHY\nROOT pelvis\n{\n OFFSET 0 100 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n \
         JOINT thigh_l\n {\n  OFFSET 10 -5 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  JOINT calf_l\n  {\n   OFFSET 0 -90 0\n   \
         CHANNELS 3 Zrotation Xrotation Yrotation\n   End Site\n   {\n    OFFSET 0 -5 0\n   }\n  }\n }\n}\nMOTION\nFrames: 1\n\
         Frame Time: 0.0333333\n0 100 0 0 0 0 0 0 0 0 0 0\n",
    )
    .unwrap();
    // A partial rig: its height fits no unit, so the unit is asked for.
    let res = dyad_output(&[
        "retarget",
        src.to_str().unwrap(),
        "-o",
        dir.path().join("o.bvh").to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        !res.status.success() && stderr.contains("--scale"),
        "{stderr}"
    );
    let res = dyad_output(&[
        "retarget",
        src.to_str().unwrap(),
        "-o",
        dir.path().join("o.bvh").to_str().unwrap(),
        "--scale",
        "0.01",
    ]);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success());
    assert!(
        stderr.contains("pelvis") && stderr.contains("thigh_l") && stderr.contains("--map"),
        "{stderr}"
    );
    assert!(!dir.path().join("o.bvh").exists());

    // With a map it goes through; the other rig joints stay at rest.
    let map = dir.path().join("map.toml");
    std::fs::write(&map, "name = \"odd\"\n[joints]\nHips = \"pelvis\"\nLeftUpLeg = \"thigh_l\"\nLeftLeg = \"calf_l\"\n").unwrap();
    let out = dir.path().join("o.bvh");
    let res = dyad_output(&[
        "retarget",
        src.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--map",
        map.to_str().unwrap(),
        "--scale",
        "0.01",
    ]);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.success(), "{stderr}");
    assert!(
        stderr.contains("kept at rest") && stderr.contains("map: odd"),
        "{stderr}"
    );
    assert_eq!(bvh::read(&out).unwrap().joints.len(), 65);
}

#[test]
fn bad_map_file_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("beat.bvh");
    beat_clip(&src);
    let map = dir.path().join("map.toml");
    std::fs::write(&map, "[joints]\nHipz = \"Hips\"\n").unwrap();
    let res = dyad_output(&[
        "retarget",
        src.to_str().unwrap(),
        "-o",
        dir.path().join("o.bvh").to_str().unwrap(),
        "--map",
        map.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success());
    assert!(stderr.contains("Hipz"), "{stderr}");
}
