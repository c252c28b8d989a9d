//! Evaluation units: what one generation is (a clip, and for the interaction task the
//! generated person), its name, and the result file that makes a run resumable.

use std::path::{Path, PathBuf};

use dyad_runtime::GenerationOptions;
use serde::{Deserialize, Serialize};

use super::EvalTask;
use crate::reference::GtClip;
use crate::score::ClipScores;

/// `<seed-dir>/<unit>.result.json`: one generated unit's scores and timing.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitResult {
    pub seed: u64,
    pub name: String,
    /// Frames generated (of the generated persons' clip).
    pub frames: usize,
    /// Compute time of all windows, milliseconds.
    pub compute_ms: f64,
    /// Backend and threads the runtime reported.
    pub backend: String,
    pub threads: usize,
    /// The trajectory blending weight it was generated with (files written before the key
    /// existed were generated with the default).
    #[serde(default = "default_alpha")]
    pub alpha: f32,
    /// The guidance gamma it was generated with, when `--gamma` was given (files without the
    /// key used the model's default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f32>,
    /// The speech guidance it was generated with, when `--speech-gamma` was given (files
    /// without the key used the model's default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speech_gamma: Option<f32>,
    /// The personal space it was generated with, metres (files without the key: the default).
    #[serde(default = "default_min_distance")]
    pub min_distance: f64,
    /// The leash radius it was generated with, metres (files without the key: the default).
    #[serde(default = "default_leash")]
    pub leash: f64,
    /// The path seam frames it was generated with (files without the key were generated
    /// before it existed, without one: 0).
    #[serde(default)]
    pub path_seam: usize,
    /// The dead-blending frames it was generated with (files without the key: the default).
    #[serde(default = "default_blend_frames")]
    pub blend_frames: usize,
    /// How the seam was blended (files without the key: dead blending).
    #[serde(default)]
    pub seam_mode: dyad_runtime::SeamMode,
    /// Whether the floor guard was on (files without the key were made before it existed:
    /// off).
    #[serde(default)]
    pub floor_guard: bool,
    pub scores: ClipScores,
}

impl UnitResult {
    /// Whether the unit was generated with `options`' runtime settings (otherwise it is
    /// generated again).
    pub(super) fn made_with(&self, options: &super::EvalOptions) -> bool {
        (self.alpha, self.gamma, self.min_distance)
            == (options.alpha, options.gamma, options.min_distance)
            && self.speech_gamma == options.speech_gamma
            && (self.leash, self.path_seam) == (options.leash, options.path_seam)
            && (self.blend_frames, self.seam_mode) == (options.blend_frames, options.seam_mode)
            && self.floor_guard == options.floor_guard
    }
}

fn default_alpha() -> f32 {
    GenerationOptions::default().alpha
}

fn default_min_distance() -> f64 {
    GenerationOptions::default().min_distance
}

/// Files without the key were made with the dead blending of 8 frames (the seam's mode key
/// came with it).
fn default_blend_frames() -> usize {
    dyad_runtime::SeamMode::Dead.default_frames()
}

fn default_leash() -> f64 {
    GenerationOptions::default().leash
}

/// One evaluation unit: a clip and, for the interaction task, the generated person.
pub(super) struct Unit<'a> {
    pub(super) name: String,
    pub(super) clip: &'a GtClip,
    pub(super) generated: Option<usize>,
}

pub(super) fn units(clips: &[GtClip], task: EvalTask) -> Vec<Unit<'_>> {
    clips
        .iter()
        .flat_map(|clip| match task {
            EvalTask::TwoPerson => vec![Unit {
                name: clip.name.clone(),
                clip,
                generated: None,
            }],
            // The speaker is person A; its stand-in partner is given (see `EvalTask::Single`).
            EvalTask::Single => vec![Unit {
                name: clip.name.clone(),
                clip,
                generated: Some(0),
            }],
            EvalTask::Interaction => (0..2)
                .map(|g| Unit {
                    name: format!("{}-gen-{}", clip.name, ["a", "b"][g]),
                    clip,
                    generated: Some(g),
                })
                .collect(),
        })
        .collect()
}

/// The role of an interaction unit from its name (`-gen-a` / `-gen-b`).
pub(super) fn generated_person(name: &str) -> Option<usize> {
    if name.ends_with("-gen-a") {
        Some(0)
    } else if name.ends_with("-gen-b") {
        Some(1)
    } else {
        None
    }
}

pub(super) fn result_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}.result.json"))
}

pub(super) fn read_unit(path: &Path) -> Option<UnitResult> {
    serde_json::from_slice(&std::fs::read(path).ok()?).ok()
}
