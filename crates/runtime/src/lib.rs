//! # dyad-runtime — the real-time auto-regressive two-person generator (SPEC 6)
//!
//! Depends on `dyad-model` and `dyad-data` only (never on train or eval).
//!
//! Data flow: trained models are read from a bundle, run or checkpoint folder
//! ([`Runtime::open`] on Flex, [`Runtime::open_on`] on any [`dyad_model::Backend`], through
//! [`dyad_model::stored`]; [`session`] holds the loaded [`Runtime`] with one generation's
//! [`GenerationOptions`]); two voices arrive as audio chunks in a [`TwoPersonStream`]
//! ([`stream`]: streaming resampler -> streaming feature extractor -> 29 speech values per
//! frame and person); whenever both voices cover a window, the [`Generator`] ([`generator`])
//! runs it: input trajectories ([`TrajectorySource`], [`mod@trajectory`]: the trajectory
//! model, a file, targets, or given paths) blended with each person's own extended path
//! ([`hfte`]), the two-person [`MotionStep`] ([`step`]: each person conditioned on the
//! partner's last played frames), then the first 15 of 45 frames played, dead-blended at the
//! seam ([`DeadBlend`], [`dead_blend`]). Timings per window feed the [`LatencyReport`]
//! ([`latency`]). [`generate`] ([`offline`]) is the offline form (two WAV files, the stream
//! fed whole clips) and [`output`] writes BVH, WAV, `motion.npz` and `timing.json`;
//! [`preview`] draws `preview.png` and `preview.gif` from the decoded joint positions. Played
//! frames are kept as world-space motion rows ([`rows`]: the T-pose start, canonical 6D, FK).
//! The sequence-level baselines (LDA) are not auto-regressive: [`mod@sequence`] generates a
//! whole clip in one diffusion ([`generate_sequence`]). Every failure is a [`RuntimeError`]
//! ([`error`]).
//! [`probe`] measures the part of a window's motion that is fixed in the world (issue 23:
//! every window is turned to its person's facing, so for any weights there is none);
//! [`pair`] holds the pair constraints (personal space, the leash home; not in the paper),
//! [`path_seam`] the trajectory's seam and [`floor`] the floor guard (dyad's too). A window's
//! clip joins the played frames by dead blending or, with [`SeamMode::Offset`], by an offset
//! that fades out.
//!
//! ```no_run
//! use dyad_runtime::{GenerationOptions, Runtime, Voice, generate};
//! use dyad_model::stored::CheckpointChoice;
//! # fn main() -> Result<(), dyad_runtime::RuntimeError> {
//! let runtime = Runtime::open("runs/tiny".as_ref(), CheckpointChoice::Best)?;
//! let (a, b) = (Voice::read("a.wav".as_ref())?, Voice::read("b.wav".as_ref())?);
//! let out = generate(&runtime, [&a, &b], &GenerationOptions::default(), &mut |_, _| {})?;
//! assert_eq!(out.frames[0].len(), out.frames[1].len());
//! # Ok(()) }
//! ```

pub mod dead_blend;
pub mod error;
pub mod floor;
pub mod generator;
pub mod hfte;
pub mod latency;
pub mod offline;
pub mod output;
pub mod pair;
pub mod path_seam;
pub mod preview;
pub mod probe;
pub mod rows;
pub mod sequence;
pub mod session;
pub mod step;
pub mod stream;
pub mod trajectory;

pub use dead_blend::{DeadBlend, SeamMode};
pub use error::RuntimeError;
pub use generator::{Generator, LoopConfig, Start};
pub use latency::{LatencyReport, StepTiming};
pub use offline::{Generated, Voice, generate};
pub use probe::{RotationProbe, rotation_probe};
pub use rows::Placement;
pub use sequence::generate_sequence;
pub use session::{GenerationOptions, Runtime};
pub use step::{MotionStep, MotionStepInput, TrajectoryStep, TrajectoryStepInput};
pub use stream::TwoPersonStream;
pub use trajectory::{KeyedPath, TrajectoryFileError, TrajectorySource, read_trajectory_file};
