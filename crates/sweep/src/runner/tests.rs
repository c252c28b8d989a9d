//! Tests of the local runner with fake commands (`sh -c ...`) in temp dirs.

use std::sync::Mutex;

use super::*;
use crate::manifest::MANIFEST_JSON;
use crate::spec::test_sweep as sweep;

/// A command builder that records each `(run, launch)` in `launches` and runs `script`.
fn recording<'a>(
    launches: &'a Mutex<Vec<(String, Launch)>>,
    script: &'a str,
) -> impl Fn(&SweepRun, Launch) -> Command + Copy + 'a {
    move |run, launch| {
        launches
            .lock()
            .expect("not poisoned")
            .push((run.name.clone(), launch));
        sh(script, &[])
    }
}

fn sh(script: &str, args: &[&str]) -> Command {
    let mut cmd = Command::new("sh");
    cmd.arg("-c").arg(script).arg("sh").args(args);
    cmd
}

fn statuses(sweep: &Sweep) -> Vec<RunStatus> {
    let manifest = Manifest::read(&sweep.dir)
        .expect("readable")
        .expect("written");
    manifest.runs.iter().map(|e| e.status).collect()
}

/// Waits (up to 30 s) for the partner's marker: only finishes when both run at once.
const HANDSHAKE: &str = r#"touch "$1.started"; i=0
while [ ! -e "$2.started" ]; do
  i=$((i+1)); if [ $i -gt 600 ]; then echo "partner never started" >&2; exit 9; fi; sleep 0.05
done
echo "hello from $1""#;

#[test]
fn two_workers_run_everything_record_failures_and_a_relaunch_retries_only_those() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let sweep = sweep(tmp.path(), &["a", "b", "bad", "c"]);
    let marks = |name: &str| tmp.path().join(name).display().to_string();
    let launches = Mutex::new(Vec::new());
    let build = |run: &SweepRun, launch: Launch| {
        launches
            .lock()
            .expect("not poisoned")
            .push((run.name.clone(), launch));
        match run.name.as_str() {
            // `a` and `b` wait for each other: this passes only with two at once.
            "a" => sh(HANDSHAKE, &[&marks("a"), &marks("b")]),
            "b" => sh(HANDSHAKE, &[&marks("b"), &marks("a")]),
            "bad" => sh("echo failing >&2; exit 3", &[]),
            _ => sh("echo hello", &[]),
        }
    };
    let mut lines = Vec::new();
    let opts = RunOptions {
        jobs: 2,
        ..RunOptions::default()
    };
    let outcome = run(&sweep, &opts, build, |p| lines.push(p.to_string())).expect("sweep runs");
    assert_eq!(outcome.done, 3);
    assert_eq!(outcome.skipped, 0);
    assert_eq!(outcome.failures.len(), 1, "{:?}", outcome.failures);
    let failure = &outcome.failures[0];
    assert_eq!(
        (failure.name.as_str(), failure.status),
        ("bad", RunStatus::Failed(Some(3)))
    );
    assert_eq!(
        statuses(&sweep),
        [
            RunStatus::Done,
            RunStatus::Done,
            RunStatus::Failed(Some(3)),
            RunStatus::Done
        ]
    );
    let all_new = ["a", "b", "bad", "c"].map(|n| (n.to_owned(), Launch::New));
    assert_eq!(*launches.lock().expect("not poisoned"), all_new);

    let log_a = std::fs::read_to_string(sweep.dir.join("logs/a.log")).expect("log of a");
    assert!(
        log_a.starts_with("==== dyad sweep `abl`: run `a` (New)"),
        "{log_a}"
    );
    assert!(log_a.contains("hello from"), "{log_a}");
    let log_bad = std::fs::read_to_string(&failure.log).expect("log of bad");
    assert!(log_bad.contains("failing"), "{log_bad}");
    assert_eq!(
        lines.iter().filter(|l| l.contains(": started")).count(),
        4,
        "{lines:?}"
    );
    assert_eq!(
        lines.iter().filter(|l| l.contains("done in")).count(),
        3,
        "{lines:?}"
    );
    assert!(
        lines
            .iter()
            .any(|l| l.contains("bad: failed(3) after") && l.contains("bad.log"))
    );
    assert!(
        lines.last().expect("has lines").starts_with("[4/4] "),
        "{lines:?}"
    );

    // Re-launch: done runs are skipped, the failed one is retried (and now succeeds).
    launches.lock().expect("not poisoned").clear();
    let build = recording(&launches, "echo second try");
    let outcome = run(&sweep, &opts, build, |_| {}).expect("sweep runs");
    assert_eq!(
        (outcome.done, outcome.skipped, outcome.failures.len()),
        (1, 3, 0)
    );
    assert_eq!(
        *launches.lock().expect("not poisoned"),
        [("bad".to_owned(), Launch::Retry)]
    );
    assert_eq!(statuses(&sweep), [RunStatus::Done; 4]);
    let log_bad = std::fs::read_to_string(sweep.dir.join("logs/bad.log")).expect("log");
    assert_eq!(
        log_bad.matches("==== dyad sweep").count(),
        2,
        "appended: {log_bad}"
    );
    assert!(
        log_bad.contains("failing") && log_bad.contains("second try"),
        "{log_bad}"
    );

    // Everything done: nothing runs; forced: everything runs again as a redo.
    launches.lock().expect("not poisoned").clear();
    let build = recording(&launches, "true");
    let outcome = run(&sweep, &opts, build, |_| {}).expect("sweep runs");
    assert_eq!((outcome.done, outcome.skipped), (0, 4));
    assert!(launches.lock().expect("not poisoned").is_empty());
    let forced = RunOptions {
        force: true,
        jobs: 1,
        ..RunOptions::default()
    };
    let outcome = run(&sweep, &forced, build, |_| {}).expect("sweep runs");
    assert_eq!(outcome.done, 4);
    let redo = ["a", "b", "bad", "c"].map(|n| (n.to_owned(), Launch::Redo));
    assert_eq!(*launches.lock().expect("not poisoned"), redo);
}

#[test]
fn only_runs_the_named_runs_and_refuses_unknown_names() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let sweep = sweep(tmp.path(), &["a", "b", "c"]);
    let opts = RunOptions {
        only: vec!["b".into()],
        ..RunOptions::default()
    };
    let mut ran = Vec::new();
    let outcome = run(
        &sweep,
        &opts,
        |r, _| {
            ran.push(r.name.clone());
            sh("true", &[])
        },
        |_| {},
    )
    .expect("runs");
    assert_eq!(
        (ran.as_slice(), outcome.skipped),
        (["b".to_owned()].as_slice(), 2)
    );
    assert_eq!(
        statuses(&sweep),
        [RunStatus::Skipped, RunStatus::Done, RunStatus::Skipped]
    );
    let bad = RunOptions {
        only: vec!["nope".into()],
        ..RunOptions::default()
    };
    let err = run(&sweep, &bad, |_, _| sh("true", &[]), |_| {})
        .expect_err("unknown")
        .to_string();
    assert!(
        err.contains("no run `nope`") && err.contains("a, b, c"),
        "{err}"
    );
    let zero = RunOptions {
        jobs: 0,
        ..RunOptions::default()
    };
    let err = run(&sweep, &zero, |_, _| sh("true", &[]), |_| {}).expect_err("zero jobs");
    assert!(err.to_string().contains("--jobs"), "{err}");
}

#[test]
fn runs_that_cannot_start_or_are_killed_fail_with_a_note() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let sweep = sweep(tmp.path(), &["missing", "killed"]);
    let build = |run: &SweepRun, _: Launch| match run.name.as_str() {
        "missing" => Command::new(tmp.path().join("no-such-program")),
        _ => sh("kill -9 $$", &[]),
    };
    let outcome = run(&sweep, &RunOptions::default(), build, |_| {}).expect("runs");
    let notes: Vec<(RunStatus, String)> = outcome
        .failures
        .iter()
        .map(|f| (f.status, f.note.clone().unwrap_or_default()))
        .collect();
    assert_eq!(notes.len(), 2);
    assert_eq!(notes[0].0, RunStatus::Failed(None));
    assert!(notes[0].1.contains("could not start"), "{notes:?}");
    assert_eq!(notes[1].0, RunStatus::Failed(None));
    #[cfg(unix)]
    assert!(notes[1].1.contains("signal 9"), "{notes:?}");
}

#[test]
fn after_a_manifest_write_error_no_new_run_starts() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let sweep = sweep(tmp.path(), &["breaker", "never"]);
    let manifest = sweep.dir.join(MANIFEST_JSON);
    let build = |run: &SweepRun, _: Launch| match run.name.as_str() {
        // Once the sweep has written `running` for it, replaces manifest.json by a non-empty
        // folder, so that the next write (renaming onto it) fails.
        "breaker" => sh(BREAKER, &[&manifest.display().to_string()]),
        _ => sh(
            r#"touch "$1""#,
            &[&tmp.path().join("never-ran").display().to_string()],
        ),
    };
    let err = run(&sweep, &RunOptions::default(), build, |_| {}).expect_err("write fails");
    assert!(err.to_string().contains("manifest.json"), "{err}");
    assert!(
        !tmp.path().join("never-ran").exists(),
        "no run may start after the error"
    );
}

const BREAKER: &str = r#"i=0
until grep -q '"running"' "$1"; do
  i=$((i+1)); if [ $i -gt 600 ]; then exit 9; fi; sleep 0.05
done
rm -f "$1" && mkdir -p "$1/x""#;
