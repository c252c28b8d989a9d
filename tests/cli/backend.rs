//! `--backend` on every command that runs a model (`train`, `generate`, `eval`, `bench`,
//! `bench --train`): in a binary built without a GPU backend, asking for it is one line naming
//! the cargo feature to rebuild with, before any input is read (the inputs named here do not
//! exist: a command that read them first would fail on them instead).

use crate::common::{dyad, failed, repo};

/// The commands, each with `--backend <backend>` and inputs it never gets to read.
fn commands(backend: &str, dir: &std::path::Path) -> Vec<Vec<String>> {
    let missing = |name: &str| dir.join(name).display().to_string();
    let tiny = repo().join("experiments/tiny.toml").display().to_string();
    let b = backend.to_string();
    vec![
        vec![
            "train".into(),
            tiny,
            "--backend".into(),
            b.clone(),
            "--run-dir".into(),
            missing("run"),
        ],
        vec![
            "generate".into(),
            "--model".into(),
            missing("bundle"),
            "--a".into(),
            missing("a.wav"),
            "--b".into(),
            missing("b.wav"),
            "-o".into(),
            missing("out"),
            "--backend".into(),
            b.clone(),
        ],
        vec![
            "eval".into(),
            "--model".into(),
            missing("bundle"),
            "--data".into(),
            missing("cache"),
            "-o".into(),
            missing("eval"),
            "--backend".into(),
            b.clone(),
        ],
        vec![
            "bench".into(),
            "--size".into(),
            "tiny".into(),
            "--backend".into(),
            b.clone(),
        ],
        vec![
            "bench".into(),
            "--train".into(),
            "--size".into(),
            "tiny".into(),
            "--backend".into(),
            b,
        ],
    ]
}

#[test]
fn a_gpu_backend_not_compiled_in_is_one_line_naming_the_feature() {
    let dir = tempfile::tempdir().unwrap();
    for backend in ["wgpu", "cuda"] {
        if (backend == "wgpu" && cfg!(feature = "wgpu"))
            || (backend == "cuda" && cfg!(feature = "cuda"))
        {
            continue;
        }
        for args in commands(backend, dir.path()) {
            let err = failed(dyad().args(&args).output().expect("the dyad binary runs"));
            assert_eq!(
                err.trim_end(),
                format!(
                    "error: backend `{backend}`: not compiled into this binary; rebuild with `cargo build --release --features {backend}`"
                ),
                "dyad {}",
                args.join(" ")
            );
        }
        assert!(
            !dir.path().join("run").exists(),
            "train created its run folder first"
        );
    }
}
