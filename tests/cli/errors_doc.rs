//! `docs/errors.md`, the bad-input table, is checked here so that it cannot go stale: each
//! row's input is made in a temporary folder, the `dyad` command runs, and its one-line
//! message (the last `error:` line; temporary paths shown as `<tmp>`) must be the table's.
//! After changing a message, regenerate the table with
//! `DYAD_BLESS=1 cargo test --workspace --test cli errors_doc::`.

use std::path::Path;
use std::process::Command;

use crate::common::fixtures::default_set;
use crate::common::{dyad, repo};

/// One row: what the user did, and how to make it happen in `dir`.
struct Case {
    what: &'static str,
    make: fn(&Path) -> Command,
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, bytes).unwrap();
    p
}

fn train_tiny(dir: &Path, set: &str) -> Command {
    let mut c = dyad();
    c.args(["train", "--config"])
        .arg(repo().join("experiments/tiny.toml"))
        .args(["--set", set, "-o"])
        .arg(dir.join("run"));
    c
}

const BVH: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xposition Yposition Zposition\n\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333\n0 0 0\n";

const CASES: &[Case] = &[
    Case {
        what: "a misspelt config key (`--set` or in the file)",
        make: |d| train_tiny(d, "train.lrr=1"),
    },
    Case {
        what: "a config value of the wrong type",
        make: |d| train_tiny(d, "train.lr=fast"),
    },
    Case {
        what: "a config value out of range",
        make: |d| train_tiny(d, "train.partner_mask_probability=2"),
    },
    Case {
        what: "a config file that is not TOML",
        make: |d| {
            let p = write(d, "bad.toml", b"[train]\nlr = = 1\n");
            let mut c = dyad();
            c.args(["train", "--config"]).arg(p);
            c
        },
    },
    Case {
        what: "a config file that does not exist",
        make: |d| {
            let mut c = dyad();
            c.args(["train", "--config"]).arg(d.join("missing.toml"));
            c
        },
    },
    Case {
        what: "a run folder that already holds a run",
        make: |d| {
            write(d, "run/config.toml", b"");
            train_tiny(d, "train.lr=1e-3")
        },
    },
    Case {
        what: "`--resume` on a folder with no run",
        make: |d| {
            let mut c = train_tiny(d, "train.lr=1e-3");
            c.arg("--resume");
            c
        },
    },
    Case {
        what: "a data source that is not a prepared cache",
        make: |d| {
            std::fs::create_dir_all(d.join("empty")).unwrap();
            let p = format!(
                "data.sources.0.path={:?}",
                d.join("empty").display().to_string()
            );
            train_tiny(d, &p)
        },
    },
    Case {
        what: "a BVH file cut short",
        make: |d| {
            let p = write(d, "cut.bvh", BVH.as_bytes());
            let mut c = dyad();
            c.arg("inspect").arg(p);
            c
        },
    },
    Case {
        what: "a BVH file that is not text",
        make: |d| {
            let p = write(d, "bin.bvh", b"HIERARCHY\nROOT \xff\xfe\n");
            let mut c = dyad();
            c.arg("inspect").arg(p);
            c
        },
    },
    Case {
        what: "a WAV file that is not a WAV file",
        make: |d| {
            let p = write(d, "speech.wav", b"RIFF\x10\x00\x00\x00WAVEfmt ");
            let mut c = dyad();
            c.arg("features").arg(p).arg("-o").arg(d.join("f"));
            c
        },
    },
    Case {
        what: "a joint map with an unknown key",
        make: |d| {
            let bvh = write(
                d,
                "ok.bvh",
                BVH.replace("Frames: 2", "Frames: 1").as_bytes(),
            );
            let map = write(d, "map.toml", b"name = \"m\"\njoints_ = {}\n");
            let mut c = dyad();
            c.arg("retarget")
                .arg(bvh)
                .arg("-o")
                .arg(d.join("out.bvh"))
                .arg("--map")
                .arg(map);
            c
        },
    },
    Case {
        what: "a synth config with an unknown key",
        make: |d| {
            let p = write(d, "synth.toml", b"pairz = 3\n");
            let mut c = dyad();
            c.args(["synth", "-o"])
                .arg(d.join("s"))
                .arg("--config")
                .arg(p);
            c
        },
    },
    Case {
        what: "`dyad prepare` on a folder that does not exist",
        make: |d| {
            let mut c = dyad();
            c.args(["prepare", "synth"])
                .arg(d.join("nothing"))
                .arg("-o")
                .arg(d.join("cache"));
            c
        },
    },
    Case {
        what: "a sweep file with an unknown key",
        make: |d| {
            let p = write(
                d,
                "sweep.toml",
                b"name = \"s\"\nbase = \"x.toml\"\ngird = {}\n",
            );
            let mut c = dyad();
            c.arg("sweep").arg(p).arg("--dry-run");
            c
        },
    },
    Case {
        what: "a sweep folder in use by another dyad process (the same for a run folder)",
        make: |d| {
            let text = format!(
                "name = \"s\"\nbase = {:?}\nout = {:?}\n[grid]\n\"train.lr\" = [1e-3]\n",
                repo().join("experiments/tiny.toml").display().to_string(),
                d.display().to_string()
            );
            let p = write(d, "sweep.toml", text.as_bytes());
            std::mem::forget(dyad_fs::lock::FolderLock::acquire(
                &d.join("s"),
                "dyad sweep",
            ));
            let mut c = dyad();
            c.arg("sweep").arg(p);
            c
        },
    },
    Case {
        what: "a bundle whose `bundle.json` is not text",
        make: |d| {
            write(d, "bundle/bundle.json", b"\xff\xfe{}");
            let wav = d.join("a.wav");
            let spec = hound::WavSpec {
                channels: 1,
                sample_rate: 16000,
                bits_per_sample: 16,
                sample_format: hound::SampleFormat::Int,
            };
            let mut w = hound::WavWriter::create(&wav, spec).unwrap();
            for i in 0..8000 {
                w.write_sample(((i % 50) * 100) as i16).unwrap();
            }
            w.finalize().unwrap();
            let mut c = dyad();
            c.arg("generate")
                .arg("--model")
                .arg(d.join("bundle"))
                .arg("--a")
                .arg(&wav)
                .arg("--b")
                .arg(&wav)
                .arg("-o")
                .arg(d.join("out"));
            c
        },
    },
    Case {
        what: "a cache folder in use by another `dyad prepare`",
        make: |d| {
            // The shared default set, under the name the table shows.
            let data = d.join("synth");
            std::os::unix::fs::symlink(&default_set().data, &data).unwrap();
            std::mem::forget(dyad_fs::lock::FolderLock::acquire(
                &d.join("cache"),
                "dyad prepare",
            ));
            let mut c = dyad();
            c.args(["prepare", "synth"])
                .arg(&data)
                .arg("-o")
                .arg(d.join("cache"));
            c
        },
    },
    Case {
        what: "a synthetic set made by an older generator (before issue 22)",
        make: |d| {
            let data = d.join("synth");
            let made = dyad().args(["synth", "-o"]).arg(&data).output().unwrap();
            assert!(made.status.success(), "dyad synth failed");
            let sidecar = data.join("synth_truth.json");
            let mut truth: serde_json::Value =
                serde_json::from_slice(&std::fs::read(&sidecar).unwrap()).unwrap();
            truth.as_object_mut().unwrap().remove("generator");
            std::fs::write(&sidecar, serde_json::to_vec(&truth).unwrap()).unwrap();
            let mut c = dyad();
            c.args(["prepare", "synth"])
                .arg(&data)
                .arg("-o")
                .arg(d.join("cache"));
            c
        },
    },
    Case {
        what: "a `train.precision` that does not exist",
        make: |d| train_tiny(d, "train.precision=\"fp8\""),
    },
    Case {
        what: "`--backend cuda` (or `wgpu`) in a binary built without that backend",
        make: |_| {
            let mut c = dyad();
            c.args(["bench", "--backend", "cuda", "--size", "tiny"]);
            c
        },
    },
    Case {
        what: "a bad `DYAD_FAILPOINT` (tests only)",
        make: |d| {
            let mut c = train_tiny(d, "train.lr=1e-3");
            c.env("DYAD_FAILPOINT", "checkpoint.nope");
            c
        },
    },
];

/// The message as the table shows it: the last `error:` line, paths and pids generalised.
fn message(dir: &Path, stderr: &str) -> String {
    let line = stderr
        .lines()
        .rev()
        .find(|l| l.starts_with("error"))
        .unwrap_or("(no error line)");
    let me: Vec<String> = std::env::args().collect();
    let mut m = line.replace(&me.join(" "), "<its command line>");
    m = m.replace(&dir.display().to_string(), "<tmp>");
    m = m.replace(&repo().display().to_string(), "<repo>");
    m = m.replace(&format!("pid {}", std::process::id()), "pid <pid>");
    m.replace('|', "\\|")
}

const HEAD: &str = "# What dyad says when an input is wrong\n\nEach row is a bad input a user can cause and the one line `dyad` prints for it (`<tmp>`\nstands for the folder involved). The table is checked by `tests/cli/errors_doc.rs`: after a\nmessage changes, regenerate it with `DYAD_BLESS=1 cargo test --workspace --test cli errors_doc::`.\n\nWrite failures (disk full, read-only folder) name the file and the OS error and, for a\ncheckpoint, the last complete checkpoint, which stays loadable: `error: cannot write the\ncheckpoint of step 3: <run>/checkpoints/.tmp-step-00000003/motion.bpk: No space left on\ndevice (os error 28). The last complete checkpoint is <run>/checkpoints/step-00000002 (it\nloads); free space or make the folder writable, then run again with --auto-resume`\n(`tests/cli/failures.rs`); a failed log write the same way: `error: cannot write the logs at\nstep 3: cannot append to <run>/log.jsonl: No space left on device (os error 28). The last\ncomplete checkpoint is <run>/checkpoints/step-00000002 (it loads); ...`. A torn last line\nof `log.jsonl`, what a killed run leaves, is dropped on resume with `warning:\n<run>/log.jsonl, line N: dropped a torn last line (what a killed process leaves); the run\nresumes from the lines before it`.\n\n| Bad input | Message |\n|---|---|\n";

#[test]
fn the_bad_input_table_matches_what_dyad_prints() {
    let mut table = String::from(HEAD);
    for case in CASES {
        let dir = tempfile::tempdir().unwrap();
        let out = (case.make)(dir.path()).output().unwrap();
        assert!(!out.status.success(), "{}: dyad succeeded", case.what);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let m = message(dir.path(), &stderr);
        assert_eq!(
            stderr.lines().filter(|l| l.starts_with("error")).count(),
            1,
            "{}: not one error line:\n{stderr}",
            case.what
        );
        assert!(
            stderr
                .trim_end()
                .lines()
                .last()
                .is_some_and(|l| l.starts_with("error")),
            "{}: the error message spans several lines:\n{stderr}",
            case.what
        );
        table.push_str(&format!("| {} | `{m}` |\n", case.what));
    }
    let path = repo().join("docs/errors.md");
    if std::env::var("DYAD_BLESS").is_ok() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &table).unwrap();
        return;
    }
    let found = std::fs::read_to_string(&path).unwrap_or_default();
    if found != table {
        let diff: Vec<String> = table
            .lines()
            .filter(|l| !found.lines().any(|f| f == *l))
            .map(|l| format!("  now: {l}"))
            .collect();
        panic!(
            "docs/errors.md is stale; regenerate it with `DYAD_BLESS=1 cargo test --workspace --test cli errors_doc::`. Lines that differ:\n{}",
            diff.join("\n")
        );
    }
}
