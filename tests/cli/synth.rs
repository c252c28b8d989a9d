//! `dyad synth` end to end: writes both layouts and the sidecar, and bad arguments give one
//! clear line naming the key and a non-zero exit.

use crate::common::dyad;

#[test]
fn synth_writes_both_layouts_and_rejects_bad_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("set");
    let run = dyad()
        .args([
            "synth",
            "-o",
            out.to_str().unwrap(),
            "--pairs",
            "1",
            "--seconds",
            "16",
            "--beat-clips",
            "1",
            "--beat-seconds",
            "2",
            "--seed",
            "5",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("interact 20240101_s001") && stderr.contains("beat 1_wayne_0_1_1"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_dir(out.join("interact/bvhs"))
            .unwrap()
            .count(),
        2
    );
    assert_eq!(
        std::fs::read_dir(out.join("interact/wav")).unwrap().count(),
        2
    );
    assert!(
        out.join("beat/1/1_wayne_0_1_1.bvh").is_file()
            && out.join("beat/1/1_wayne_0_1_1.wav").is_file()
    );
    assert!(
        out.join("truth/1_wayne_0_1_1.bvh").is_file() && out.join("synth_truth.json").is_file()
    );

    let bad = dyad()
        .args(["synth", "-o", out.to_str().unwrap(), "--seconds", "3"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        stderr.contains("seconds") && stderr.contains("16") && stderr.lines().count() == 1,
        "{stderr}"
    );

    std::fs::write(dir.path().join("cfg.toml"), "pairz = 2\n").unwrap();
    let cfg = dyad()
        .args([
            "synth",
            "-o",
            out.to_str().unwrap(),
            "--config",
            dir.path().join("cfg.toml").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&cfg.stderr);
    assert!(
        !cfg.status.success() && stderr.contains("pairz"),
        "{stderr}"
    );
}
