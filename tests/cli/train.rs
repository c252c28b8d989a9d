//! `dyad train` and `dyad sweep` end to end: a config typo is one line naming the key; a
//! process killed at random moments while it writes checkpoints never leaves a checkpoint
//! that `--resume` would pick but cannot load, and `--resume` then finishes the run; a sweep
//! dry run lists its runs.

use std::process::Stdio;
use std::time::Duration;

use crate::common::fixtures::{default_set, tiny_args};
use crate::common::{dyad, repo};

#[test]
fn config_typos_and_bad_values_are_one_line_naming_the_key() {
    for (set, key) in [
        ("train.lrr=1", "train.lrr"),
        ("train.lr=fast", "train.lr"),
        (
            "train.partner_mask_probability=2",
            "train.partner_mask_probability",
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dyad()
            .args(["train", "--config"])
            .arg(repo().join("experiments/tiny.toml"))
            .args(["--set", set, "-o"])
            .arg(dir.path().join("r"))
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("error: ") && last.contains(key),
            "{set}: {err}"
        );
        assert_eq!(
            err.lines().filter(|l| l.starts_with("error")).count(),
            1,
            "{err}"
        );
    }
}

#[test]
fn killing_during_checkpoint_writes_never_leaves_a_bad_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    let run = dir.path().join("run");
    // A checkpoint every step: the process spends much of its time writing them.
    let mut args = tiny_args(&cache, &run);
    args.extend(
        [
            "--set",
            "train.checkpoint_every=1",
            "--set",
            "train.max_steps=40",
            "--set",
            "train.validate_every=1000",
            "--set",
            "train.keep_checkpoints=2",
        ]
        .map(String::from),
    );
    let first = dyad().args(&args).stderr(Stdio::null()).spawn().unwrap();
    let mut child = first;
    for (i, delay_ms) in [1500u64, 330, 470, 610, 290, 730].into_iter().enumerate() {
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().unwrap();
        child.wait().unwrap();
        // Whatever --resume would pick must load: `dyad train --resume` below proves it, and
        // no folder without a marker may be named like a checkpoint.
        for e in std::fs::read_dir(run.join("checkpoints"))
            .into_iter()
            .flatten()
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("step-") {
                assert!(
                    e.path().join("COMPLETE").is_file(),
                    "kill {i}: {name} has no marker"
                );
            }
        }
        let mut resume = args.clone();
        resume.push("--auto-resume".into());
        child = dyad().args(&resume).stderr(Stdio::null()).spawn().unwrap();
    }
    let status = child.wait().unwrap();
    assert!(status.success(), "the last resume finishes the run");
    let state: serde_json::Value = serde_json::from_slice(
        &std::fs::read(run.join("checkpoints/step-00000040/state.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(state["step"], 40);
}

#[test]
fn sweep_dry_run_lists_the_ablation_runs() {
    let out = dyad()
        .current_dir(repo())
        .args([
            "sweep",
            "experiments/sweeps/ablation.toml",
            "--dry-run",
            "-o",
        ])
        .arg(tempfile::tempdir().unwrap().path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for name in [
        "full",
        "wo_ref_mot",
        "wo_traj",
        "wo_sct",
        "wo_partner_speech",
        "wo_alt_norm",
        "no_beat",
    ] {
        assert!(text.contains(name), "{name} missing from:\n{text}");
    }
    assert!(text.contains("model.partner_motion=false"));
}

#[test]
fn a_sweep_runs_its_grid_in_parallel_and_a_relaunch_skips_what_is_done() {
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    let p = format!("{:?}", cache.display().to_string());
    let sweep = dir.path().join("sweep.toml");
    let base = repo().join("experiments/tiny.toml");
    std::fs::write(
        &sweep,
        format!(
            "name = \"grid\"\nbase = {:?}\nout = {:?}\nset = [{:?}, {:?}, \"train.max_steps=3\", \"train.validate_every=3\"]\n\n[grid]\n\"train.lr\" = [1e-3, 2e-3]\n",
            base.display().to_string(),
            dir.path().join("out").display().to_string(),
            format!("data.sources.0.path={p}"),
            format!("data.sources.1.path={p}"),
        ),
    )
    .unwrap();
    let out = dyad()
        .arg("sweep")
        .arg(&sweep)
        .args(["--jobs", "2"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/grid/manifest.json")).unwrap())
            .unwrap();
    let text = manifest.to_string();
    assert_eq!(text.matches("\"done\"").count(), 2, "{text}");
    for run in ["lr1e-3", "lr2e-3"] {
        let state = dir
            .path()
            .join("out/grid")
            .join(run)
            .join("checkpoints/step-00000003/COMPLETE");
        assert!(state.is_file(), "{run}: {}", state.display());
    }
    let again = dyad().arg("sweep").arg(&sweep).output().unwrap();
    assert!(again.status.success());
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("0 done, 2 skipped"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
}
