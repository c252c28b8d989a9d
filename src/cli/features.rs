//! `dyad features <in.wav> -o <out.csv> [--fps 30] [--codebook <file>] [--overwrite]`: the frame-aligned
//! speech features of one WAV file as CSV, one row per motion frame (SPEC 3.2).
//!
//! Header: `frame,time,mel_0,...,mel_26,onset_strength,onset,rhythm,token`; `time` is the
//! frame centre in seconds (`frame / fps`), `onset` is 0/1. The token column comes from
//! `<in>.tokens.npy` when it exists, else from `--codebook`; with neither it is `-1` on every
//! row and a note on stderr says so (a codebook fitted on a single file would give tokens that
//! mean nothing across files, so none is invented).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use dyad_data::audio::clip::{TokenOrigin, clip_features};
use dyad_data::audio::codebook::Codebook;
use dyad_data::audio::extractor::{FeatureConfig, FeatureRow, N_MELS};

/// Arguments of `dyad features`.
#[derive(Debug, Args)]
pub struct FeaturesArgs {
    /// Input WAV file (8/16/24/32-bit int or 32-bit float, any rate, mono or stereo).
    pub input: PathBuf,
    /// Output CSV file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Motion frames per second: one CSV row per motion frame.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..))]
    pub fps: u32,
    /// Codebook of the built-in MFCC tokenizer (used when there is no `<in>.tokens.npy`).
    #[arg(long)]
    pub codebook: Option<PathBuf>,
    /// Replace a file already at the output.
    #[arg(long)]
    pub overwrite: bool,
}

/// The CSV header line (without newline).
pub fn header() -> String {
    let mels: Vec<String> = (0..N_MELS).map(|i| format!("mel_{i}")).collect();
    format!(
        "frame,time,{},onset_strength,onset,rhythm,token",
        mels.join(",")
    )
}

fn write_row(out: &mut impl Write, k: usize, fps: u32, row: &FeatureRow) -> std::io::Result<()> {
    write!(out, "{k},{:.6}", k as f64 / f64::from(fps))?;
    for m in row.mel {
        write!(out, ",{m}")?;
    }
    let token = row.token.map_or(-1, i64::from);
    writeln!(
        out,
        ",{},{},{},{token}",
        row.onset_strength,
        u8::from(row.onset),
        row.rhythm
    )
}

pub fn run(args: FeaturesArgs) -> anyhow::Result<()> {
    super::args::refuse_existing(&args.output, args.overwrite)?;
    let codebook = args.codebook.as_deref().map(Codebook::load).transpose()?;
    let config = FeatureConfig {
        fps: args.fps,
        ..FeatureConfig::default()
    };
    let features = clip_features(&args.input, &config, codebook.as_ref())?;

    let mut csv = Vec::new();
    writeln!(csv, "{}", header())?;
    for (k, row) in features.rows.iter().enumerate() {
        write_row(&mut csv, k, args.fps, row)?;
    }
    dyad_fs::atomic::write_atomic(&args.output, &csv)
        .with_context(|| format!("{}: cannot write the output CSV", args.output.display()))?;

    let tokens = match &features.token_origin {
        TokenOrigin::File(p) => format!("tokens from {}", p.display()),
        TokenOrigin::Codebook => format!("tokens from the built-in tokenizer ({})", args.codebook.as_ref().map_or(String::new(), |p| p.display().to_string())),
        TokenOrigin::Absent => "note: token column is -1 (no <clip>.tokens.npy next to the WAV and no --codebook; \
             make tokens with tools/speechtokenizer_export.py or pass a codebook fitted on your training split)"
            .to_string(),
    };
    eprintln!(
        "{}: {:.2} s at {} Hz -> 16 kHz, {} rows at {} fps written to {}; {tokens}",
        args.input.display(),
        features.duration_s,
        features.source_rate,
        features.rows.len(),
        args.fps,
        args.output.display()
    );
    Ok(())
}
