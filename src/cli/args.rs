//! Value parsers shared by the commands: ranges are checked by clap while it parses, so a bad
//! value is refused with clap's one-line error naming the flag, before any work starts; and the
//! `--backend` check the commands run first ([`check_backend`]).

/// A finite number above zero (scales).
pub fn positive_f64(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a positive number, got {v}")),
        Err(e) => Err(format!("`{text}` is not a number: {e}")),
    }
}

/// A finite number in [0, 1] (blending weights).
pub fn unit_interval(text: &str) -> Result<f32, String> {
    match text.parse::<f32>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!("must be between 0 and 1, got {v}")),
        Err(e) => Err(format!("`{text}` is not a number: {e}")),
    }
}

/// A finite number of at least zero (the guidance gamma).
pub fn non_negative(text: &str) -> Result<f32, String> {
    match text.parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a finite number >= 0, got {v}")),
        Err(e) => Err(format!("`{text}` is not a number: {e}")),
    }
}

/// A finite number of metres of at least zero (0 = off: personal space, the leash).
pub fn non_negative_metres(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a finite number of metres >= 0, got {v}")),
        Err(e) => Err(format!("`{text}` is not a number: {e}")),
    }
}

/// A whole number of at least one (device and job counts).
pub fn at_least_one(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("`{text}` is not a whole number: {e}")),
    }
}

/// `--threads N`: rayon's global pool with `n` threads (Burn's CPU backend and dyad's kernels
/// run on it), set before any work starts; `None` leaves rayon's default (every core, or
/// `RAYON_NUM_THREADS`).
pub fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    use anyhow::Context;
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .with_context(|| format!("--threads {n}: rayon's thread pool is already running"))?;
    }
    Ok(())
}

/// Whether `path` holds an earlier output: a file, or a folder that is not empty.
pub fn holds_output(path: &std::path::Path) -> bool {
    match std::fs::read_dir(path) {
        Ok(mut entries) => entries.next().is_some(),
        Err(_) => path.exists(),
    }
}

/// The policy's refusal (docs/cli.md rule 4): an earlier output at `path` is replaced only
/// with `--overwrite`; checked before any work starts.
pub fn refuse_existing(path: &std::path::Path, overwrite: bool) -> anyhow::Result<()> {
    if !overwrite && holds_output(path) {
        anyhow::bail!(
            "{} exists; pass --overwrite to replace it or choose another -o/--output",
            path.display()
        );
    }
    Ok(())
}

/// Checks `--backend` before a command reads any input: a backend not compiled into this
/// binary (naming the cargo feature to rebuild with), or a GPU backend without a working
/// driver, is one `dyad_model::ModelError::Backend` line instead of a failure after the work
/// has started. Burn keeps the device it opened, so the command's own `device()` is not a
/// second start.
pub fn check_backend(backend: dyad_model::Backend) -> anyhow::Result<()> {
    backend.device()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_enforced() {
        assert_eq!(positive_f64("29.97"), Ok(29.97));
        for bad in ["0", "-1", "inf", "NaN", "fast"] {
            assert!(positive_f64(bad).is_err(), "{bad}");
        }
        assert_eq!(unit_interval("1"), Ok(1.0));
        for bad in ["1.5", "-0.1", "NaN", "half"] {
            assert!(unit_interval(bad).is_err(), "{bad}");
        }
        assert_eq!(non_negative("0"), Ok(0.0));
        assert_eq!(non_negative("2.5"), Ok(2.5));
        for bad in ["-0.5", "inf", "NaN", "strong"] {
            assert!(non_negative(bad).is_err(), "{bad}");
        }
        assert_eq!(non_negative_metres("0.45"), Ok(0.45));
        assert!(non_negative_metres("-1").is_err() && non_negative_metres("NaN").is_err());
        assert_eq!(at_least_one("3"), Ok(3));
        assert!(at_least_one("0").is_err() && at_least_one("-2").is_err());
    }

    #[test]
    fn an_earlier_output_is_refused_without_overwrite() {
        let tmp = tempfile::tempdir().expect("a temporary folder");
        let file = tmp.path().join("out.csv");
        let empty = tmp.path().join("empty");
        std::fs::create_dir(&empty).expect("a new folder");
        // Nothing there yet, or an empty folder: nothing to replace.
        assert!(refuse_existing(&file, false).is_ok());
        assert!(refuse_existing(&empty, false).is_ok());
        std::fs::write(&file, "x").expect("a file");
        std::fs::write(empty.join("a"), "x").expect("a file");
        for path in [&file, &empty] {
            let err = refuse_existing(path, false).expect_err("an earlier output");
            assert!(err.to_string().contains("--overwrite"), "{err}");
            assert!(refuse_existing(path, true).is_ok());
        }
    }
}

/// How each window's clip joins the frames played before it and the floor guard
/// (`dyad generate`, `dyad eval`; docs/runtime.md).
#[derive(Debug, Clone, clap::Args)]
pub struct SeamArgs {
    /// Frames over which each window's clip is blended into the played frames (0 = off;
    /// default: the seam's own, 15 for `offset` and the paper's 8 for `dead`).
    #[arg(long)]
    pub blend: Option<usize>,
    /// How the seam is blended over those frames: `offset` (dyad's: the window's own motion
    /// plus a fading offset) or `dead` (dead blending, the paper's; docs/runtime.md).
    #[arg(long, value_enum, default_value_t = dyad_runtime::GenerationOptions::default().seam_mode.into())]
    pub seam: SeamArg,
    /// The floor guard: a generated frame whose lowest toe is below the floor is lifted onto
    /// it (dyad's addition; `--floor-guard false` = the paper's runtime; docs/runtime.md).
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().floor_guard, action = clap::ArgAction::Set)]
    pub floor_guard: bool,
}

impl SeamArgs {
    /// The blend length: as given, or the seam's default.
    pub fn blend_frames(&self) -> usize {
        self.blend
            .unwrap_or_else(|| dyad_runtime::SeamMode::from(self.seam).default_frames())
    }
}

impl Default for SeamArgs {
    fn default() -> Self {
        let g = dyad_runtime::GenerationOptions::default();
        Self {
            blend: Some(g.blend_frames),
            seam: g.seam_mode.into(),
            floor_guard: g.floor_guard,
        }
    }
}

/// How each window's clip joins the frames played before it (`--seam`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SeamArg {
    /// Dead blending (the paper's runtime): the clip cross-faded in from a decaying
    /// extrapolation of the last played pose.
    Dead,
    /// The clip's own motion plus an offset that fades out, continuous in position and
    /// velocity (dyad's addition; docs/runtime.md, "The offset seam").
    Offset,
}

impl From<dyad_runtime::SeamMode> for SeamArg {
    fn from(m: dyad_runtime::SeamMode) -> Self {
        match m {
            dyad_runtime::SeamMode::Dead => SeamArg::Dead,
            dyad_runtime::SeamMode::Offset => SeamArg::Offset,
        }
    }
}

impl From<SeamArg> for dyad_runtime::SeamMode {
    fn from(a: SeamArg) -> Self {
        match a {
            SeamArg::Dead => dyad_runtime::SeamMode::Dead,
            SeamArg::Offset => dyad_runtime::SeamMode::Offset,
        }
    }
}
