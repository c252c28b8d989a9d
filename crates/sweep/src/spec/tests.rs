//! Tests of the sweep file and its expansion, on files in temp dirs.

use std::path::{Path, PathBuf};

use super::*;

/// A temp dir with `base.toml`, `ablations/wo_sct.toml` and `sweeps/` (where sweep files go).
fn tree() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::create_dir_all(dir.path().join("sweeps")).expect("mkdir");
    std::fs::create_dir_all(dir.path().join("ablations")).expect("mkdir");
    std::fs::write(dir.path().join("base.toml"), "# base\n").expect("write");
    std::fs::write(dir.path().join("paper.toml"), "# paper\n").expect("write");
    std::fs::write(dir.path().join("ablations/no_beat.toml"), "# no beat\n").expect("write");
    std::fs::write(dir.path().join("ablations/wo_sct.toml"), "# sct\n").expect("write");
    dir
}

fn load(dir: &Path, text: &str) -> Result<SweepSpec, SweepError> {
    let path = dir.join("sweeps/s.toml");
    std::fs::write(&path, text).expect("write sweep file");
    SweepSpec::load(&path)
}

fn names(sweep: &Sweep) -> Vec<&str> {
    sweep.runs.iter().map(|r| r.name.as_str()).collect()
}

const EXAMPLE: &str = r#"
name = "ablation"
base = "../base.toml"
out = "OUT"
set = ["train.max_steps=20000"]

[grid]
"train.lr" = [1e-4, 5e-4]
"model.transformer.d_model" = [256, 512]

[[runs]]
name = "full"
[[runs]]
name = "wo_ref_mot"
set = ["model.partner_motion=false"]
[[runs]]
name = "wo_sct"
config = "../ablations/wo_sct.toml"
"#;

#[test]
fn runs_cross_grid_points_in_file_order() {
    let dir = tree();
    let spec = load(dir.path(), &EXAMPLE.replace("OUT", "o")).expect("valid sweep");
    assert_eq!(spec.grid_points(), 4);
    let sweep = spec.expand().expect("expands");
    assert_eq!(sweep.dir, PathBuf::from("o/ablation"));
    let points = [
        "lr1e-4_d_model256",
        "lr1e-4_d_model512",
        "lr5e-4_d_model256",
        "lr5e-4_d_model512",
    ];
    let expected: Vec<String> = ["full", "wo_ref_mot", "wo_sct"]
        .iter()
        .flat_map(|r| points.iter().map(move |p| format!("{r}-{p}")))
        .collect();
    assert_eq!(names(&sweep), expected);

    let base = dir.path().join("base.toml").canonicalize().expect("exists");
    let sct = dir
        .path()
        .join("ablations/wo_sct.toml")
        .canonicalize()
        .expect("exists");
    let run = &sweep.runs[5]; // wo_ref_mot, lr1e-4, d_model 512
    assert_eq!(run.name, "wo_ref_mot-lr1e-4_d_model512");
    assert_eq!(run.config, base);
    assert_eq!(
        run.overrides,
        [
            "train.max_steps=20000",
            "model.partner_motion=false",
            "train.lr=0.0001",
            "model.transformer.d_model=512"
        ]
    );
    assert_eq!(
        run.run_dir,
        PathBuf::from("o/ablation/wo_ref_mot-lr1e-4_d_model512")
    );
    assert!(sweep.runs[8..].iter().all(|r| r.config == sct));
    assert!(sweep.runs[..8].iter().all(|r| r.config == base));
}

#[test]
fn grid_order_is_the_file_order_not_the_alphabet() {
    let dir = tree();
    let text = "name = \"g\"\nbase = \"../base.toml\"\n[grid]\n\"z.b\" = [1, 2]\n\"a.c\" = [\"x\", true]\n";
    let sweep = load(dir.path(), text)
        .expect("valid")
        .expand()
        .expect("expands");
    assert_eq!(
        names(&sweep),
        ["b1_c-x", "b1_c-true", "b2_c-x", "b2_c-true"]
    );
    assert_eq!(sweep.runs[1].overrides, ["z.b=1", "a.c=true"]);
    assert_eq!(sweep.runs[0].overrides, ["z.b=1", "a.c=\"x\""]);
    assert_eq!(sweep.dir, PathBuf::from(DEFAULT_OUT).join("g"));
}

#[test]
fn runs_without_grid_and_grid_without_runs() {
    let dir = tree();
    let text = "name = \"r\"\nbase = \"../base.toml\"\n[[runs]]\nname = \"a\"\n[[runs]]\nname = \"b\"\nset = [\"x.y=1\"]\n";
    let sweep = load(dir.path(), text)
        .expect("valid")
        .expand()
        .expect("expands");
    assert_eq!(names(&sweep), ["a", "b"]);
    assert!(sweep.runs[0].overrides.is_empty());
    assert_eq!(sweep.runs[1].overrides, ["x.y=1"]);
    // Only explicit configs: no base needed.
    let text = "name = \"c\"\n[[runs]]\nname = \"a\"\nconfig = \"../base.toml\"\n";
    assert_eq!(
        names(
            &load(dir.path(), text)
                .expect("valid")
                .expand()
                .expect("expands")
        ),
        ["a"]
    );
}

/// Each bad file and a piece its error message must contain (the key, and the file).
#[test]
fn bad_sweep_files_fail_naming_the_key() {
    let dir = tree();
    let cases: &[(&str, &str)] = &[
        (
            "name = \"a\"\nbase = \"../base.toml\"\nbsae = 1\n[[runs]]\nname = \"x\"\n",
            "bsae",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[[runs]]\nname = \"x\"\nsett = []\n",
            "sett",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[slurm]\nmaxparallel = 2\n[[runs]]\nname = \"x\"\n",
            "maxparallel",
        ),
        ("name = \"a\"\nbase = \"../base.toml\"\n", "no runs"),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[grid]\n\"t.lr\" = []\n",
            "grid.\"t.lr\"",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[grid]\n\"t.lr\" = 0.1\n",
            "must be an array",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[grid]\n\"t lr\" = [1]\n",
            "dotted config key",
        ),
        (
            "name = \"a b\"\nbase = \"../base.toml\"\n[[runs]]\nname = \"x\"\n",
            "`name`",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[[runs]]\nname = \"../x\"\n",
            "runs[0].name",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[[runs]]\nname = \"x\"\n[[runs]]\nname = \"x\"\n",
            "named `x`",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[[runs]]\nname = \"x\"\nset = [\"lr 1\"]\n",
            "runs[0].set[0]",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\nset = [\"t.lr=\"]\n[[runs]]\nname = \"x\"\n",
            "set[0]",
        ),
        ("name = \"a\"\n[[runs]]\nname = \"x\"\n", "runs[0]"),
        ("name = \"a\"\n[grid]\n\"t.lr\" = [1]\n", "`base`"),
        (
            "name = \"a\"\nbase = \"../base.toml\"\nset = [\"t.lr=1\"]\n[grid]\n\"t.lr\" = [1, 2]\n",
            "varies",
        ),
        (
            "name = \"a\"\nbase = \"../base.toml\"\n[[runs]]\nname = \"x\"\nset = [\"t.lr = 1\"]\n[grid]\n\"t.lr\" = [2]\n",
            "runs[0].set",
        ),
        ("name = 3\n", "name"),
        ("name = \"a\"\nbase = \"../base.toml\"\n[[runs]\n", "s.toml"),
    ];
    for (text, needle) in cases {
        let err = load(dir.path(), text).expect_err(text).to_string();
        assert!(
            err.contains(needle),
            "for {text:?}: `{err}` lacks `{needle}`"
        );
        assert!(
            err.contains("s.toml"),
            "for {text:?}: `{err}` does not name the file"
        );
    }
}

#[test]
fn expansion_errors_name_the_key_or_run() {
    let dir = tree();
    let missing = "name = \"a\"\nbase = \"../nope.toml\"\n[[runs]]\nname = \"x\"\n";
    let err = load(dir.path(), missing)
        .expect("parses")
        .expand()
        .expect_err("missing")
        .to_string();
    assert!(err.contains("`base`") && err.contains("nope.toml"), "{err}");
    let missing =
        "name = \"a\"\nbase = \"../base.toml\"\n[[runs]]\nname = \"x\"\nconfig = \"c.toml\"\n";
    let err = load(dir.path(), missing)
        .expect("parses")
        .expand()
        .expect_err("missing")
        .to_string();
    assert!(
        err.contains("runs[0].config") && err.contains("c.toml"),
        "{err}"
    );
    // Explicit run `x-b1` and run `x` crossed with point `b1` collide.
    let clash = "name = \"a\"\nbase = \"../base.toml\"\n[grid]\n\"z.b\" = [1]\n[[runs]]\nname = \"x\"\n[[runs]]\nname = \"x-b1\"\n";
    let ok = load(dir.path(), clash)
        .expect("parses")
        .expand()
        .expect("no clash: x-b1-b1");
    assert_eq!(names(&ok), ["x-b1", "x-b1-b1"]);
    let clash = "name = \"a\"\nbase = \"../base.toml\"\n[grid]\n\"z.b\" = [1, 1.0]\n";
    let err = load(dir.path(), clash)
        .expect("parses")
        .expand()
        .expect_err("clash")
        .to_string();
    assert!(err.contains("named `b1`"), "{err}");
    let long = format!("name = \"a\"\nbase = \"../base.toml\"\n[grid]\n{}", {
        let keys: Vec<String> = (0..12)
            .map(|i| format!("\"k.key_number_{i}\" = [1234567]\n"))
            .collect();
        keys.concat()
    });
    let huge = "name = \"a\"\nbase = \"../base.toml\"\n[grid]\n\"a.x\" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]\n\"a.y\" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n\"a.z\" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n\"a.w\" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n";
    let err = load(dir.path(), huge).expect_err("too many").to_string();
    assert!(err.contains("more than 10000 runs"), "{err}");
    let err = load(dir.path(), &long)
        .expect("parses")
        .expand()
        .expect_err("too long")
        .to_string();
    assert!(err.contains("`grid`") && err.contains("[[runs]]"), "{err}");
}

#[test]
fn missing_sweep_file_is_an_error_naming_it() {
    let err = SweepSpec::load(Path::new("/no/such/sweep.toml"))
        .expect_err("absent")
        .to_string();
    assert!(err.contains("/no/such/sweep.toml"), "{err}");
}

/// The sweep files shipped in `experiments/sweeps/` (workspace root when this module lives
/// in `crates/train`, the crate root in the scratch crate it was written in), expanded next
/// to a stand-in `base.toml` so that the test checks the sweep files alone.
fn shipped(name: &str) -> (tempfile::TempDir, SweepSpec) {
    let root = env!("CARGO_MANIFEST_DIR");
    let candidates = [
        format!("{root}/../../experiments/sweeps/{name}"),
        format!("{root}/experiments/sweeps/{name}"),
    ];
    let source = candidates
        .iter()
        .find(|p| Path::new(p).exists())
        .unwrap_or_else(|| panic!("{name} not found at {candidates:?}"));
    let text = std::fs::read_to_string(source).expect("readable sweep file");
    let dir = tree();
    let spec = load(dir.path(), &text).unwrap_or_else(|e| panic!("{name}: {e}"));
    (dir, spec)
}

#[test]
fn the_ablation_sweep_is_table_5_on_the_paper_config() {
    let (dir, spec) = shipped("ablation.toml");
    assert_eq!(spec.base, Some(dir.path().join("sweeps/../paper.toml")));
    let sweep = spec.expand().expect("expands");
    let rows: Vec<(&str, Vec<&str>)> = sweep
        .runs
        .iter()
        .map(|r| {
            (
                r.name.as_str(),
                r.overrides.iter().map(String::as_str).collect(),
            )
        })
        .collect();
    let expected: Vec<(&str, Vec<&str>)> = vec![
        ("full", vec![]),
        ("wo_ref_mot", vec!["model.partner_motion=false"]),
        ("wo_traj", vec!["model.trajectory=false"]),
        ("wo_sct", vec!["model.condition_tokens=\"merged\""]),
        ("wo_partner_speech", vec!["model.partner_speech=false"]),
        ("wo_alt_norm", vec!["data.window.normalisation=\"self\""]),
        ("no_beat", vec![]),
    ];
    assert_eq!(rows, expected);
    assert_eq!(spec.slurm.max_parallel, Some(6));
}

#[test]
fn the_lr_width_sweep_is_a_three_by_two_grid() {
    let (_dir, spec) = shipped("lr_width.toml");
    let sweep = spec.expand().expect("expands");
    assert_eq!(
        names(&sweep),
        [
            "lr1e-4_d_model256",
            "lr1e-4_d_model512",
            "lr5e-4_d_model256",
            "lr5e-4_d_model512",
            "lr1e-3_d_model256",
            "lr1e-3_d_model512"
        ]
    );
    assert_eq!(
        sweep.runs[4].overrides,
        [
            "train.max_steps=20000",
            "train.lr=0.001",
            "model.transformer.d_model=256"
        ]
    );
}
