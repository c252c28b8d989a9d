//! The built-in tokenizer's codebook: 39-d MFCC frames in, a token index out; saved and loaded
//! as a small TOML file, written atomically (temporary file in the same folder, then rename).
//!
//! File format (`format = "dyad-mfcc-codebook"`, `version = 1`):
//! ```toml
//! format = "dyad-mfcc-codebook"
//! version = 1
//! features = "mfcc13+delta+delta2@50Hz/n_fft512/mels40"   # must match MFCC_FEATURES
//! seed = 0                       # the k-means seed that produced it
//! mean = [ ...39 floats... ]     # per-dimension standardisation fitted with the centroids
//! std = [ ...39 floats... ]
//! centroids = [[...39...], ...]  # K rows, in standardised units
//! ```
//! A frame `x` gets the index of the nearest centroid (squared Euclidean distance) of
//! `(x - mean) / std`; ties go to the lower index.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::AudioError;
use super::mfcc::MFCC_DIM;

/// Name of the MFCC feature definition a codebook was fitted on.
pub const MFCC_FEATURES: &str = "mfcc13+delta+delta2@50Hz/n_fft512/mels40";
const FORMAT: &str = "dyad-mfcc-codebook";
const VERSION: u32 = 1;

/// K centroids over standardised 39-d MFCC frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Codebook {
    pub mean: [f64; MFCC_DIM],
    pub std: [f64; MFCC_DIM],
    pub centroids: Vec<[f64; MFCC_DIM]>,
    pub seed: u64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CodebookFile {
    format: String,
    version: u32,
    features: String,
    seed: u64,
    mean: Vec<f64>,
    std: Vec<f64>,
    centroids: Vec<Vec<f64>>,
}

impl Codebook {
    /// Number of tokens.
    pub fn k(&self) -> usize {
        self.centroids.len()
    }

    /// Standardises one frame.
    pub fn standardise(&self, x: &[f64; MFCC_DIM]) -> [f64; MFCC_DIM] {
        std::array::from_fn(|i| (x[i] - self.mean[i]) / self.std[i])
    }

    /// Nearest centroid of an already standardised frame.
    pub fn nearest(&self, z: &[f64; MFCC_DIM]) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, c) in self.centroids.iter().enumerate() {
            let d: f64 = c.iter().zip(z).map(|(a, b)| (a - b) * (a - b)).sum();
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// Token of one raw (unstandardised) MFCC frame.
    pub fn assign(&self, x: &[f64; MFCC_DIM]) -> u32 {
        self.nearest(&self.standardise(x)) as u32
    }

    /// Writes the codebook to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<(), AudioError> {
        let file = CodebookFile {
            format: FORMAT.into(),
            version: VERSION,
            features: MFCC_FEATURES.into(),
            seed: self.seed,
            mean: self.mean.to_vec(),
            std: self.std.to_vec(),
            centroids: self.centroids.iter().map(|c| c.to_vec()).collect(),
        };
        let text = toml::to_string(&file).map_err(|e| AudioError::Write {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
        let write_err = |source| AudioError::Write {
            path: path.to_path_buf(),
            source,
        };
        dyad_fs::atomic::write_atomic(path, text.as_bytes()).map_err(write_err)
    }

    /// Reads and validates a codebook written by [`Codebook::save`].
    pub fn load(path: &Path) -> Result<Self, AudioError> {
        let bad = |reason: String| AudioError::BadCodebook {
            path: path.to_path_buf(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        Self::from_toml(&text, path)
    }

    /// [`Codebook::load`] of a file's text (`path` only names it in errors).
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, AudioError> {
        let bad = |reason: String| AudioError::BadCodebook {
            path: path.to_path_buf(),
            reason,
        };
        let file: CodebookFile =
            toml::from_str(text).map_err(|e| bad(dyad_fs::toml_error::one_line(text, &e)))?;
        if file.format != FORMAT || file.version != VERSION {
            return Err(bad(format!(
                "format {:?} version {}, expected {FORMAT:?} version {VERSION}",
                file.format, file.version
            )));
        }
        if file.features != MFCC_FEATURES {
            return Err(bad(format!(
                "fitted on features {:?}, this build computes {MFCC_FEATURES:?}",
                file.features
            )));
        }
        let row = |v: &[f64], what: &str| -> Result<[f64; MFCC_DIM], AudioError> {
            let arr: [f64; MFCC_DIM] = v.try_into().map_err(|_| {
                bad(format!(
                    "{what} has {} values, expected {MFCC_DIM}",
                    v.len()
                ))
            })?;
            if arr.iter().any(|x| !x.is_finite()) {
                return Err(bad(format!("{what} holds a non-finite value")));
            }
            Ok(arr)
        };
        let mean = row(&file.mean, "mean")?;
        let std = row(&file.std, "std")?;
        if std.iter().any(|&s| s <= 0.0) {
            return Err(bad("std must be positive".into()));
        }
        if file.centroids.is_empty() {
            return Err(bad("no centroids".into()));
        }
        let centroids = file
            .centroids
            .iter()
            .enumerate()
            .map(|(i, c)| row(c, &format!("centroid {i}")))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            mean,
            std,
            centroids,
            seed: file.seed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn book() -> Codebook {
        Codebook {
            mean: [1.0; MFCC_DIM],
            std: [2.0; MFCC_DIM],
            centroids: vec![
                [0.0; MFCC_DIM],
                [1.0; MFCC_DIM],
                [-0.1234567890123; MFCC_DIM],
            ],
            seed: 7,
        }
    }

    #[test]
    fn save_then_load_is_exact_and_leaves_no_temp_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("codebook.toml");
        book().save(&path).unwrap();
        assert_eq!(Codebook::load(&path).unwrap(), book());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn assignment_standardises_first() {
        // raw 3.0 -> (3 - 1) / 2 = 1.0 -> centroid 1
        assert_eq!(book().assign(&[3.0; MFCC_DIM]), 1);
        assert_eq!(book().assign(&[1.0; MFCC_DIM]), 0);
    }

    #[test]
    fn bad_files_are_typed_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, "format = \"something else\"\n").unwrap();
        assert!(matches!(
            Codebook::load(&path),
            Err(AudioError::BadCodebook { .. })
        ));
        book().save(&path).unwrap();
        let text =
            std::fs::read_to_string(&path)
                .unwrap()
                .replacen("version = 1", "version = 2", 1);
        std::fs::write(&path, text).unwrap();
        let e = Codebook::load(&path).unwrap_err();
        assert!(e.to_string().contains("bad.toml"), "{e}");
        assert!(Codebook::load(&dir.path().join("missing.toml")).is_err());
    }
}
