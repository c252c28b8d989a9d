//! `dyad eval` as a library call: generate a whole test split with the runtime as the paper
//! evaluates, score it, and write the results file.
//!
//! Data flow, per evaluation unit (a clip of the split; for [`EvalTask::Interaction`] a clip
//! and which person is generated) and per seed `0..R`:
//! 1. start = the T-pose repeated P times at each person's ground-truth first-frame root
//!    position and facing ([`crate::reference::GtClip::placements`], `Start::Rest`);
//!    trajectories from the trajectory model on audio only (targets masked, activity = the
//!    ground-truth clip's own level, [`dyad_runtime::rows::activity_level`], as a user who
//!    wants that conversation would set it); the
//!    clip's two WAVs as the voices. Interaction: the partner's ground-truth rows are given
//!    (`GenerationOptions::given`). Without audio ([`AudioOff`]): a motion model with an
//!    own-speech null token (trained with `train.speech_mask_probability > 0`) gets both speech
//!    groups replaced by their null tokens (`GenerationOptions::speech_masked`, the paper's
//!    null speech tokens), so no voice reaches it; a model without one (every checkpoint
//!    before issue 12) gets both voices replaced by silence of the same length, an
//!    approximation. In both cases the trajectory model, which has no speech null token,
//!    hears silence.
//! 2. the generated pair is written in the `dyad metrics` layout to `<out>/seed-<k>/<unit>.
//!    {a,b}.{bvh,wav}` (each person with the speech that belongs to it, at 16 kHz), the ground
//!    truth to `<out>/reference/<unit>.{a,b}.{bvh,wav}`;
//! 3. the unit is scored from those files ([`crate::files::load_pair`], the reader of
//!    `dyad metrics`) and `<out>/seed-<k>/<unit>.result.json` records its scores and timing. A
//!    unit whose four files and result file exist is not generated again (resumable).
//!
//!
//! Single (`EvalTask::Single`, Table 2): the single-person clips of the split; the speaker is
//! person A, generated from its own speech with its partner groups masked, standing at its
//! first-frame placement; the generator's person B is a silent T-pose stand-in it never sees.
//! Files are `<unit>.{bvh,wav}` (the single-person layout of `dyad metrics`), so `dyad
//! metrics` on a seed directory reproduces every number.
//!
//! The sequence-level baselines (LDA-single, LDA-dual: `model.architecture` in the
//! checkpoint's manifest) replace step 1 by one diffusion over each clip's frames from the
//! clip's speech only ([`dyad_runtime::generate_sequence`]), placed at the same ground-truth
//! first-frame positions and facings; steps 2 and 3 are the same.
//!
//! Finally each seed directory is read with [`crate::files::load_dir`] and scored against the
//! reference directory with [`score_sets`] — exactly what `dyad metrics --reference
//! <out>/reference --generated <out>/seed-<k>` computes — and the R [`Scores`] plus the GT row
//! (`score_sets(reference, reference)`) and Inf.Time (the runtime's per-window compute time)
//! become `<out>/results.json` ([`SystemResults`]).
//!
//! Interaction scoring: the motion-quality metrics (FPD, BA, Div, Dyn, Foot.Slid, the
//! battery's per-person figures) read only the generated person (against the same person of
//! the reference), FDD, Interaction Div and the battery's pair figures (drift, velocity
//! cosine, closeness, facing) read the pair (generated person with the given partner). `dyad metrics` on a seed directory
//! therefore reproduces the interaction task's FDD and Interaction Div, not its pooled FPD.

use std::path::{Path, PathBuf};

use dyad_data::dataset::Split;
use dyad_data::skeleton::Skeleton;
use dyad_model::Backend;
use dyad_model::stored::CheckpointChoice;
use dyad_runtime::{
    GenerationOptions, Runtime, Start, TrajectorySource, Voice, generate, generate_sequence,
};

use crate::files::{LoadOptions, load_dir, load_pair, load_single};
use crate::metric::Metric;
use crate::metrics::inference_time::InferenceTime;
use crate::positions::ClipSample;
use crate::reference::{
    load_singles, load_split, pair_exists, single_exists, write_pair, write_reference, write_single,
};
use crate::results::{ResultsError, SystemResults, Task};
use crate::score::{ScoreConfig, Scores, score_sets};

mod audio_off;
mod unit;
pub use audio_off::AudioOff;
use audio_off::silent;
pub use unit::UnitResult;
use unit::{Unit, generated_person, read_unit, result_path, units};

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Runtime(#[from] dyad_runtime::RuntimeError),
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error("{0}")]
    Data(String),
    #[error("{0}")]
    Input(String),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Which evaluation to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvalTask {
    /// Both persons generated from both speeches (paper Tables 3 and 5).
    TwoPerson,
    /// One person generated, the partner's ground truth given, both directions (Table 4).
    Interaction,
    /// Single-person clips (BEAT layout; paper Table 2): the speaker generated from its own
    /// speech, its partner groups masked (null tokens), standing at its ground-truth
    /// first-frame placement (the trajectory model is a two-person model and BEAT speakers
    /// stand); the stand-in partner the generator needs is a silent T-pose it never sees.
    Single,
}

/// Everything `dyad eval` takes.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// A bundle, run folder or checkpoint folder.
    pub model: PathBuf,
    pub checkpoint: CheckpointChoice,
    /// Where the models generate (`--backend`; Flex unless a GPU backend is compiled in).
    pub backend: Backend,
    /// A prepared cache (`dyad prepare`).
    pub data: PathBuf,
    pub split: Split,
    /// Seeds `0..replications`.
    pub replications: u64,
    pub task: EvalTask,
    /// Interaction only: whether the model hears the speech (false = silence for both).
    pub audio: bool,
    /// Trajectory blending weight (SPEC 6; 1 = Table 5's "w/o blending"; other rows: 0.5).
    pub alpha: f32,
    /// Classifier-free guidance gamma over the partner; `None`: the model's default.
    pub gamma: Option<f32>,
    /// Guidance over the own speech; `None`: the model's default (`dyad_model::guidance`).
    pub speech_gamma: Option<f32>,
    /// Personal space of the control paths, metres (0 = off; `dyad_runtime::pair`, dyad's
    /// addition, not in the paper). [`GenerationOptions`]' default is what `dyad eval` uses.
    pub min_distance: f64,
    /// Leash radius about the start midpoint, metres (0 = off; `dyad_runtime::pair`).
    pub leash: f64,
    /// Path seam frames (0 = off; `dyad_runtime::path_seam`, dyad's addition).
    pub path_seam: usize,
    /// Dead-blending frames at each window seam (0 = off; `dyad_runtime::DeadBlend`).
    pub blend_frames: usize,
    /// How the seam is blended (`dyad_runtime::SeamMode`).
    pub seam_mode: dyad_runtime::SeamMode,
    /// The floor guard (`dyad_runtime::floor`).
    pub floor_guard: bool,
    pub output: PathBuf,
}

/// What the evaluation reports while it runs.
#[derive(Debug, Clone, Copy)]
pub enum EvalProgress<'a> {
    /// `units` (unit, seed) pairs in all, `to_generate` of them not done yet.
    Plan { units: usize, to_generate: usize },
    /// Unit `index` of `units` starts (`reused`: its files and result exist).
    Unit {
        index: usize,
        seed: u64,
        name: &'a str,
        reused: bool,
    },
    /// Frames generated of the current unit.
    Frames { done: usize, total: usize },
    /// Scoring a directory.
    Scoring { what: &'a str },
}

/// What [`evaluate`] did.
#[derive(Debug, Clone)]
pub struct EvalSummary {
    pub results: SystemResults,
    pub results_path: PathBuf,
    pub reference_dir: PathBuf,
    pub seed_dirs: Vec<PathBuf>,
    /// Units generated now / found done.
    pub generated: usize,
    pub reused: usize,
    /// Interaction without audio: how the audio was switched off; `None` with audio.
    pub audio_off: Option<AudioOff>,
}

/// Scores `generated` against `reference` as the task defines (module docs).
fn score_task(
    rig: &Skeleton,
    reference: &[ClipSample],
    generated: &[ClipSample],
    task: EvalTask,
) -> Scores {
    let config = ScoreConfig::default();
    let pair_scores = score_sets(rig, reference, generated, &config);
    // Single-person files hold only the speaker: every metric reads it alone.
    if task != EvalTask::Interaction {
        return pair_scores;
    }
    let own = |clips: &[ClipSample]| -> Vec<ClipSample> {
        clips
            .iter()
            .filter_map(|c| {
                let g = generated_person(&c.name)?;
                Some(ClipSample {
                    name: c.name.clone(),
                    persons: vec![c.persons.get(g)?.clone()],
                })
            })
            .collect()
    };
    let mut quality = score_sets(rig, &own(reference), &own(generated), &config);
    let pair_metrics = [Metric::Fdd, Metric::InteractionDiv]
        .into_iter()
        .chain(crate::metrics::quality::PAIR_FIGURES);
    for m in pair_metrics {
        quality.skipped.remove(&m);
        match pair_scores.metrics.get(&m) {
            Some(v) => {
                quality.metrics.insert(m, *v);
            }
            None => {
                let why = pair_scores.skipped.get(&m).cloned().unwrap_or_default();
                quality.skipped.insert(m, why);
            }
        }
    }
    for (q, p) in quality.clips.iter_mut().zip(&pair_scores.clips) {
        for m in std::iter::once(Metric::Fdd).chain(crate::metrics::quality::PAIR_FIGURES) {
            q.metrics.remove(&m);
            if let Some(v) = p.metrics.get(&m) {
                q.metrics.insert(m, *v);
            }
        }
        q.persons = p.persons;
    }
    quality
}

/// Whether the model is a sequence-level baseline (LDA-single / LDA-dual), which generates
/// whole clips instead of running the auto-regressive runtime (dispatch on the architecture
/// stored in the checkpoint's manifest).
fn is_sequence(runtime: &Runtime) -> bool {
    runtime
        .models
        .motion
        .as_ref()
        .is_some_and(|m| m.config.architecture.is_sequence())
}

/// Generates, writes and scores one unit.
fn run_unit(
    runtime: &Runtime,
    unit: &Unit<'_>,
    seed: u64,
    options: &EvalOptions,
    dirs: (&Path, &Path),
    fps: f64,
    progress: &mut dyn FnMut(EvalProgress<'_>),
) -> Result<UnitResult, EvalError> {
    let (reference, out) = dirs;
    let rig = Skeleton::mixamo();
    let clip = unit.clip;
    let single = options.task == EvalTask::Single;
    let mut voices = [Voice::read(&clip.wavs[0])?, Voice::read(&clip.wavs[1])?];
    if unit.generated.is_some() && !options.audio {
        voices = [silent(&voices[0]), silent(&voices[1])];
    }
    if single {
        voices[1] = silent(&voices[0]);
    }
    let mut given: [Option<Vec<Vec<f32>>>; 2] = [None, None];
    if let Some(g) = unit.generated {
        given[1 - g] = Some(clip.rows[1 - g].clone());
    }
    let mask_speech = unit.generated.is_some()
        && !options.audio
        && runtime
            .models
            .motion
            .as_ref()
            .is_some_and(|m| m.has_speech_null());
    let trajectory = if single {
        // Both stand where they start (module docs of `EvalTask::Single`).
        TrajectorySource::Target {
            target: [None, None],
            speed: 1.0,
        }
    } else {
        TrajectorySource::Model {
            activity: Some(dyad_runtime::rows::activity_level(
                &rig,
                &[&clip.rows[0], &clip.rows[1]],
                fps,
            )),
            target: [None, None],
        }
    };
    let mut frames = |d, t| progress(EvalProgress::Frames { done: d, total: t });
    let generated = if is_sequence(runtime) {
        // The LDA baselines: each clip in one diffusion over all its frames, placed at the
        // ground truth's first-frame positions and facings (dyad_runtime::sequence).
        generate_sequence(
            runtime,
            [&voices[0], &voices[1]],
            clip.placements(&rig),
            seed,
            &mut frames,
        )?
    } else {
        let generation = GenerationOptions {
            seed,
            speech_masked: [mask_speech; 2],
            trajectory,
            start: Start::Rest(clip.placements(&rig)),
            given,
            alpha: options.alpha,
            gamma: options.gamma,
            speech_gamma: options.speech_gamma,
            min_distance: options.min_distance,
            leash: options.leash,
            path_seam: options.path_seam,
            blend_frames: options.blend_frames,
            seam_mode: options.seam_mode,
            floor_guard: options.floor_guard,
            partner_masked: [single, false],
            ..GenerationOptions::default()
        };
        generate(runtime, [&voices[0], &voices[1]], &generation, &mut frames)?
    };
    if single {
        write_single(out, &unit.name, &generated.frames[0], &clip.wavs[0], fps)?;
    } else {
        write_pair(
            out,
            &unit.name,
            [&generated.frames[0], &generated.frames[1]],
            [&clip.wavs[0], &clip.wavs[1]],
            fps,
        )?;
    }
    let load = |dir: &Path| {
        let read = if single { load_single } else { load_pair };
        read(dir, &unit.name, &LoadOptions::default(), &rig).map_err(|p| {
            EvalError::Data(format!("reading back {}: {}", p.path.display(), p.reason))
        })
    };
    let scores = score_task(&rig, &[load(reference)?], &[load(out)?], options.task);
    let result =
        UnitResult {
            seed,
            name: unit.name.clone(),
            frames: generated.frames[0].len(),
            compute_ms: generated
                .timings
                .iter()
                .map(|t| t.compute_seconds)
                .sum::<f64>()
                * 1e3,
            backend: generated.latency.backend.clone(),
            threads: generated.latency.threads,
            alpha: options.alpha,
            gamma: options.gamma,
            speech_gamma: options.speech_gamma,
            min_distance: options.min_distance,
            leash: options.leash,
            path_seam: options.path_seam,
            blend_frames: options.blend_frames,
            seam_mode: options.seam_mode,
            floor_guard: options.floor_guard,
            scores: scores.clips.into_iter().next().ok_or_else(|| {
                EvalError::Data(format!("clip {} could not be scored", unit.name))
            })?,
        };
    let path = result_path(out, &unit.name);
    let json = serde_json::to_vec_pretty(&result).expect("unit results serialise");
    dyad_fs::atomic::write_atomic(&path, &json).map_err(|source| EvalError::Write {
        path: path.clone(),
        source,
    })?;
    Ok(result)
}

/// Reads a directory's clips, keeping only `names` (stale clips of earlier runs are ignored).
fn load_set(dir: &Path, names: &[String], rig: &Skeleton) -> Result<Vec<ClipSample>, EvalError> {
    let set = load_dir(dir, &LoadOptions::default(), rig, &mut |_| {})
        .map_err(|e| EvalError::Data(e.to_string()))?;
    let clips: Vec<ClipSample> = set
        .clips
        .into_iter()
        .filter(|c| names.contains(&c.name))
        .collect();
    if clips.len() != names.len() {
        let problems: Vec<String> = set
            .problems
            .iter()
            .map(|p| format!("{}: {}", p.path.display(), p.reason))
            .collect();
        return Err(EvalError::Data(format!(
            "{} holds {} of the {} clips; {}",
            dir.display(),
            clips.len(),
            names.len(),
            problems.join("; ")
        )));
    }
    Ok(clips)
}

/// Scores each seed's folder and the reference itself (the ground-truth row) against the
/// reference.
fn score_replications(
    rig: &Skeleton,
    reference: &Path,
    seed_dirs: &[PathBuf],
    names: &[String],
    task: EvalTask,
    progress: &mut dyn FnMut(EvalProgress<'_>),
) -> Result<(Vec<Scores>, Scores), EvalError> {
    progress(EvalProgress::Scoring { what: "reference" });
    let reference_clips = load_set(reference, names, rig)?;
    let mut replications = Vec::new();
    for dir in seed_dirs {
        progress(EvalProgress::Scoring {
            what: &dir.display().to_string(),
        });
        let clips = load_set(dir, names, rig)?;
        replications.push(score_task(rig, &reference_clips, &clips, task));
    }
    let ground_truth = score_task(rig, &reference_clips, &reference_clips, task);
    Ok((replications, ground_truth))
}

/// The inference-time row from every unit's timing (generated now or read back).
fn inference_time(timed: &[UnitResult], backend: Backend) -> Option<InferenceTime> {
    InferenceTime::from_measurement(
        timed.iter().map(|r| r.frames).sum(),
        timed.iter().map(|r| r.compute_ms).sum(),
        timed.first().map_or("flex", |r| r.backend.as_str()),
        match backend {
            Backend::Flex => format!(
                "{} CPU thread(s)",
                timed.first().map_or(1, |r| r.threads.max(1))
            ),
            gpu => format!("one {gpu} device"),
        },
    )
}

/// The system's name in the results: the name the user gave (a run folder, bundle or
/// checkpoint), not `best`/`step-N`.
fn system_name(model: &Path) -> String {
    let named = std::fs::canonicalize(model).unwrap_or_else(|_| model.to_path_buf());
    named
        .file_name()
        .map_or_else(|| "model".to_string(), |n| n.to_string_lossy().into_owned())
}

/// Runs the whole evaluation (module docs).
pub fn evaluate(
    options: &EvalOptions,
    progress: &mut dyn FnMut(EvalProgress<'_>),
) -> Result<EvalSummary, EvalError> {
    if options.replications == 0 {
        return Err(EvalError::Input(
            "--replications 0: evaluate at least one seed (the paper uses 5)".into(),
        ));
    }
    let rig = Skeleton::mixamo();
    let single = options.task == EvalTask::Single;
    let (clips, fps) = if single {
        load_singles(&options.data, options.split)?
    } else {
        load_split(&options.data, options.split)?
    };
    let runtime = Runtime::open_on(&options.model, options.checkpoint, options.backend)?;
    if is_sequence(&runtime) && options.task == EvalTask::Interaction {
        return Err(EvalError::Input(format!(
            "{} is a sequence-level baseline: it cannot be given the partner's motion, so it has no interaction task (use --task two-person)",
            options.model.display()
        )));
    }
    let units = units(&clips, options.task);
    let names: Vec<String> = units.iter().map(|u| u.name.clone()).collect();
    let reference = options.output.join("reference");
    for u in &units {
        write_reference(&reference, &u.name, u.clip, fps, single)?;
    }
    let seeds: Vec<u64> = (0..options.replications).collect();
    let seed_dirs: Vec<PathBuf> = seeds
        .iter()
        .map(|k| options.output.join(format!("seed-{k}")))
        .collect();
    // A unit generated with other settings is not done: it is generated again.
    let done = |dir: &Path, name: &str| {
        let exists = if single { single_exists } else { pair_exists };
        exists(dir, name)
            .then(|| read_unit(&result_path(dir, name)))
            .flatten()
            .filter(|r| r.made_with(options))
    };
    let to_generate = seed_dirs
        .iter()
        .flat_map(|d| names.iter().map(move |n| (d, n)))
        .filter(|(d, n)| done(d, n).is_none())
        .count();
    let total = units.len() * seeds.len();
    progress(EvalProgress::Plan {
        units: total,
        to_generate,
    });
    let (mut generated, mut reused) = (0, 0);
    let mut timed: Vec<UnitResult> = Vec::new();
    let mut index = 0;
    for (&seed, dir) in seeds.iter().zip(&seed_dirs) {
        for unit in &units {
            let existing = done(dir, &unit.name).filter(|r| r.seed == seed);
            progress(EvalProgress::Unit {
                index,
                seed,
                name: &unit.name,
                reused: existing.is_some(),
            });
            index += 1;
            let result = match existing {
                Some(r) => {
                    reused += 1;
                    r
                }
                None => {
                    generated += 1;
                    run_unit(
                        &runtime,
                        unit,
                        seed,
                        options,
                        (&reference, dir),
                        fps,
                        progress,
                    )?
                }
            };
            timed.push(result);
        }
    }

    let (replications, ground_truth) =
        score_replications(&rig, &reference, &seed_dirs, &names, options.task, progress)?;
    let inference_time = inference_time(&timed, options.backend);
    let system = system_name(&options.model);
    let task = match options.task {
        EvalTask::TwoPerson => Task::TwoPerson,
        EvalTask::Interaction => Task::Interaction,
        EvalTask::Single => Task::Single,
    };
    let results = SystemResults::from_replications(
        system,
        task,
        options.split.as_str(),
        &seeds,
        &replications,
        Some(&ground_truth),
        inference_time,
    )?;
    let results_path = options.output.join("results.json");
    results.write(&results_path)?;
    Ok(EvalSummary {
        results,
        results_path,
        reference_dir: reference,
        seed_dirs,
        generated,
        reused,
        audio_off: (options.task == EvalTask::Interaction && !options.audio).then(|| {
            if runtime
                .models
                .motion
                .as_ref()
                .is_some_and(|m| m.has_speech_null())
            {
                AudioOff::NullTokens
            } else {
                AudioOff::Silence
            }
        }),
    })
}

#[cfg(test)]
mod tests;
