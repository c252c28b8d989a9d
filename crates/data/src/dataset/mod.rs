//! Datasets (SPEC 3.3): loaders of the real layouts, prepared clips, and training windows.
//!
//! Data flow: a layout on disk (BEAT, InterAct, the synthetic set) -> prepared
//! [`clip::ClipData`] (per person: motion, speech and trajectory rows at 30 fps on the 65-joint
//! rig, with [`contacts`] and [`trajectory`] computed from ground truth) -> [`window`] items
//! normalised by [`normalise`] for the models, each with its clip's [`activity`] level.

pub mod activity;
pub mod beat;
pub mod cache;
pub mod clip;
pub mod contacts;
pub mod interact;
pub mod manifest;
pub mod normalise;
pub mod prepare;
pub mod rest_start;
pub mod source;
pub mod stats;
pub mod trajectory;
pub mod window;

pub use beat::scan_beat;
pub use clip::{ClipData, PersonTrack, Split};
pub use interact::scan_interact;
pub use normalise::{Normalisation, NormalisationMode};
pub use source::{
    ClipSource, DatasetKind, PersonFiles, SYNTH_GENERATOR_VERSION, SYNTH_SIDECAR, Scan, ScanError,
    Skipped, synth_generator_of,
};
pub use stats::{FeatureStats, StatsError};
pub use window::{MixedDataset, WindowConfig, WindowDataset, WindowItem};
