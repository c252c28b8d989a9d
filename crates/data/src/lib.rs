//! # dyad-data — everything before the model, without Burn
//!
//! Motion enters as BVH files of any skeleton ([`bvh`]), becomes a [`motion::Motion`]
//! (local joint rotations as quaternions plus a root translation, on a [`skeleton::Skeleton`]),
//! is resampled to 30 fps ([`resample`]) and retargeted onto the 65-joint Mixamo rig
//! ([`retarget`]). [`fk`] turns local rotations into world positions and rotations for
//! contacts, trajectories and metrics. Speech enters as WAV files and becomes frame-aligned
//! feature rows, one per motion frame ([`audio`]). [`layout`] defines the per-frame feature
//! layouts (motion 395, trajectory 8, speech 29 values) that datasets, model and runtime share.
//! [`dataset`] turns the real layouts on disk (BEAT, InterAct, the synthetic set of
//! `dyad-synth`) into prepared clips in a cache (`dyad prepare`) and the cache into normalised
//! training windows: BVH + WAV -> [`motion::Motion`] + speech rows -> cache -> windows.
//!
//! All rotation maths lives in [`rotation`]: quaternions (wxyz), 3x3 matrices, the 6D
//! representation (first two rows, Gram-Schmidt decode), Euler angles in any of the six orders
//! and axis-angle, with typed conversions between them.
//!
//! ```
//! use dyad_data::skeleton::Skeleton;
//! use dyad_data::fk::forward_kinematics_rest;
//!
//! let rig = Skeleton::mixamo();
//! assert_eq!(rig.len(), 65);
//! let world = forward_kinematics_rest(&rig);
//! let head = rig.index_of("Head").expect("the Mixamo rig has a Head");
//! assert!(world.positions[head].y > 1.4);
//! ```

pub mod audio;
pub mod bvh;
pub mod dataset;
pub mod fk;
pub mod layout;
pub mod motion;
pub mod resample;
pub mod retarget;
pub mod rotation;
pub mod skeleton;
