//! # dyad-eval — metrics, scoring of motion sets, results files and the paper's tables (SPEC 7)
//!
//! Data flow: decoded motion — world joint positions on the 65-joint rig at 30 fps
//! ([`JointPositions`]) plus each person's audio beats, grouped into [`ClipSample`]s of one or
//! two persons — goes into [`score::score_sets`], which computes every metric of a generated set
//! against a reference set ([`score::Scores`]). The metrics themselves are pure functions in
//! [`metrics`], one file each, named by [`Metric`] (label, unit, [`Direction`]); the Frechet
//! distances share [`frechet`]; [`metrics::beat_chance`] gives BA's chance level (BA_rand,
//! BA_gain) and [`metrics::quality`] the motion-quality battery, each figure also as a ratio
//! to the ground truth's (`docs/metrics.md` defines every metric with its unit). [`files`] reads a directory in the `dyad metrics` layout into
//! clip samples (any rig dyad can retarget, resampled to 30 fps) and lists what it could not
//! read or pair. [`results`] is the results file of one evaluated system (mean and 95 % CI over
//! seeds plus per-clip values) that `dyad eval` writes and [`table`] renders into the paper's
//! tables (Markdown, CSV, LaTeX); [`report`] prints the battery beside the ground truth.
//! [`probes`] are the counterfactual probes of `dyad eval --probes` (audio sensitivity,
//! partner sensitivity, activity response).
//! [`run`] is `dyad eval`: it generates a split of a prepared
//! cache with `dyad-runtime` ([`mod@reference`] loads the ground truth and its WAVs), writes both
//! sets in the layout below, scores them with [`files`] + [`score::score_sets`] and writes the
//! results file. [`directory`] is `dyad metrics` as a library call (two folders in, every score
//! and what could not be read out); [`positions`] holds the decoded inputs
//! ([`JointPositions`], [`PersonSample`], [`ClipSample`]), [`metric`] the [`Metric`] names and
//! [`Direction`]s, and [`error`] the [`MetricError`] every part returns.
//!
//! # Scoring generated motion in memory (what `dyad eval` does)
//!
//! Per generated clip, build one [`PersonSample`] per person with
//! [`PersonSample::from_motion`] (the decoded 30 fps motion on the 65-joint rig plus the
//! speech samples that drove it), group them into [`ClipSample`]s, and call
//! [`score::score_sets`]`(rig, reference, generated, config)` once per seed; the
//! ground-truth row is `score_sets(rig, reference, reference, config)`.
//! [`results::SystemResults::from_replications`] turns the per-seed [`score::Scores`] into a
//! results file (mean and 95 % CI) that [`table`] renders. Writing the same clips in the layout
//! below and running `dyad metrics` gives the same numbers (BA to 1e-3: BVH text rounding can
//! flip a near-tied speed minimum; the rest to 1e-4; `tests/files_roundtrip.rs`).
//!
//! Memory: Gaussian fits accumulate clip by clip ([`frechet::Moments`]) and diversity
//! distances are computed on demand, so scoring holds the decoded positions and nothing that
//! grows with pooled feature rows.
//!
//! # The `dyad metrics` layout
//!
//! One directory per set (reference and generated), flat:
//! - two-person clip `<name>`: `<name>.a.bvh`, `<name>.b.bvh`, `<name>.a.wav`, `<name>.b.wav`
//!   (person A and B, each with the speech it belongs to);
//! - single-person clip `<name>`: `<name>.bvh` and `<name>.wav`.
//!
//! BVH files of any rig dyad knows (Mixamo, BEAT/ZEGGS, CMU; units guessed from the rest
//! height) are retargeted onto the 65-joint rig and resampled to 30 fps; WAV files of any rate
//! are resampled to 16 kHz for onset detection. Every file that cannot be read or paired is
//! listed with the reason, and the rest is scored.
//!
//! ```
//! use dyad_data::skeleton::Skeleton;
//! use dyad_eval::{ClipSample, JointPositions, PersonSample, score};
//! use dyad_data::fk::forward_kinematics_rest;
//!
//! let rig = Skeleton::mixamo();
//! let rest = forward_kinematics_rest(&rig).positions;
//! // 4 s of a slowly swaying rest pose.
//! let frames: Vec<Vec<_>> = (0..120)
//!     .map(|f| {
//!         let dx = 0.05 * (f as f64 * 0.2).sin();
//!         rest.iter().map(|p| *p + dyad_data::rotation::Vec3::new(dx, 0.0, 0.0)).collect()
//!     })
//!     .collect();
//! let person = PersonSample {
//!     positions: JointPositions::from_frames(rig.len(), 30.0, &frames),
//!     audio_beats: vec![10, 40, 70],
//!     voice: vec![false; 120],
//! };
//! let clip = ClipSample { name: "c".into(), persons: vec![person] };
//! let scores = score::score_sets(&rig, &[clip.clone()], &[clip], &score::ScoreConfig::default());
//! assert!(scores.value(dyad_eval::Metric::Fpd).unwrap().abs() < 1e-9);
//! ```

pub mod directory;
pub mod error;
pub mod files;
pub mod frechet;
pub mod metric;
pub mod metrics;
pub mod positions;
pub mod probes;
pub mod reference;
pub mod report;
pub mod results;
pub mod run;
pub mod score;
pub mod table;

pub use error::MetricError;
pub use metric::{Direction, Metric};
pub use positions::{ClipSample, JointPositions, PersonSample};
