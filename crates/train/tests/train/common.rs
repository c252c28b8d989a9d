#![allow(dead_code)] // shared by two test binaries, each using a part
//! Shared fixtures: one prepared synthetic cache per test binary, the shipped tiny config
//! pointed at it, and helpers to read weights back.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;
use dyad_data::dataset::DatasetKind;
use dyad_data::dataset::prepare::{PrepareConfig, prepare};
use dyad_synth::{SynthConfig, generate};
use dyad_train::ExperimentConfig;
use dyad_train::config::{self, ConfigSource};

/// The repository's experiments folder.
pub fn experiments() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments")
}

struct Fixture {
    _dir: tempfile::TempDir,
    cache: PathBuf,
}

static FIXTURE: OnceLock<Fixture> = OnceLock::new();

/// A prepared cache of the default synthetic dataset (made once per test binary).
pub fn cache() -> &'static Path {
    &FIXTURE
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let data = dir.path().join("synth");
            generate(&SynthConfig::default(), &data, &mut |_| {}).unwrap();
            let cache = dir.path().join("cache");
            prepare(
                DatasetKind::Synth,
                &data,
                &cache,
                &PrepareConfig::default(),
                false,
                &mut |_| {},
            )
            .unwrap();
            Fixture { _dir: dir, cache }
        })
        .cache
}

/// `experiments/tiny.toml` on the shared cache, with `extra` overrides.
pub fn tiny(extra: &[&str]) -> (ExperimentConfig, ConfigSource) {
    let path = format!("{:?}", cache().display().to_string());
    let mut overrides = vec![
        format!("data.sources.0.path={path}"),
        format!("data.sources.1.path={path}"),
    ];
    overrides.extend(extra.iter().map(|s| s.to_string()));
    config::load(&experiments().join("tiny.toml"), &overrides).unwrap()
}

struct Values(Vec<Vec<f32>>);

impl ModuleVisitor for Values {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(param.val().into_data().iter::<f32>().collect());
    }
}

/// Every float parameter's values, in visiting order.
pub fn weights<M: Module>(module: &M) -> Vec<Vec<f32>> {
    let mut v = Values(Vec::new());
    module.visit(&mut v);
    v.0
}

/// The largest absolute difference between two weight lists.
pub fn max_diff(a: &[Vec<f32>], b: &[Vec<f32>]) -> f32 {
    assert_eq!(a.len(), b.len(), "same parameter count");
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f32::max)
}
