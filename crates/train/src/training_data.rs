//! The run's data: the mixed training stream and the held-out validation sets.
//!
//! In: `[data]` of the config (prepared caches with weights, window config). Out:
//! [`TrainingData`]: a [`MixedDataset`] over the sources' training clips (SPEC 3.3 mixing;
//! each item carries its source index) and, per source, a fixed list of validation windows
//! from the held-out clips (the cache's `val` split, or `test` when it has no `val`), cut with
//! the inference normalisation and no augmentation.
//!
//! Data position: step `s` takes items `s*B .. s*B + B` of the endless sequence
//! `(epoch, index)`, `index < epoch_len`, so the position is a function of the step and a
//! resumed run reads exactly the items an uninterrupted one reads.

use std::path::PathBuf;
use std::sync::Arc;

use dyad_data::audio::extractor::FeatureConfig;
use dyad_data::dataset::prepare::{PrepareConfig, open_verified};
use dyad_data::dataset::{ClipData, FeatureStats, MixedDataset, Split, WindowDataset, WindowItem};
use dyad_model::PathStats;

use crate::config::{ClipFilter, ExperimentConfig, ModelKind, SourceConfig};
use crate::error::{Cause, TrainError};

/// Held-out windows of one source.
#[derive(Debug)]
pub struct ValidationSet {
    /// The source's name.
    pub name: String,
    /// The windows (fixed for the whole run).
    pub items: Vec<WindowItem>,
}

/// Everything the loop reads.
#[derive(Debug)]
pub struct TrainingData {
    /// The weighted mix of every source's training windows.
    pub train: MixedDataset,
    /// Source names by source index (`WindowItem::source`).
    pub sources: Vec<String>,
    /// Validation sets (sources without held-out clips have none).
    pub validation: Vec<ValidationSet>,
    /// Items per epoch.
    pub epoch_len: usize,
    /// What generation needs to know about the data (from the first source's cache).
    pub inference: DataForInference,
}

/// What the inference manifest records about the training data (SPEC 6).
#[derive(Debug, Clone)]
pub struct DataForInference {
    /// Speech features of the caches.
    pub features: FeatureConfig,
    /// Motion frame rate of the caches.
    pub fps: f64,
    /// The built-in tokenizer's codebook file (`codebook.bin`), when the first source has one.
    pub codebook: Option<Vec<u8>>,
    /// Mean activity level of the two-person training clips (0 when there are none).
    pub activity_mean: f32,
    /// Median activity level of the two-person training clips, the default of `dyad generate`
    /// (`None` when there are none). Levels are per clip ([`dyad_data::dataset::activity`]).
    pub activity_median: Option<f32>,
    /// With `model.standardise`: the feature statistics of the sources' caches, pooled over
    /// the distinct caches by frame count ([`FeatureStats::pooled`]); `None` otherwise.
    pub stats: Option<FeatureStats>,
    /// With `trajectory.standardise` (and a trained trajectory model): G_traj's path
    /// statistics over evenly spaced two-person training windows, with the pooled caches'
    /// speech statistics ([`dyad_model::path_stats`]); `None` otherwise.
    pub path_stats: Option<PathStats>,
}

/// The activity levels of `windows`' two-person clips (one per clip).
fn pair_activity(windows: &WindowDataset) -> Vec<f32> {
    windows
        .clips()
        .iter()
        .zip(windows.clip_activity())
        .filter(|(clip, _)| clip.persons.len() >= 2)
        .map(|(_, &level)| level)
        .collect()
}

/// Whether the run trains a trajectory model on standardised paths.
fn trajectory_standardised(config: &ExperimentConfig) -> bool {
    config.trajectory.standardise && config.trains(ModelKind::Trajectory)
}

/// The items of `items` whose partner is a real second person. The trajectory model learns
/// the joint paths of two people, so single-person windows (whose "partner" is the speaker
/// copied onto itself) never reach it.
pub fn paired(items: &[WindowItem]) -> Vec<WindowItem> {
    items.iter().filter(|i| i.has_partner).cloned().collect()
}

/// Where item `k` of a run's endless item sequence lives.
pub fn position(global: u64, epoch_len: usize) -> (u64, usize) {
    let len = epoch_len as u64;
    (global / len, (global % len) as usize)
}

fn select(clips: Vec<ClipData>, filter: ClipFilter) -> Vec<ClipData> {
    clips
        .into_iter()
        .filter(|c| match filter {
            ClipFilter::All => true,
            ClipFilter::Pairs => c.persons.len() == 2,
            ClipFilter::Singles => c.persons.len() == 1,
        })
        .collect()
}

fn source_error(source: &SourceConfig, message: impl Into<String>) -> TrainError {
    TrainError::Data {
        source_name: source.name.clone(),
        path: source.path.clone(),
        message: message.into(),
        cause: None,
    }
}

/// A source's error caused by the data crate's `cause` (kept as the error's source).
fn source_cause(source: &SourceConfig, cause: impl Into<Cause>) -> TrainError {
    let cause = cause.into();
    TrainError::Data {
        source_name: source.name.clone(),
        path: source.path.clone(),
        message: cause.to_string(),
        cause: Some(cause),
    }
}

/// Opens every source (verified against its data: a stale cache is refused) and cuts windows.
pub fn load(config: &ExperimentConfig) -> Result<TrainingData, TrainError> {
    let window = &config.data.window;
    let seed = config.experiment.seed;
    let mut mixed = Vec::new();
    let mut validation = Vec::new();
    let mut source_windows = Vec::new();
    let mut inference: Option<DataForInference> = None;
    let mut levels: Vec<f32> = Vec::new();
    let mut stats: Vec<(PathBuf, FeatureStats)> = Vec::new();
    for (index, source) in config.data.sources.iter().enumerate() {
        if !source.path.join("cache.json").is_file() {
            return Err(source_error(
                source,
                "no prepared cache here; run `dyad prepare <beat|interact|synth> <dataset> -o <this folder>` (or `dyad quickstart`) first",
            ));
        }
        let cache = open_verified(&source.path).map_err(|e| source_cause(source, e))?;
        let key = if config.model.standardise {
            Some("model.standardise")
        } else {
            trajectory_standardised(config).then_some("trajectory.standardise")
        };
        if let Some(key) = key {
            let Some(s) = &cache.header.stats else {
                return Err(source_error(
                    source,
                    format!(
                        "{key} is on but this cache has no feature statistics (it was prepared by a dyad before they were added); re-run `dyad prepare` for it, or set {key} = false"
                    ),
                ));
            };
            let dir = std::fs::canonicalize(&cache.dir).unwrap_or_else(|_| cache.dir.clone());
            if !stats.iter().any(|(d, _)| *d == dir) {
                stats.push((dir, s.clone()));
            }
        }
        let load = |split| {
            cache
                .load_clips(Some(split))
                .map(|c| select(c, source.clips))
                .map_err(|e| source_cause(source, e))
        };
        let train = load(Split::Train)?;
        let train = WindowDataset::new(Arc::new(train), window.clone(), index, seed);
        if train.is_empty() {
            return Err(source_error(
                source,
                format!(
                    "no training windows of {} frames (clips filter `{:?}`); use shorter windows or more data",
                    window.span(),
                    source.clips
                ),
            ));
        }
        source_windows.push(train.len());
        levels.extend(pair_activity(&train));
        if inference.is_none() {
            let prepared: PrepareConfig = serde_json::from_value(cache.header.config.clone())
                .map_err(|e| {
                    source_error(
                        source,
                        format!("the cache's preprocessing config does not parse ({e}); run `dyad prepare` again"),
                    )
                })?;
            let book = cache.dir.join("codebook.bin");
            inference = Some(DataForInference {
                features: prepared.features,
                fps: prepared.fps,
                codebook: book
                    .is_file()
                    .then(|| std::fs::read(&book))
                    .transpose()
                    .map_err(|e| {
                        source_error(source, format!("cannot read {}: {e}", book.display()))
                    })?,
                activity_mean: 0.0,
                activity_median: None,
                stats: None,
                path_stats: None,
            });
        }
        mixed.push((train, source.weight));

        let mut held_out = load(Split::Val)?;
        if held_out.is_empty() {
            held_out = load(Split::Test)?;
        }
        let held_out = WindowDataset::new(Arc::new(held_out), window.for_validation(), index, seed);
        if !held_out.is_empty() {
            let n = held_out.len().min(config.data.validation_windows);
            // Evenly spaced over the held-out windows, so short caps still cover every clip.
            let items = (0..n)
                .filter_map(|k| held_out.get_in_epoch(k * held_out.len() / n, 0))
                .collect();
            validation.push(ValidationSet {
                name: source.name.clone(),
                items,
            });
        }
    }
    if validation.is_empty() {
        return Err(TrainError::Data {
            source_name: config
                .data
                .sources
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            path: config.data.sources[0].path.clone(),
            message:
                "no held-out (val or test split) windows in any source for the validation loss"
                    .into(),
            cause: None,
        });
    }
    let epoch_len = match config.data.epoch_windows {
        0 => source_windows.iter().sum(),
        n => n,
    };
    let mut inference = inference.expect("validated: at least one source, each loaded above");
    if config.model.standardise || trajectory_standardised(config) {
        let parts: Vec<&FeatureStats> = stats.iter().map(|(_, s)| s).collect();
        let mut pooled = FeatureStats::pooled(&parts).map_err(|e| TrainError::Data {
            source_name: config.data.sources[0].name.clone(),
            path: config.data.sources[0].path.clone(),
            message: format!(
                "the caches' feature statistics cannot be used: {e}; re-run `dyad prepare`"
            ),
            cause: None,
        })?;
        // The sampled training windows, read only when a statistic needs them.
        let needs_windows = trajectory_standardised(config)
            || (config.model.standardise && config.model.standardise_root);
        let items = if needs_windows {
            crate::root_stats::sampled_windows(mixed.iter().map(|(d, _)| d))
        } else {
            Vec::new()
        };
        if trajectory_standardised(config) {
            let rows = items.iter().filter(|i| i.has_partner).flat_map(|i| {
                [
                    i.pair_trajectory_past.as_slice(),
                    i.pair_trajectory_future.as_slice(),
                ]
            });
            let path =
                PathStats::from_rows(rows, pooled.speech_mean.clone(), pooled.speech_std.clone());
            inference.path_stats = Some(path.ok_or_else(|| TrainError::Data {
                source_name: config.data.sources[0].name.clone(),
                path: config.data.sources[0].path.clone(),
                message: "trajectory.standardise is on but no source has two-person training windows to measure the paths on".into(),
                cause: None,
            })?);
        }
        if config.model.standardise {
            if config.model.standardise_root {
                crate::root_stats::standardise_root(
                    &mut pooled,
                    crate::root_stats::window_rows(&items),
                );
            }
            inference.stats = Some(pooled);
        }
    }
    if !levels.is_empty() {
        let sum: f64 = levels.iter().map(|&l| f64::from(l)).sum();
        inference.activity_mean = (sum / levels.len() as f64) as f32;
        inference.activity_median = dyad_data::dataset::activity::median(&levels);
    }
    Ok(TrainingData {
        inference,
        train: MixedDataset::new(mixed, epoch_len, seed),
        sources: config.data.sources.iter().map(|s| s.name.clone()).collect(),
        validation,
        epoch_len,
    })
}

impl TrainingData {
    /// The items of step `step` with batch size `batch`.
    pub fn batch(&self, step: u64, batch: usize) -> Vec<WindowItem> {
        let first = step * batch as u64;
        (0..batch as u64)
            .map(|k| {
                let (epoch, index) = position(first + k, self.epoch_len);
                self.train.set_epoch(epoch);
                self.train
                    .get(index)
                    .expect("index < epoch_len and the mix has sources")
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_walk_epochs() {
        assert_eq!(position(0, 10), (0, 0));
        assert_eq!(position(9, 10), (0, 9));
        assert_eq!(position(10, 10), (1, 0));
        assert_eq!(position(25, 10), (2, 5));
    }
}
