//! One writer per folder, full disks, read-only folders and torn logs, end to end:
//! - a second `dyad train` on a run folder, `dyad sweep` on a sweep folder, or `dyad prepare`
//!   on a cache folder is refused with a message naming the first process; once that process
//!   is killed (SIGKILL) the folder's run resumes (or the prepare re-runs) at once;
//! - a checkpoint write that fails (an injected ENOSPC / EROFS in the write path) stops the
//!   run with one error line naming the checkpoint that stays loadable, and leaves no
//!   half-written checkpoint; the run then resumes;
//! - a log append that fails (`log.jsonl` or TensorBoard, injected ENOSPC / EROFS) stops the
//!   run with one error line naming the checkpoint that loads; the resume drops the torn
//!   line it left and finishes;
//! - a torn last line of `log.jsonl` is dropped with a warning on resume;
//! - an unknown `DYAD_MATMUL` is one error line before any work.

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use crate::common::fixtures::{default_set, synth, tiny_args};
use crate::common::kill::{check_cache, check_checkpoints};
use crate::common::{dyad, repo, run_ok};

/// Waits until `path` exists and is not empty (a lock file with its holder written).
fn wait_for(path: &Path, child: &mut Child) {
    let t = Instant::now();
    while std::fs::metadata(path).map_or(true, |m| m.len() == 0) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the first process ended before {} appeared",
            path.display()
        );
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn error_lines(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.starts_with("error")).collect()
}

#[test]
fn a_second_train_on_a_run_folder_is_refused_and_a_killed_holder_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    let run = dir.path().join("run");
    let mut args = tiny_args(&cache, &run);
    args.extend(
        [
            "--set",
            "train.max_steps=100000",
            "--set",
            "train.checkpoint_every=1",
            "--set",
            "train.validate_every=100000",
        ]
        .map(String::from),
    );
    let mut first = dyad()
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&run.join("checkpoints/step-00000001/COMPLETE"), &mut first);
    let mut again = args.clone();
    again.push("--auto-resume".into());
    let out = dyad().args(&again).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    let lines = error_lines(&err);
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("is in use by another dyad process")
            && lines[0].contains(&format!("pid {}: dyad train", first.id())),
        "{err}"
    );
    first.kill().unwrap();
    first.wait().unwrap();
    let done = check_checkpoints(&run, "after the kill");
    assert!(done >= 1);
    // The killed holder's lock is gone with it: the run resumes at once.
    let mut resume = again.clone();
    resume.extend(["--set".into(), format!("train.max_steps={}", done + 1)]);
    let err = run_ok(dyad().args(&resume));
    assert!(err.contains("resuming from"), "{err}");
    assert!(
        run.join(format!("checkpoints/step-{:08}/COMPLETE", done + 1))
            .is_file()
    );
}

#[test]
fn a_second_sweep_on_a_sweep_folder_is_refused_naming_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    let p = format!("{:?}", cache.display().to_string());
    let sweep = dir.path().join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "name = \"grid\"\nbase = {:?}\nout = {:?}\nset = [{:?}, {:?}, \"train.max_steps=100000\"]\n\n[grid]\n\"train.lr\" = [1e-3]\n",
            repo().join("experiments/tiny.toml").display().to_string(),
            dir.path().join("out").display().to_string(),
            format!("data.sources.0.path={p}"),
            format!("data.sources.1.path={p}"),
        ),
    )
    .unwrap();
    let mut cmd = dyad();
    cmd.arg("sweep").arg(&sweep);
    cmd.stdout(Stdio::null()).stderr(Stdio::null());
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let mut first = cmd.spawn().unwrap();
    wait_for(&dir.path().join("out/grid/dyad.lock"), &mut first);
    let out = dyad().arg("sweep").arg(&sweep).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let _ = std::process::Command::new("kill")
        .args(["-KILL", "--", &format!("-{}", first.id())])
        .status();
    first.wait().unwrap();
    assert!(!out.status.success(), "{err}");
    let lines = error_lines(&err);
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("in use by another dyad process")
            && lines[0].contains(&format!("pid {}: dyad sweep", first.id())),
        "{err}"
    );
}

#[test]
fn a_second_prepare_on_a_cache_folder_is_refused_and_a_killed_holder_reruns() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("synth");
    // A small set: the first prepare stops at its second clip file (a `stall` failpoint) and
    // holds the lock there until it is killed, so the test does not race its speed.
    synth(&data, &["--pairs", "4", "--seconds", "16"]);
    let cache = dir.path().join("cache");
    let prepare = || {
        let mut c = dyad();
        c.args(["prepare", "synth"])
            .arg(&data)
            .arg("-o")
            .arg(&cache);
        c
    };
    let mut first = prepare()
        .env("DYAD_FAILPOINT", "atomic.write@clips/:2:stall")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    // The first clip file: the lock is held and the cache is half-written.
    while std::fs::read_dir(cache.join("clips")).map_or(true, |mut d| d.next().is_none()) {
        assert!(
            first.try_wait().unwrap().is_none(),
            "the first prepare ended before writing a clip"
        );
        assert!(t.elapsed() < Duration::from_secs(120), "no clip appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = prepare().output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        first.try_wait().unwrap().is_none(),
        "the first prepare ended before the second tried; it should stall at its second clip"
    );
    assert!(!out.status.success(), "{err}");
    let lines = error_lines(&err);
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains(&format!(
            "{} is in use by another dyad process",
            cache.display()
        )) && lines[0].contains(&format!("pid {}: dyad prepare", first.id())),
        "{err}"
    );
    first.kill().unwrap();
    first.wait().unwrap();
    assert_eq!(
        check_cache(&cache),
        None,
        "a killed prepare leaves no header"
    );
    // The killed holder's lock is gone with it: a re-run prepares the cache.
    run_ok(&mut prepare());
    let clips = check_cache(&cache).expect("the re-run wrote a cache");
    assert!(clips >= 4, "{clips} clips");
}

/// A tiny run of `steps` steps, one checkpoint per step.
fn short_args(cache: &Path, run: &Path, steps: u64) -> Vec<String> {
    let mut args = tiny_args(cache, run);
    args.extend([
        "--deterministic".into(),
        "--set".into(),
        format!("train.max_steps={steps}"),
        "--set".into(),
        "train.checkpoint_every=1".into(),
        "--set".into(),
        "train.validate_every=1000".into(),
        "--set".into(),
        "train.keep_checkpoints=5".into(),
    ]);
    args
}

#[test]
fn a_failed_checkpoint_write_keeps_the_previous_one_and_the_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    // Six files per checkpoint: the 13th module write is the first of checkpoint 3.
    for (i, (spec, os_error)) in [
        ("checkpoint.module:13:enospc", "No space left on device"),
        (
            "atomic.mid-write@state.json:3:enospc",
            "No space left on device",
        ),
        ("atomic.write@COMPLETE:3:erofs", "Read-only file system"),
    ]
    .into_iter()
    .enumerate()
    {
        let run = dir.path().join(format!("run{i}"));
        let args = short_args(&cache, &run, 4);
        let out = dyad()
            .args(&args)
            .env("DYAD_FAILPOINT", spec)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{spec}: {err}");
        let lines = error_lines(&err);
        assert_eq!(lines.len(), 1, "{spec}: {err}");
        let previous = run.join("checkpoints/step-00000002");
        assert!(
            lines[0].contains("cannot write the checkpoint of step 3")
                && lines[0].contains(os_error)
                && lines[0].contains(&format!("{} (it loads)", previous.display())),
            "{spec}: {err}"
        );
        // Nothing half-written stays: no step-3 folder, no temporary folder.
        let names: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(
            !names.iter().any(|n| n.contains("00000003")),
            "{spec}: {names:?}"
        );
        assert_eq!(check_checkpoints(&run, spec), 2);
        let mut resume = args.clone();
        resume.push("--auto-resume".into());
        let err = run_ok(dyad().args(&resume));
        assert!(err.contains("step-00000002 (step 2)"), "{spec}: {err}");
        assert_eq!(check_checkpoints(&run, spec), 4);
    }
}

#[test]
fn a_failed_log_append_is_one_error_and_the_previous_checkpoint_loads() {
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    // One train line (and one `train/lr` scalar) per step: the 3rd is step 3's.
    for (i, (spec, os_error, file, torn)) in [
        (
            "log.mid-append@log.jsonl:3:enospc",
            "No space left on device",
            "log.jsonl",
            true,
        ),
        (
            "log.tensorboard-append@train/lr:3:enospc",
            "No space left on device",
            "tensorboard",
            false,
        ),
        (
            "log.append@log.jsonl:3:erofs",
            "Read-only file system",
            "log.jsonl",
            false,
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let run = dir.path().join(format!("run{i}"));
        let mut args = short_args(&cache, &run, 4);
        args.extend(["--set".into(), "train.log_every=1".into()]);
        let out = dyad()
            .args(&args)
            .env("DYAD_FAILPOINT", spec)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{spec}: {err}");
        let lines = error_lines(&err);
        assert_eq!(lines.len(), 1, "{spec}: {err}");
        let previous = run.join("checkpoints/step-00000002");
        assert!(
            lines[0].contains("cannot write the logs at step 3")
                && lines[0].contains(&run.join(file).display().to_string())
                && lines[0].contains(os_error)
                && lines[0].contains(&format!("{} (it loads)", previous.display())),
            "{spec}: {err}"
        );
        assert!(
            err.trim_end().lines().last() == lines.last().copied(),
            "{spec}: the error is not the last line:\n{err}"
        );
        // The checkpoint the message names loads as a model.
        assert_eq!(check_checkpoints(&run, spec), 2);
        dyad_model::stored::load(
            &run,
            dyad_model::stored::CheckpointChoice::Latest,
            &burn::tensor::Device::flex(),
        )
        .unwrap_or_else(|e| panic!("{spec}: {e}"));
        let log = std::fs::read(run.join("log.jsonl")).unwrap();
        assert_eq!(!log.ends_with(b"\n"), torn, "{spec}: torn last line");
        let mut resume = args.clone();
        resume.push("--auto-resume".into());
        let err = run_ok(dyad().args(&resume));
        assert!(err.contains("step-00000002 (step 2)"), "{spec}: {err}");
        assert_eq!(
            err.contains("dropped a torn last line"),
            torn,
            "{spec}: {err}"
        );
        assert_eq!(check_checkpoints(&run, spec), 4);
        let steps: Vec<u64> = dyad_train::logging::read_jsonl(&run.join("log.jsonl"))
            .unwrap()
            .iter()
            .filter(|r| r["kind"] == "train")
            .map(|r| r["step"].as_u64().unwrap())
            .collect();
        assert_eq!(steps, [1, 2, 3, 4], "{spec}");
    }
}

#[test]
fn a_read_only_cache_folder_is_one_error_and_leaves_no_header() {
    let dir = tempfile::tempdir().unwrap();
    let data = default_set().data.clone();
    let cache = dir.path().join("cache");
    let out = dyad()
        .args(["prepare", "synth"])
        .arg(&data)
        .arg("-o")
        .arg(&cache)
        .env("DYAD_FAILPOINT", "atomic.write@cache.json:erofs")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("Read-only file system"), "{err}");
    assert_eq!(
        check_cache(&cache),
        None,
        "no header, so never opened as a cache"
    );
    // A real read-only folder where the OS enforces it (root ignores permissions).
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    let mut perms = std::fs::metadata(&ro).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o555);
    std::fs::set_permissions(&ro, perms).unwrap();
    if std::fs::write(ro.join("probe"), b"").is_ok() {
        eprintln!("skipped the real read-only folder: this user can write to a 0555 folder (root)");
        return;
    }
    let out = dyad()
        .args(["prepare", "synth"])
        .arg(&data)
        .arg("-o")
        .arg(ro.join("cache"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("Permission denied"), "{err}");
}

#[test]
fn a_torn_last_log_line_is_dropped_with_a_warning_on_resume() {
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    let run = dir.path().join("run");
    let mut args = short_args(&cache, &run, 2);
    args.extend(["--set".into(), "train.log_every=1".into()]);
    run_ok(dyad().args(&args));
    let log = run.join("log.jsonl");
    let mut text = std::fs::read_to_string(&log).unwrap();
    let lines = text.lines().count();
    // What a kill in the middle of a line leaves, newline included (the reported case).
    text.push_str("{\"step\":3,\"kind\":\"train\",\"lo\n");
    std::fs::write(&log, text).unwrap();
    let mut resume = args.clone();
    resume.extend([
        "--auto-resume".into(),
        "--set".into(),
        "train.max_steps=3".into(),
    ]);
    let err = run_ok(dyad().args(&resume));
    assert!(
        err.contains(&format!(
            "warning: {}, line {}: dropped a torn last line",
            log.display(),
            lines + 1
        )),
        "{err}"
    );
    let steps: Vec<u64> = dyad_train::logging::read_jsonl(&log)
        .unwrap()
        .iter()
        .filter(|r| r["kind"] == "train")
        .map(|r| r["step"].as_u64().unwrap())
        .collect();
    assert_eq!(steps, [1, 2, 3]);
}

#[test]
fn an_unknown_dyad_matmul_is_one_error_before_any_work_and_f32_is_honoured() {
    let out = dyad()
        .args(["bench", "--size", "tiny", "--windows", "1"])
        .env("DYAD_MATMUL", "bf16")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert_eq!(error_lines(&err).len(), 1, "{err}");
    assert!(
        err.contains("DYAD_MATMUL=\"bf16\"") && err.contains("f32"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.stdout.is_empty(), "nothing ran");
    let out = dyad()
        .args(["bench", "--size", "tiny", "--windows", "1"])
        .env("DYAD_MATMUL", "f32")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("inference matmuls f32,"), "{text}");
}
