//! BVH fixtures shared by the `bvh_*` integration tests, generated in code.
#![allow(dead_code)] // each test file uses a different part

/// A small rig exercising what the reader must handle: a 6-channel root in BEAT order,
/// ZXY and XYZ joints, a 0-channel joint, End Sites, `:` in names, tabs, exponents.
/// 4 joints with channels (6 + 3 + 3 + 3 = 15 columns) plus one without, 3 frames.
pub const SAMPLE: &str = "HIERARCHY
ROOT mixamorig:Hips
{
\tOFFSET 0.0 95.5 0.0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT mixamorig:Spine
\t{
\t\tOFFSET 0.0 10.25 -1.5
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT mixamorig:Head
\t\t{
\t\t\tOFFSET 0 2.5e+01 1E-1
\t\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 18 0
\t\t\t}
\t\t}
\t}
\tJOINT mixamorig:LeftUpLeg
\t{
\t\tOFFSET 9 -6.5 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT mixamorig:LeftLeg
\t\t{
\t\t\tOFFSET 0 -42 0
\t\t\tCHANNELS 0
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 -40 0
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.0333333
1.5 95.5 -2 10 20 30 1 2 3 4 5 6 7 8 9
1.6 95.4 -2.1 11 21 31 1.1 2.1 3.1 4.1 5.1 6.1 7.1 8.1 9.1
-2.5E+01 1e-5 0 -10 -20 -30 -1 -2 -3 -4 -5 -6 -7 -8 -9
";

/// Line numbers in [`SAMPLE`] the tests point at.
pub const SAMPLE_FRAMES_LINE: usize = 36;
pub const SAMPLE_LAST_FRAME_LINE: usize = 40;

/// The reference Mixamo Y-Bot T-pose, if the shared data is present.
pub fn mixamo_reference() -> Option<std::path::PathBuf> {
    let path = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/mixamo_ybot_tpose.bvh"
    ));
    if path.exists() {
        Some(path.to_path_buf())
    } else {
        eprintln!(
            "note: {} is absent; skipping the reference-file check",
            path.display()
        );
        None
    }
}

/// Test audio signals (see the module docs).
pub mod signals;
