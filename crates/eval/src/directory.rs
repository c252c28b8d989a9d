//! `dyad metrics` as a library call: two directories in the layout of [`crate::files`] in,
//! [`DirectoryScores`] out (every metric, what could not be read or paired, and which clip
//! names appear in only one of the two sets), with a readable summary.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use dyad_data::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

use crate::files::{ListError, LoadOptions, Problem, load_dir};
use crate::metric::Metric;
use crate::score::{ScoreConfig, Scores, score_sets};

/// The result of scoring a generated directory against a reference directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirectoryScores {
    pub reference_dir: PathBuf,
    pub generated_dir: PathBuf,
    pub scores: Scores,
    /// Files of the reference set that could not be read or paired.
    pub reference_problems: Vec<Problem>,
    /// Files of the generated set that could not be read or paired.
    pub generated_problems: Vec<Problem>,
    /// Generated clips without a reference clip of the same name (scored in the set metrics,
    /// without per-clip FPD/FDD).
    pub only_generated: Vec<String>,
    /// Reference clips without a generated clip of the same name (part of the reference set).
    pub only_reference: Vec<String>,
    /// BA, BA_rand, BA_gain and the quality battery of the reference set on its own
    /// ([`crate::score::reference_values`]): what the summary's ratios divide by.
    #[serde(default)]
    pub reference_values: BTreeMap<Metric, f64>,
}

impl DirectoryScores {
    /// Whether anything was scored (at least one readable generated clip and one reference
    /// clip).
    pub fn scored_anything(&self) -> bool {
        self.scores.generated_clips > 0 && self.scores.reference_clips > 0
    }

    /// A readable report: the metrics with unit and direction (BA's chance level and the
    /// battery also with the reference set's value and the ratio to it), then every problem.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let sc = &self.scores;
        let _ = writeln!(
            s,
            "scored {} generated clip(s) in {} against {} reference clip(s) in {}",
            sc.generated_clips,
            self.generated_dir.display(),
            sc.reference_clips,
            self.reference_dir.display()
        );
        for m in Metric::ALL {
            let arrow = m.direction().arrow();
            match (sc.metrics.get(&m), sc.skipped.get(&m)) {
                (Some(v), _) => {
                    let reference = match self.reference_values.get(&m) {
                        Some(r) => {
                            let ratio = sc
                                .ratio(m, &self.reference_values)
                                .map_or("-".to_string(), |x| format!("{x:.2}"));
                            format!("  (reference {r:.*}, ratio {ratio})", m.decimals() + 2)
                        }
                        None => String::new(),
                    };
                    let _ = writeln!(
                        s,
                        "  {:<16} {arrow} {:>12.*}  {}{reference}",
                        m.key(),
                        m.decimals() + 2,
                        v,
                        m.unit()
                    );
                }
                (None, Some(why)) => {
                    let _ = writeln!(s, "  {:<16} {arrow} {:>12}  ({why})", m.key(), "-");
                }
                (None, None) => {}
            }
        }
        for (label, problems) in [
            ("reference", &self.reference_problems),
            ("generated", &self.generated_problems),
        ] {
            if !problems.is_empty() {
                let _ = writeln!(s, "not scored ({label}): {} file(s)", problems.len());
                for p in problems {
                    let _ = writeln!(s, "  {}: {}", p.path.display(), p.reason);
                }
            }
        }
        if !self.only_generated.is_empty() {
            let _ = writeln!(
                s,
                "generated clips without a reference of the same name: {}",
                self.only_generated.join(", ")
            );
        }
        if !self.only_reference.is_empty() {
            let _ = writeln!(
                s,
                "reference clips without a generated clip of the same name: {}",
                self.only_reference.join(", ")
            );
        }
        s
    }
}

/// Reads both directories onto `rig` and scores generated against reference; `progress` is
/// called with `"reference <clip>"` / `"generated <clip>"` before each clip is read.
pub fn score_directories(
    reference: &Path,
    generated: &Path,
    options: &LoadOptions,
    config: &ScoreConfig,
    rig: &Skeleton,
    progress: &mut dyn FnMut(&str),
) -> Result<DirectoryScores, ListError> {
    let r = load_dir(reference, options, rig, &mut |n| {
        progress(&format!("reference {n}"))
    })?;
    let g = load_dir(generated, options, rig, &mut |n| {
        progress(&format!("generated {n}"))
    })?;
    let names = |clips: &[crate::ClipSample]| -> Vec<String> {
        clips.iter().map(|c| c.name.clone()).collect()
    };
    let (rn, gn) = (names(&r.clips), names(&g.clips));
    let scores = score_sets(rig, &r.clips, &g.clips, config);
    let reference_values = crate::score::reference_values(rig, &r.clips, config);
    Ok(DirectoryScores {
        reference_dir: reference.to_path_buf(),
        generated_dir: generated.to_path_buf(),
        scores,
        reference_problems: r.problems,
        generated_problems: g.problems,
        only_generated: gn.iter().filter(|n| !rn.contains(n)).cloned().collect(),
        only_reference: rn.iter().filter(|n| !gn.contains(n)).cloned().collect(),
        reference_values,
    })
}
