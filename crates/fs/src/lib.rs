//! # dyad-fs — the file plumbing every dyad crate shares, without Burn
//!
//! What a research run must never lose is written through here. [`atomic`] writes a file as a
//! temporary next to its target, syncs it and renames it over the target, so a reader (or a
//! resumed run) sees the old file or the new one, never half of one. [`lock`] gives one writer
//! per folder (an OS file lock that dies with its process), so two `dyad train` or `dyad sweep`
//! processes cannot interleave their writes. [`failpoint`] names the places in those write paths
//! where a test can kill the process or fail a write (`DYAD_FAILPOINT`), which is how the
//! crash-safety of caches, checkpoints and sweeps is tested. [`hash`] is the one stable hash
//! of the workspace (FNV-1a: cache fingerprints, the seeded split, sweep run names), [`seed`]
//! the one seed derivation (SplitMix64: a root seed and keys to a stream's seed), and
//! [`toml_error`] turns a TOML parse error into the one line that names the key.
//!
//! Data flows one way: callers hand bytes and a path to [`atomic::write_atomic`], which asks
//! [`failpoint::hit`] at each stage; nothing here depends on another dyad crate.
//!
//! ```
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("run.json");
//! dyad_fs::atomic::write_atomic(&path, b"{}").unwrap();
//! assert_eq!(std::fs::read(&path).unwrap(), b"{}");
//! ```

pub mod atomic;
pub mod failpoint;
pub mod hash;
pub mod lock;
pub mod seed;
pub mod toml_error;
