//! # Preview images of generated two-person motion: `preview.png` and `preview.gif`
//!
//! World joint positions per frame of each person ([`PreviewPerson`], 65-joint rig, metres,
//! Y up) plus per-frame "is speaking" flags go in; two files come out:
//!
//! - [`render_png`]: a contact sheet, one column per snapshot time (evenly spaced over the
//!   clip, time labelled above), two rows: the **top view** (x-z floor plane with a grid, the
//!   root paths as trails, the part walked so far thicker) and the **side view** (looking
//!   across the line between the two persons, so they stand side by side; floor line at
//!   y = 0). A legend names the person colours and the speaking highlight.
//! - [`render_gif`]: the side view animated at [`PreviewOptions::gif_fps`], capped at
//!   [`PreviewOptions::max_gif_seconds`].
//!
//! Bones are thick lines (fingers thinner, the head a disk) in one colour per person; a
//! speaking person gets a yellow halo around the figure and, in the side view, a yellow
//! marker above the head. Every panel uses one scale fitted to the bounding box of the whole
//! clip, so both persons stay in view at every time.
//!
//! Data flow: validate inputs -> [`scene::Scene`] (bones, head, side axis from the skeleton
//! and positions) -> panels drawn into an indexed-colour [`canvas::Canvas`] (16-colour
//! palette, bitmap [`font`]) -> PNG (indexed) or GIF (global palette, each frame only the
//! rectangle that changed) bytes -> `dyad_fs::atomic::write_atomic`.
//!
//! ```no_run
//! use dyad_data::{fk::forward_kinematics_rest, skeleton::Skeleton};
//! use dyad_runtime::preview::{PreviewOptions, PreviewPerson, render_png};
//!
//! let rig = Skeleton::mixamo();
//! let rest = forward_kinematics_rest(&rig).positions;
//! let frames = vec![rest; 30];
//! let speaking = vec![true; 30];
//! let a = PreviewPerson { positions: &frames, speaking: &speaking, label: "A" };
//! render_png(&[a], &rig, &PreviewOptions::default(), "preview.png".as_ref()).unwrap();
//! ```

mod anim;
mod canvas;
mod font;
mod scene;
mod sheet;

use std::path::{Path, PathBuf};

use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Skeleton;

pub use anim::gif_frame_count;

/// One person's motion to draw.
#[derive(Debug, Clone, Copy)]
pub struct PreviewPerson<'a> {
    /// World joint positions per frame on the 65-joint rig, metres, Y up: [frames][65].
    pub positions: &'a [Vec<Vec3>],
    /// Per frame: is this person speaking (speech energy above a threshold; the caller decides).
    pub speaking: &'a [bool],
    /// Display label, e.g. "A" (drawn upper case; digits, letters and `.:-=/()%`).
    pub label: &'a str,
}

/// How the preview is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewOptions {
    /// Frame rate of the positions (the rig's 30 fps).
    pub fps: f64,
    /// Snapshot columns of the PNG (fewer when the clip has fewer frames).
    pub snapshots: usize,
    /// Frame rate of the GIF, 0.5 to 50 (GIF delays are whole hundredths of a second).
    pub gif_fps: f64,
    /// The GIF shows at most this many seconds from the start of the clip.
    pub max_gif_seconds: f64,
    /// Width of the PNG in pixels (its height follows from the views' aspect).
    pub width: u32,
    /// Width of the GIF in pixels.
    pub gif_width: u32,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        Self {
            fps: 30.0,
            snapshots: 6,
            gif_fps: 10.0,
            // 20 s at 10 fps and 480 px wide stays far below 5 MB (only changed rectangles
            // are stored).
            max_gif_seconds: 20.0,
            width: 1200,
            gif_width: 480,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error("preview: no persons to draw")]
    NoPersons,
    #[error("preview: person {label:?} has no frames, so there is nothing to draw")]
    NoFrames { label: String },
    #[error(
        "preview: person {label:?} has {got} frames but person {first:?} has {expected}; \
         pad the shorter one so both have the same length"
    )]
    FrameCountMismatch {
        label: String,
        got: usize,
        first: String,
        expected: usize,
    },
    #[error(
        "preview: person {label:?} frame {frame} has {got} joint positions, the skeleton has \
         {expected} joints"
    )]
    JointCount {
        label: String,
        frame: usize,
        got: usize,
        expected: usize,
    },
    #[error("preview: person {label:?} has {got} speaking flags for {expected} frames")]
    SpeakingLength {
        label: String,
        got: usize,
        expected: usize,
    },
    #[error("preview: person {label:?} frame {frame} joint {joint} has a non-finite position")]
    NonFinite {
        label: String,
        frame: usize,
        joint: String,
    },
    #[error("preview: option {name} = {value} is invalid: {reason}")]
    InvalidOption {
        name: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("cannot write the preview {}: {source}", .path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot encode the PNG preview {}: {source}", .path.display())]
    Png {
        path: PathBuf,
        source: png::EncodingError,
    },
    #[error("cannot encode the GIF preview {}: {source}", .path.display())]
    Gif {
        path: PathBuf,
        source: gif::EncodingError,
    },
}

/// Writes the contact sheet (top and side view at [`PreviewOptions::snapshots`] times) to
/// `path` as a PNG, atomically.
pub fn render_png(
    persons: &[PreviewPerson],
    skeleton: &Skeleton,
    options: &PreviewOptions,
    path: &Path,
) -> Result<(), PreviewError> {
    validate(persons, skeleton, options)?;
    let sheet = sheet::render_sheet(&scene::Scene::new(persons, skeleton), options);
    let bytes = sheet::encode_png(&sheet.canvas).map_err(|source| PreviewError::Png {
        path: path.to_path_buf(),
        source,
    })?;
    write(path, &bytes)
}

/// Writes the animated side view to `path` as a GIF, atomically: [`gif_frame_count`] frames
/// at [`PreviewOptions::gif_fps`], looping.
pub fn render_gif(
    persons: &[PreviewPerson],
    skeleton: &Skeleton,
    options: &PreviewOptions,
    path: &Path,
) -> Result<(), PreviewError> {
    validate(persons, skeleton, options)?;
    let bytes =
        anim::encode_gif(&scene::Scene::new(persons, skeleton), options).map_err(|source| {
            PreviewError::Gif {
                path: path.to_path_buf(),
                source,
            }
        })?;
    write(path, &bytes)
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), PreviewError> {
    dyad_fs::atomic::write_atomic(path, bytes).map_err(|source| PreviewError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Checks the persons against each other and the skeleton, and the options' ranges.
fn validate(
    persons: &[PreviewPerson],
    skeleton: &Skeleton,
    options: &PreviewOptions,
) -> Result<(), PreviewError> {
    let first = persons.first().ok_or(PreviewError::NoPersons)?;
    let frames = first.positions.len();
    for p in persons {
        let label = || p.label.to_string();
        if p.positions.is_empty() {
            return Err(PreviewError::NoFrames { label: label() });
        }
        if p.positions.len() != frames {
            return Err(PreviewError::FrameCountMismatch {
                label: label(),
                got: p.positions.len(),
                first: first.label.to_string(),
                expected: frames,
            });
        }
        if p.speaking.len() != frames {
            return Err(PreviewError::SpeakingLength {
                label: label(),
                got: p.speaking.len(),
                expected: frames,
            });
        }
        for (f, joints) in p.positions.iter().enumerate() {
            if joints.len() != skeleton.len() {
                return Err(PreviewError::JointCount {
                    label: label(),
                    frame: f,
                    got: joints.len(),
                    expected: skeleton.len(),
                });
            }
            if let Some(j) = joints.iter().position(|q| !q.is_finite()) {
                return Err(PreviewError::NonFinite {
                    label: label(),
                    frame: f,
                    joint: skeleton.name(j).to_string(),
                });
            }
        }
    }
    let bad = |name, value: String, reason| {
        Err(PreviewError::InvalidOption {
            name,
            value,
            reason,
        })
    };
    let o = options;
    if !(o.fps.is_finite() && o.fps > 0.0) {
        return bad("fps", o.fps.to_string(), "must be a positive number");
    }
    if !(1..=24).contains(&o.snapshots) {
        return bad("snapshots", o.snapshots.to_string(), "must be 1 to 24");
    }
    if !(0.5..=50.0).contains(&o.gif_fps) {
        return bad("gif_fps", o.gif_fps.to_string(), "must be 0.5 to 50");
    }
    if !(o.max_gif_seconds.is_finite() && o.max_gif_seconds > 0.0) {
        return bad(
            "max_gif_seconds",
            o.max_gif_seconds.to_string(),
            "must be a positive number",
        );
    }
    let columns = o.snapshots.min(frames) as u32;
    if o.width > 16_384 || o.width < sheet::min_width(columns) {
        return bad(
            "width",
            o.width.to_string(),
            "must leave each snapshot column at least 48 px (and be at most 16384)",
        );
    }
    if !(anim::MIN_WIDTH..=4096).contains(&o.gif_width) {
        return bad("gif_width", o.gif_width.to_string(), "must be 160 to 4096");
    }
    Ok(())
}

#[cfg(test)]
mod tests;
