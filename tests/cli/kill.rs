//! Kill -9 anywhere: `dyad train`, `dyad prepare` and `dyad sweep` are killed at random
//! moments and at named failpoints (`DYAD_FAILPOINT`, see `dyad_fs::failpoint`), then started
//! again, and must recover: the run finishes, every checkpoint that exists loads, no complete
//! checkpoint is lost, the final weights equal an uninterrupted run (`--deterministic`), a
//! half-written cache is never opened as valid.
//!
//! The log appends (`log.jsonl`, TensorBoard) have failpoints of their own: a kill there leaves a
//! torn last line that the resume drops with a warning.
//!
//! `DYAD_KILLS` sets the kills per command (default 3, what CI runs); `DYAD_KILL_SEED` the
//! seed of the kill schedule. Each test prints what it did to stderr (`--nocapture`).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::common::fixtures::{default_set, tiny_args};
use crate::common::kill::{Rng, check_cache, check_checkpoints, kill_steps, kills, seed};
use crate::common::{dyad, repo, run_ok};

/// Train failpoints, each aborting the process at the named place.
const TRAIN_POINTS: [&str; 5] = [
    "checkpoint.module",
    "checkpoint.before-marker",
    "checkpoint.before-rename",
    "atomic.mid-write@state.json",
    "atomic.before-rename@COMPLETE",
];

#[test]
fn train_killed_anywhere_resumes_to_the_uninterrupted_weights() {
    let kills = kills();
    let mut rng = Rng::new(seed() ^ 1);
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    let steps = kill_steps(kills) as u64;
    let extra = [
        "--deterministic".to_string(),
        "--set".into(),
        "train.checkpoint_every=1".into(),
        "--set".into(),
        format!("train.max_steps={steps}"),
        "--set".into(),
        format!("train.validate_every={}", steps / 2),
        "--set".into(),
        "train.keep_checkpoints=3".into(),
        "--set".into(),
        "train.log_every=1".into(),
    ];
    let straight = dir.path().join("straight");
    let mut args = tiny_args(&cache, &straight);
    args.extend(extra.iter().cloned());
    run_ok(dyad().args(&args));

    let run = dir.path().join("killed");
    let mut args = tiny_args(&cache, &run);
    args.extend(extra.iter().cloned());
    args.push("--auto-resume".into());
    let (mut random, mut points, mut newest) = (0, 0, 0u64);
    for i in 0..kills {
        let mut cmd = dyad();
        cmd.args(&args).stdout(Stdio::null()).stderr(Stdio::null());
        let how = if i % 4 != 1 {
            let point = TRAIN_POINTS[points % TRAIN_POINTS.len()];
            let count = 1 + rng.below(2);
            cmd.env("DYAD_FAILPOINT", format!("{point}:{count}"));
            points += 1;
            format!("failpoint {point}:{count}")
        } else {
            random += 1;
            String::new()
        };
        let mut child = cmd.spawn().unwrap();
        let how = if how.is_empty() {
            let ms = 300 + rng.below(2500);
            std::thread::sleep(Duration::from_millis(ms as u64));
            let _ = child.kill();
            format!("SIGKILL after {ms} ms")
        } else {
            how
        };
        let status = child.wait().unwrap();
        assert!(
            !status.success() || how.starts_with("SIGKILL"),
            "kill {i} ({how}): the run finished before it was killed; make it longer"
        );
        let found = check_checkpoints(&run, &format!("kill {i} ({how})"));
        assert!(
            found >= newest,
            "kill {i} ({how}): the newest complete checkpoint went back from step {newest} to {found}"
        );
        newest = found;
        eprintln!("train kill {i}: {how}; newest complete checkpoint: step {found}");
    }
    run_ok(dyad().args(&args));
    check_checkpoints(&run, "after the last resume");
    // The weights are compared through what they compute: every training loss and the final
    // validation losses (EMA weights, both models) logged to all digits. The checkpoint files
    // themselves differ in Burn's random parameter ids, not in values.
    let (a, b) = (losses(&straight), losses(&run));
    assert_eq!(
        a.len() as u64,
        steps + 2,
        "a train line per step, two validations"
    );
    for (key, line) in &a {
        assert_eq!(
            Some(line),
            b.get(key),
            "{key:?} differs from the uninterrupted run"
        );
    }
    eprintln!(
        "train: {random} random kills + {points} failpoint kills, all recovered to the uninterrupted weights"
    );
}

/// Log failpoints, each aborting the process in an append, with how many matching hits a run
/// may pass before it fires (at most about one step's worth, so that the run cannot finish
/// first): half a `log.jsonl` line written (the torn last line a kill leaves), a TensorBoard
/// scalar in flight, a `log.jsonl` line not begun.
const LOG_POINTS: [(&str, usize); 3] = [
    ("log.mid-append@log.jsonl", 2),
    ("log.tensorboard-append@train/lr", 2),
    ("log.append@log.jsonl", 2),
];

#[test]
fn train_killed_in_a_log_append_drops_the_torn_line_and_resumes_to_the_uninterrupted_weights() {
    let kills = kills();
    let mut rng = Rng::new(seed() ^ 4);
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    let steps = kill_steps(kills) as u64;
    let extra = [
        "--deterministic".to_string(),
        "--set".into(),
        "train.checkpoint_every=1".into(),
        "--set".into(),
        format!("train.max_steps={steps}"),
        "--set".into(),
        format!("train.validate_every={}", steps / 2),
        "--set".into(),
        "train.log_every=1".into(),
    ];
    let straight = dir.path().join("straight");
    let mut args = tiny_args(&cache, &straight);
    args.extend(extra.iter().cloned());
    run_ok(dyad().args(&args));

    let run = dir.path().join("killed");
    let log = run.join("log.jsonl");
    let mut args = tiny_args(&cache, &run);
    args.extend(extra.iter().cloned());
    args.push("--auto-resume".into());
    let warning = |err: &str| {
        err.contains(&format!("warning: {}, line ", log.display()))
            && err.contains("dropped a torn last line")
    };
    let (mut newest, mut torn) = (0u64, 0);
    let mut left_torn = false;
    for i in 0..kills {
        let (point, range) = LOG_POINTS[i % LOG_POINTS.len()];
        let count = 1 + rng.below(range);
        let how = format!("failpoint {point}:{count}");
        let out = dyad()
            .args(&args)
            .env("DYAD_FAILPOINT", format!("{point}:{count}"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success(),
            "kill {i} ({how}): the run finished before it was killed; make it longer"
        );
        assert!(
            err.contains(&format!("failpoint {}", point.split('@').next().unwrap())),
            "kill {i} ({how}): the failpoint was not reached:\n{err}"
        );
        if left_torn {
            assert!(
                warning(&err),
                "kill {i} ({how}): the torn line of the kill before was not reported:\n{err}"
            );
        }
        left_torn = point.starts_with("log.mid-append");
        if left_torn {
            let bytes = std::fs::read(&log).unwrap();
            assert!(
                !bytes.ends_with(b"\n"),
                "kill {i} ({how}): log.jsonl should end in a torn line"
            );
            torn += 1;
        }
        let found = check_checkpoints(&run, &format!("kill {i} ({how})"));
        assert!(
            found >= newest,
            "kill {i} ({how}): the newest complete checkpoint went back from step {newest} to {found}"
        );
        newest = found;
        eprintln!("train log kill {i}: {how}; newest complete checkpoint: step {found}");
    }
    let err = run_ok(dyad().args(&args));
    if left_torn {
        assert!(warning(&err), "the last torn line was not reported:\n{err}");
    }
    check_checkpoints(&run, "after the last resume");
    let (a, b) = (losses(&straight), losses(&run));
    assert_eq!(
        a.len() as u64,
        steps + 2,
        "a train line per step, two validations"
    );
    assert_eq!(
        a, b,
        "the resumed run's losses differ from the uninterrupted run's"
    );
    // The TensorBoard curve has no step twice and the uninterrupted run's values (a kill can
    // lose events still queued in tensorboard-rs's writer thread; it flushes at validations).
    let curve = |r: &Path| -> Vec<(i64, f32)> {
        dyad_train::logging::read_scalars(&r.join("tensorboard"))
            .unwrap()
            .into_iter()
            .filter(|e| e.tag == "train/motion/loss")
            .map(|e| (e.step, e.value))
            .collect()
    };
    let want: std::collections::BTreeMap<i64, f32> = curve(&straight).into_iter().collect();
    let mut seen = std::collections::BTreeSet::new();
    for (step, value) in curve(&run) {
        assert!(seen.insert(step), "TensorBoard step {step} twice");
        assert_eq!(want.get(&step), Some(&value), "TensorBoard step {step}");
    }
    eprintln!(
        "train: {kills} log failpoint kills ({torn} torn lines dropped on resume), all recovered to the uninterrupted losses"
    );
}

/// `(step, kind) -> values` of a run's log, without times, speeds and memory.
fn losses(run: &Path) -> std::collections::BTreeMap<(u64, String), String> {
    dyad_train::logging::read_jsonl(&run.join("log.jsonl"))
        .unwrap()
        .into_iter()
        .filter(|r| r["kind"] == "train" || r["kind"] == "valid")
        .map(|mut r| {
            let o = r.as_object_mut().unwrap();
            for timing in [
                "time",
                "data_fraction",
                "rss_mb",
                "steps_per_s",
                "windows_per_s",
            ] {
                o.remove(timing);
            }
            let key = (
                o["step"].as_u64().unwrap(),
                o["kind"].as_str().unwrap().to_string(),
            );
            (key, serde_json::to_string(o).unwrap())
        })
        .collect()
}

/// Prepare failpoints: in the middle of a cache clip, before a clip's rename, before the
/// header's rename.
const PREPARE_POINTS: [&str; 3] = [
    "atomic.mid-write@clips/",
    "atomic.before-rename@clips/",
    "atomic.before-rename@cache.json",
];

#[test]
fn prepare_killed_anywhere_never_leaves_a_cache_that_opens_half_written() {
    let kills = kills();
    let mut rng = Rng::new(seed() ^ 2);
    let dir = tempfile::tempdir().unwrap();
    let data = default_set().data.clone();
    let straight = dir.path().join("straight");
    let prepare = |out: &Path| {
        let mut c = dyad();
        c.args(["prepare", "synth"]).arg(&data).arg("-o").arg(out);
        c
    };
    run_ok(&mut prepare(&straight));
    let clips = std::fs::read_dir(straight.join("clips")).unwrap().count();
    let cache = dir.path().join("cache");
    let (mut random, mut points) = (0, 0);
    for i in 0..kills {
        let mut cmd = prepare(&cache);
        cmd.stdout(Stdio::null()).stderr(Stdio::null());
        // A re-run on a complete cache is up to date: --force makes every attempt rewrite.
        cmd.arg("--force");
        let mut child;
        let how = if i % 4 != 1 {
            let point = PREPARE_POINTS[points % PREPARE_POINTS.len()];
            let count = if point.ends_with("cache.json") {
                1
            } else {
                1 + rng.below(clips)
            };
            cmd.env("DYAD_FAILPOINT", format!("{point}:{count}"));
            child = cmd.spawn().unwrap();
            points += 1;
            format!("failpoint {point}:{count}")
        } else {
            child = cmd.spawn().unwrap();
            let ms = 20 + rng.below(400);
            std::thread::sleep(Duration::from_millis(ms as u64));
            let _ = child.kill();
            random += 1;
            format!("SIGKILL after {ms} ms")
        };
        let status = child.wait().unwrap();
        let opened = check_cache(&cache);
        assert!(
            !status.success() || how.starts_with("SIGKILL"),
            "kill {i} ({how}): prepare finished; the failpoint was not reached"
        );
        if how.starts_with("failpoint") {
            assert!(
                opened.is_none(),
                "kill {i} ({how}): a cache killed before its header opened"
            );
        }
        eprintln!(
            "prepare kill {i}: {how}; cache {}",
            opened.map_or("absent (re-run needed)".into(), |n| format!(
                "complete ({n} clips)"
            ))
        );
    }
    run_ok(&mut prepare(&cache));
    assert_eq!(check_cache(&cache), Some(clips));
    for e in std::fs::read_dir(straight.join("clips")).unwrap().flatten() {
        let name = e.file_name();
        let a = std::fs::read(e.path()).unwrap();
        let b = std::fs::read(cache.join("clips").join(&name)).unwrap();
        assert!(a == b, "{name:?} differs from the uninterrupted prepare");
    }
    eprintln!("prepare: {random} random kills + {points} failpoint kills, all recovered");
}

#[test]
fn sweep_killed_anywhere_finishes_on_relaunch() {
    let kills = kills();
    let mut rng = Rng::new(seed() ^ 3);
    let dir = tempfile::tempdir().unwrap();
    let cache = default_set().cache.clone();
    let steps = kill_steps(kills);
    let sweep = write_sweep(dir.path(), &cache, steps);
    let out = dir.path().join("out/grid");
    let mut random = 0;
    let mut points = 0;
    for i in 0..kills {
        let mut cmd = dyad();
        cmd.arg("sweep").arg(&sweep).args(["--jobs", "2"]);
        cmd.stdout(Stdio::null()).stderr(Stdio::null());
        // Its own process group: a kill of the job takes its runs too, as a scheduler does.
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        let how = if i % 3 == 2 {
            // The sweep's children inherit the variable: this kills a run mid-checkpoint.
            cmd.env("DYAD_FAILPOINT", "checkpoint.before-marker:2");
            points += 1;
            "a run killed at failpoint checkpoint.before-marker:2".to_string()
        } else if i % 3 == 1 {
            cmd.env("DYAD_FAILPOINT", "atomic.before-rename@manifest.json:3");
            points += 1;
            "failpoint atomic.before-rename@manifest.json:3".to_string()
        } else {
            random += 1;
            String::new()
        };
        let mut child = cmd.spawn().unwrap();
        let how = if how.is_empty() {
            let ms = 500 + rng.below(3000);
            std::thread::sleep(Duration::from_millis(ms as u64));
            kill_group(child.id());
            format!("SIGKILL of the process group after {ms} ms")
        } else {
            how
        };
        let status = child.wait().unwrap();
        assert!(
            !status.success(),
            "kill {i} ({how}): the sweep finished before it was killed; make it longer"
        );
        if how.starts_with("failpoint") {
            kill_group(child.id());
        }
        // Wait until every run of the group has gone (they hold their run folders' locks).
        std::thread::sleep(Duration::from_millis(200));
        let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap_or_default();
        if !manifest.is_empty() {
            serde_json::from_str::<serde_json::Value>(&manifest)
                .unwrap_or_else(|e| panic!("kill {i} ({how}): manifest.json is not JSON: {e}"));
        }
        for run in ["lr1e-3", "lr2e-3"] {
            check_checkpoints(&out.join(run), &format!("kill {i} ({how}), run {run}"));
        }
        eprintln!("sweep kill {i}: {how}; exit {status}");
    }
    let last = dyad().arg("sweep").arg(&sweep).output().unwrap();
    assert!(
        last.status.success(),
        "{}",
        String::from_utf8_lossy(&last.stderr)
    );
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert_eq!(manifest.matches("\"done\"").count(), 2, "{manifest}");
    for run in ["lr1e-3", "lr2e-3"] {
        let marker = out
            .join(run)
            .join(format!("checkpoints/step-{steps:08}/COMPLETE"));
        assert!(marker.is_file(), "{}", marker.display());
    }
    eprintln!("sweep: {random} random kills + {points} failpoint kills, all recovered");
}

/// Sweep file for two tiny runs of `steps` steps, one checkpoint per step.
fn write_sweep(dir: &Path, cache: &Path, steps: usize) -> std::path::PathBuf {
    let p = format!("{:?}", cache.display().to_string());
    let sweep = dir.join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "name = \"grid\"\nbase = {:?}\nout = {:?}\nset = [{:?}, {:?}, \"train.max_steps={steps}\", \"train.validate_every=1000\", \"train.checkpoint_every=1\"]\n\n[grid]\n\"train.lr\" = [1e-3, 2e-3]\n",
            repo().join("experiments/tiny.toml").display().to_string(),
            dir.join("out").display().to_string(),
            format!("data.sources.0.path={p}"),
            format!("data.sources.1.path={p}"),
        ),
    )
    .unwrap();
    sweep
}

fn kill_group(pid: u32) {
    let _ = Command::new("kill")
        .args(["-KILL", "--", &format!("-{pid}")])
        .stderr(Stdio::null())
        .status();
}
