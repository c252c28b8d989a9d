//! The fixtures: synthetic sets (`dyad synth`), their caches (`dyad prepare`) and tiny trained
//! models (`dyad train`). The shared ones are made once per test run, on first use (a
//! `OnceLock`), and only read afterwards, so every test that can use one waits for the same
//! build instead of making its own:
//!
//! - [`default_set`]: `dyad synth`'s defaults (4 conversations of 20 s, 2 BEAT clips of 8 s),
//!   the quickstart's data; read by the train, sweep, kill and failure tests;
//! - [`small_set`]: 5 conversations of 16 s and 2 BEAT clips of 16 s (one test conversation);
//!   read by the eval, LDA and standardisation tests;
//! - [`tiny_model`]: `experiments/tiny.toml` for 20 steps on the small set (`dyad eval`);
//! - [`quickstart_model`]: `experiments/tiny.toml` as `dyad quickstart` trains it (300 steps)
//!   on the default set, on one thread (`dyad generate`, `export`).
//!
//! A test that changes a cache copies it first ([`copy_dir`]). Statics are never dropped, so
//! the shared fixtures live in `<target>/tmp/cli-fixtures/<pid>` instead of a `TempDir`; each
//! test run removes the folders of earlier runs whose process has ended.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::{dyad, dyad_serial, repo, run_ok};

/// A synthetic set and its prepared cache.
pub struct Set {
    /// The `dyad synth` folder (InterAct and BEAT layouts, `synth_truth.json`).
    pub data: PathBuf,
    /// The `dyad prepare synth` cache of `data`.
    pub cache: PathBuf,
}

/// A tiny trained model and the set it was trained on.
pub struct Trained {
    /// The run folder (`dyad train -o`).
    pub run: PathBuf,
    /// The synthetic set's folder.
    pub data: PathBuf,
    /// The cache the run trained on.
    pub cache: PathBuf,
}

impl Trained {
    /// The conversations' WAV files (`interact/wav`), sorted.
    pub fn wavs(&self) -> Vec<PathBuf> {
        let mut wavs: Vec<PathBuf> = std::fs::read_dir(self.data.join("interact/wav"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "wav"))
            .collect();
        wavs.sort();
        wavs
    }
}

/// `dyad synth` flags of the small set: 5 conversations of 16 s, 2 BEAT clips of 16 s.
pub const SMALL: &[&str] = &[
    "--pairs",
    "5",
    "--seconds",
    "16",
    "--beat-clips",
    "2",
    "--beat-seconds",
    "16",
];

/// `dyad synth <flags> -o <data>`.
pub fn synth(data: &Path, flags: &[&str]) {
    run_ok(dyad().arg("synth").args(flags).arg("-o").arg(data));
}

/// `dyad prepare synth <data> -o <cache>`.
pub fn prepare(data: &Path, cache: &Path) {
    run_ok(
        dyad()
            .args(["prepare", "synth"])
            .arg(data)
            .arg("-o")
            .arg(cache),
    );
}

/// A synthetic set made with `flags` and prepared, in `<dir>/synth` and `<dir>/cache`.
pub fn make_set(dir: &Path, flags: &[&str]) -> Set {
    let set = Set {
        data: dir.join("synth"),
        cache: dir.join("cache"),
    };
    synth(&set.data, flags);
    prepare(&set.data, &set.cache);
    set
}

/// `train --config <config> --set data.sources.<i>.path=<cache>` for the config's first `sources` data
/// sources, `-o <run>`: the arguments of `dyad train` on a test cache.
pub fn train_args(config: &str, sources: usize, cache: &Path, run: &Path) -> Vec<String> {
    let p = format!("{:?}", cache.display().to_string());
    let mut args = vec![
        "train".into(),
        "--config".into(),
        repo().join(config).display().to_string(),
    ];
    for i in 0..sources {
        args.extend(["--set".into(), format!("data.sources.{i}.path={p}")]);
    }
    args.extend(["-o".into(), run.display().to_string()]);
    args
}

/// [`train_args`] of `experiments/tiny.toml` (its two sources both read `cache`).
pub fn tiny_args(cache: &Path, run: &Path) -> Vec<String> {
    train_args("experiments/tiny.toml", 2, cache, run)
}

/// `--set <override>` for each override.
pub fn sets(overrides: &[&str]) -> Vec<String> {
    overrides
        .iter()
        .flat_map(|o| ["--set".to_string(), o.to_string()])
        .collect()
}

/// Copies the folder `from` to `to` (files and subfolders).
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

/// The default synthetic set, prepared (shared; read only).
pub fn default_set() -> &'static Set {
    static SET: OnceLock<Set> = OnceLock::new();
    SET.get_or_init(|| make_set(&fresh("default-set"), &[]))
}

/// The small synthetic set ([`SMALL`]), prepared (shared; read only).
pub fn small_set() -> &'static Set {
    static SET: OnceLock<Set> = OnceLock::new();
    SET.get_or_init(|| make_set(&fresh("small-set"), SMALL))
}

/// `experiments/tiny.toml` trained 20 steps on the small set (shared; read only).
pub fn tiny_model() -> &'static Trained {
    static MODEL: OnceLock<Trained> = OnceLock::new();
    MODEL.get_or_init(|| {
        let set = small_set();
        let run = fresh("tiny-model").join("run");
        run_ok(dyad().args(tiny_args(&set.cache, &run)).args(sets(&[
            "train.max_steps=20",
            "train.warmup_steps=2",
            "train.validate_every=20",
            "train.checkpoint_every=20",
        ])));
        Trained {
            run,
            data: set.data.clone(),
            cache: set.cache.clone(),
        }
    })
}

/// `experiments/tiny.toml` as the quickstart trains it (300 steps) on the default set, on one
/// thread (shared; read only). `DYAD_TEST_RUN=<run dir>,<synth dir>` uses an existing model
/// instead (e.g. the quickstart's `out/quickstart/runs/tiny,out/quickstart/synth`).
pub fn quickstart_model() -> &'static Trained {
    static MODEL: OnceLock<Trained> = OnceLock::new();
    MODEL.get_or_init(|| {
        if let Ok(given) = std::env::var("DYAD_TEST_RUN") {
            let (run, data) = given
                .split_once(',')
                .expect("DYAD_TEST_RUN=<run>,<synth dir>");
            return Trained {
                run: run.into(),
                data: data.into(),
                cache: PathBuf::new(),
            };
        }
        let set = default_set();
        let run = fresh("quickstart-model").join("run");
        run_ok(dyad_serial().args(tiny_args(&set.cache, &run)));
        Trained {
            run,
            data: set.data.clone(),
            cache: set.cache.clone(),
        }
    })
}

/// An empty folder `<root>/<name>` for one shared fixture (emptied if a failed attempt left
/// something there).
fn fresh(name: &str) -> PathBuf {
    let dir = root().join(name);
    if dir.exists() {
        std::fs::remove_dir_all(&dir).unwrap();
    }
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `<target>/tmp/cli-fixtures/<pid>`, made once per test run; the folders of earlier runs
/// whose process has ended are removed on the way.
fn root() -> &'static Path {
    static ROOT: OnceLock<PathBuf> = OnceLock::new();
    ROOT.get_or_init(|| {
        let all = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-fixtures");
        std::fs::create_dir_all(&all).unwrap();
        for e in std::fs::read_dir(&all).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let ended = name
                .parse::<u32>()
                .is_ok_and(|pid| !Path::new(&format!("/proc/{pid}")).exists());
            if ended {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        let mine = all.join(std::process::id().to_string());
        std::fs::create_dir_all(&mine).unwrap();
        mine
    })
}
