//! `dyad inspect` on a small generated BVH prints the summary; on a malformed file it exits
//! non-zero with one error line naming the file and the line.

use crate::common::dyad;

const GOOD: &str = "HIERARCHY\r\nROOT mixamorig:Hips\r\n{\r\n\tOFFSET 0 90 0\r\n\
    \tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\r\n\
    \tJOINT mixamorig:Spine\r\n\t{\r\n\t\tOFFSET 0 60 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\
    \t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 20 0\r\n\t\t}\r\n\t}\r\n\
    \tJOINT mixamorig:Spine\r\n\t{\r\n\t\tOFFSET 10 -85 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\t}\r\n}\r\n\
    MOTION\r\nFrames: 4\r\nFrame Time: 0.008333333\r\n\
    0 90 0 0 0 0 0 0 0 0 0 0\r\n1 90 0 0 0 0 0 0 0 0 0 0\r\n2 90 0 0 0 0 0 0 0 0 0 0\r\n3 90 0 0 0 0 1e-1 0 0 0 0 0\r\n";

fn inspect(text: &str, name: &str) -> (bool, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    let out = dyad().arg("inspect").arg(&path).output().unwrap();
    let stdout = String::from_utf8(out.stdout).unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    (out.status.success(), stdout, stderr)
}

#[test]
fn inspect_prints_layout_timing_height_and_problems() {
    let (ok, stdout, stderr) = inspect(GOOD, "walk.bvh");
    assert!(ok, "stderr: {stderr}");
    for needle in [
        "joints: 3\n",
        "  mixamorig:Hips [Xposition Yposition Zposition Zrotation Yrotation Xrotation]\n",
        "    mixamorig:Spine [Zrotation Xrotation Yrotation] + End Site\n",
        "frames: 4\n",
        "fps: 120.000",
        "duration: 0.033 s",
        "  2 joints: Zrotation Xrotation Yrotation",
        "rest height: 145.0000 (file units; looks like centimetres: 1.450 m)",
        "problems (1):\n  - duplicate joint names: mixamorig:Spine (x2)",
    ] {
        assert!(stdout.contains(needle), "{needle:?} not in\n{stdout}");
    }
}

#[test]
fn inspect_of_a_malformed_file_fails_with_file_and_line() {
    let truncated = GOOD.replace(
        "3 90 0 0 0 0 1e-1 0 0 0 0 0\r\n",
        "3 90 0 0 0 0 1e-1 0 0 0 0\r\n",
    );
    let (ok, stdout, stderr) = inspect(&truncated, "short.bvh");
    assert!(!ok, "a malformed file must fail; stdout: {stdout}");
    assert!(stdout.is_empty(), "{stdout}");
    let line = stderr.trim_end();
    assert!(!line.contains('\n'), "one error line expected: {stderr}");
    assert!(line.starts_with("error: "), "{stderr}");
    assert!(
        line.contains("short.bvh")
            && line.contains("line 27:")
            && line.contains("has 11 values, expected 12"),
        "{stderr}"
    );
}

#[test]
fn inspect_of_a_missing_file_fails() {
    let out = dyad()
        .args(["inspect", "/nonexistent/none.bvh"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("cannot read /nonexistent/none.bvh"),
        "{stderr}"
    );
}
