//! # dyad-synth — the synthetic two-person dataset (`dyad synth`, SPEC 3.3), without Burn
//!
//! A deterministic generator that writes a small set in the real InterAct and BEAT layouts,
//! with learnable structure and a ground-truth sidecar, so that the real loaders, resampling
//! and retargeting of `dyad-data` run end to end on data nobody has to download. It builds on
//! `dyad-data` (skeleton, rotations, FK, BVH, retargeting) and nothing depends on it but the
//! command line and tests. [`rigs`] holds the BEAT-like reference rig (a skeleton that really
//! differs from Mixamo) that the BEAT layout and the retargeting tests use.
//!
//! Data flow per clip, from a [`config::SynthConfig`] ([`config`]: sizes, seed, interaction
//! kinds; `dyad synth --config`): [`script`] (who says which syllable when; turn-taking, pauses,
//! backchannels, listener nods) and [`scene`] (phases, root paths in a shared world frame,
//! scripted interactions) -> [`speech`] (speech-like audio from the syllables) and
//! [`gesture`] (beat strokes on the own onsets, a beat every 0.27 s or more, the hands
//! swaying open over a phrase), [`head`] (the speaker's head and torso bobbing on the
//! strokes, listener nods, the upper body turning towards whoever speaks), [`gait`] (foot placement), [`interaction`] (hand targets meeting between the
//! persons) -> [`body`] (two-bone [`ik`] in world space, back to local rotations on the
//! 65-joint rig) -> [`clip`] -> [`writer`] (BVH, WAV, BEAT retargeting, split CSV) and
//! [`truth`] (the `synth_truth.json` sidecar).
//!
//! Couplings you can measure (generator version 2, [`GENERATOR_VERSION`], issue 22): on the
//! evaluator's own quality battery (`docs/metrics.md`) the ground truth of the default set's
//! test split shows a speak/listen hand-speed ratio of about 2.5, BA_gain about 0.12, the
//! listener facing the speaker on about 77 % of one-speaker frames and a turn response (the
//! listener's upper body turning to a new speaker within 1 s). Every set records its version in
//! the sidecar and every cache prepared from it in its header; data of another version is
//! refused with one line (`dyad_data::dataset::prepare::check_synth_generator`).
//!
//! Determinism: every random choice comes from a ChaCha8 stream seeded with the config's
//! seed and a stream id naming what it drives ([`stream`]); nothing iterates a hash map; the
//! same config gives the same bytes.
//!
//! ```no_run
//! use dyad_synth::{SynthConfig, generate};
//! let cfg = SynthConfig { pairs: 1, beat_clips: 1, ..SynthConfig::default() };
//! let truth = generate(&cfg, std::path::Path::new("/tmp/synth"), &mut |line| eprintln!("{line}")).unwrap();
//! assert_eq!(truth.conversations.len(), 1);
//! ```

pub mod body;
pub mod clip;
pub mod config;
pub mod gait;
pub mod gesture;
pub mod head;
pub mod ik;
pub mod interaction;
pub mod rigs;
pub mod scene;
pub mod script;
pub mod speech;
pub mod truth;
pub mod writer;

pub use config::{InteractionKind, SynthConfig};
pub use truth::{BeatTruth, ConversationTruth, EventTruth, PersonTruth, SynthTruth};
pub use writer::{BEAT_FPS, INTERACT_FPS, SIDECAR, generate};

/// The generator version this crate makes, written into every sidecar
/// ([`SynthTruth::generator`]) and checked by `dyad prepare` and every cache opening
/// (`dyad_data::dataset::SYNTH_GENERATOR_VERSION`, the one definition).
pub const GENERATOR_VERSION: u32 = dyad_data::dataset::SYNTH_GENERATOR_VERSION;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

/// Why a synthetic set could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("synth config `{key}`: {message}")]
    Config { key: String, message: String },
    #[error(
        "output directory {path} is not empty and holds no synthetic set (no synth_truth.json); \
         choose a new or empty directory"
    )]
    NotEmpty { path: PathBuf },
    #[error("cannot {action} {path}: {source}")]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Bvh(#[from] dyad_data::bvh::BvhError),
    #[error("{path} is not a synthetic-set sidecar: {message}")]
    Sidecar { path: PathBuf, message: String },
    #[error("cannot write {path}: {message}")]
    Wav { path: PathBuf, message: String },
    #[error("generated motion is invalid (a generator bug): {0}")]
    Motion(#[from] dyad_data::motion::MotionError),
    #[error("retargeting onto the BEAT rig failed (a generator bug): {0}")]
    Retarget(#[from] dyad_data::retarget::RetargetError),
}

/// The RNG stream for `domain` (what it drives), `clip` and `person`: ChaCha8 seeded with
/// `seed`, on stream `domain << 48 | clip << 8 | person`.
pub fn stream(seed: u64, domain: u64, clip: u64, person: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((domain << 48) | ((clip & 0xff_ffff_ffff) << 8) | (person & 0xff));
    rng
}
