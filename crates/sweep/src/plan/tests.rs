//! Tests of the launch plan and the dry run.

use super::*;
use crate::shell::quote;
use crate::spec::test_sweep as sweep;

#[test]
fn interrupted_runs_are_retried_and_changed_runs_redone() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let sweep = sweep(tmp.path(), &["a", "b", "c", "d", "e"]);
    let mut previous = Manifest::new(&sweep);
    previous.runs[0].status = RunStatus::Running;
    previous.runs[1].status = RunStatus::Done;
    previous.runs[1].overrides = vec!["x.name=\"old\"".into()];
    previous.runs[2].status = RunStatus::Failed(Some(1));
    previous.runs[3].status = RunStatus::Done;
    previous.runs[4].status = RunStatus::Pending;
    let (manifest, actions) = plan(&sweep, Some(&previous), &RunOptions::default()).expect("plan");
    assert_eq!(
        actions,
        [
            Ok(Launch::Retry),
            Ok(Launch::Redo),
            Ok(Launch::Retry),
            Err(SkipReason::Done),
            Ok(Launch::New)
        ]
    );
    let shown: Vec<String> = manifest.runs.iter().map(|e| e.status.to_string()).collect();
    assert_eq!(shown, ["failed", "pending", "failed(1)", "done", "pending"]);
    assert!(
        manifest.runs[0]
            .note
            .as_deref()
            .is_some_and(|n| n.contains("interrupted"))
    );
    assert!(
        manifest.runs[1]
            .note
            .as_deref()
            .is_some_and(|n| n.contains("changed"))
    );
}

#[test]
fn dry_run_shows_commands_and_writes_nothing() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let sweep = sweep(tmp.path(), &["a", "b"]);
    let build = |run: &SweepRun, _: Launch| {
        let mut cmd = Command::new("dyad");
        cmd.arg("train")
            .arg(&run.config)
            .arg("--set")
            .args(&run.overrides);
        cmd
    };
    let lines = dry_run(&sweep, &RunOptions::default(), build).expect("plans");
    let config = tmp.path().join("base.toml").display().to_string();
    assert_eq!(
        lines[0],
        format!("dyad train {} --set 'x.name=\"a\"'", quote(&config))
    );
    assert!(!sweep.dir.exists(), "a dry run must not write");
    let mut done = Manifest::new(&sweep);
    done.runs[1].status = RunStatus::Done;
    done.write(&sweep.dir).expect("write");
    let lines = dry_run(&sweep, &RunOptions::default(), build).expect("plans");
    assert_eq!(lines[1], "# b: skipped (done; --overwrite runs it again)");
}

#[test]
fn runs_left_out_by_only_keep_their_state_and_force_redoes_done_runs() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let sweep = sweep(tmp.path(), &["a", "b", "c", "d"]);
    let mut previous = Manifest::new(&sweep);
    previous.runs[0].status = RunStatus::Done;
    previous.runs[1].status = RunStatus::Running;
    previous.runs[3].status = RunStatus::Done;
    let opts = RunOptions {
        only: vec!["d".into()],
        force: true,
        ..RunOptions::default()
    };
    let (manifest, actions) = plan(&sweep, Some(&previous), &opts).expect("plan");
    let skip = Err(SkipReason::NotSelected);
    assert_eq!(actions, [skip, skip, skip, Ok(Launch::Redo)]);
    let shown: Vec<String> = manifest.runs.iter().map(|e| e.status.to_string()).collect();
    assert_eq!(shown, ["done", "failed", "pending", "done"]);
    // A run the previous launch never knew is `skipped` when left out.
    let (manifest, _) = plan(&sweep, None, &opts).expect("plan");
    assert_eq!(manifest.runs[0].status, RunStatus::Skipped);
}
