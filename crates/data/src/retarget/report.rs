//! What a retargeting run did: which joints were mapped, which stayed at rest, and how well
//! the bone directions match the source.

use std::fmt;

/// Direction error of one target bone over a clip, degrees.
#[derive(Debug, Clone, PartialEq)]
pub struct BoneError {
    pub from: String,
    pub to: String,
    pub mean_deg: f64,
    pub max_deg: f64,
}

/// The result summary of [`super::retarget`].
#[derive(Debug, Clone, PartialEq)]
pub struct RetargetReport {
    pub map: String,
    /// `(target, source)` joint names.
    pub mapped: Vec<(String, String)>,
    /// Target joints without a source joint: kept at rest.
    pub unmapped_target: Vec<String>,
    /// Source joints that drive nothing (their rotation still counts through FK).
    pub unused_source: Vec<String>,
    /// Bones out of single-bone joints: matched exactly by construction (SPEC 3.1: within 2
    /// degrees).
    pub chain_bones: Vec<BoneError>,
    /// Bones out of branching joints (hips, chest, hands) and the root: best fit, reported.
    pub branch_bones: Vec<BoneError>,
    /// Root translation scale (target / source hip height).
    pub root_scale: f64,
    pub frames: usize,
}

impl RetargetReport {
    pub fn max_chain_error(&self) -> f64 {
        self.chain_bones
            .iter()
            .map(|b| b.max_deg)
            .fold(0.0, f64::max)
    }

    pub fn max_branch_error(&self) -> f64 {
        self.branch_bones
            .iter()
            .map(|b| b.max_deg)
            .fold(0.0, f64::max)
    }
}

impl fmt::Display for RetargetReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "map: {} ({} frames)", self.map, self.frames)?;
        writeln!(
            f,
            "mapped joints: {} of {}",
            self.mapped.len(),
            self.mapped.len() + self.unmapped_target.len()
        )?;
        if !self.unmapped_target.is_empty() {
            writeln!(
                f,
                "kept at rest (no source joint): {}",
                self.unmapped_target.join(", ")
            )?;
        }
        if !self.unused_source.is_empty() {
            writeln!(
                f,
                "source joints driving nothing: {}",
                self.unused_source.join(", ")
            )?;
        }
        writeln!(f, "root translation scale: {:.4}", self.root_scale)?;
        writeln!(
            f,
            "bone directions vs source: chain bones max {:.3} deg ({} bones), branch bones max {:.3} deg ({} bones)",
            self.max_chain_error(),
            self.chain_bones.len(),
            self.max_branch_error(),
            self.branch_bones.len()
        )?;
        let mut worst: Vec<&BoneError> = self
            .branch_bones
            .iter()
            .filter(|b| b.max_deg > 2.0)
            .collect();
        worst.sort_by(|a, b| b.max_deg.total_cmp(&a.max_deg));
        for b in worst.iter().take(8) {
            writeln!(
                f,
                "  branch bone {} -> {}: mean {:.2} deg, max {:.2} deg",
                b.from, b.to, b.mean_deg, b.max_deg
            )?;
        }
        Ok(())
    }
}
