//! The MOTION section of a BVH file.
//!
//! In: the numbered lines after `MOTION` and the parsed joints (for the channel count and
//! for naming the joint/channel of a bad value). Out: frame count, frame time and the
//! row-major `[frames][channels]` values, or a [`BvhError`] with the line.
//!
//! Layout: a `Frames: <count>` line and a `Frame Time: <seconds>` line (either order, any
//! whitespace around words and `:`), then one line per frame with exactly one finite number
//! per channel. Blank lines are skipped. More or fewer frame lines than `Frames:` declares is
//! an error; `Frames: 0` is allowed.

use super::error::show;
use super::lexer::Token;
use super::parse::parse_finite;
use super::{BvhError, BvhJoint, Channel};

/// What the motion section holds.
pub(crate) struct MotionSection {
    pub num_frames: usize,
    pub frame_time: f64,
    pub values: Vec<f64>,
}

/// Values reserved up front at most; a lying `Frames:` line must not allocate gigabytes.
const MAX_RESERVE: usize = 1 << 16;

pub(crate) fn parse_motion<'a>(
    lines: impl Iterator<Item = (usize, &'a str)>,
    joints: &[BvhJoint],
    motion_line: usize,
) -> Result<MotionSection, BvhError> {
    let mut lines = lines.filter(|(_, text)| !text.trim().is_empty());
    let mut frames: Option<(usize, usize)> = None; // (count, line)
    let mut frame_time: Option<f64> = None;
    let mut last_line = motion_line;
    let (num_frames, frames_line, frame_time) = loop {
        if let (Some((n, line)), Some(dt)) = (frames, frame_time) {
            break (n, line, dt);
        }
        let Some((line, text)) = lines.next() else {
            return Err(BvhError::syntax(
                last_line,
                "the file ends in the MOTION header: expected 'Frames: <count>' and \
                 'Frame Time: <seconds>'",
            ));
        };
        last_line = line;
        match header(text) {
            Some((Header::Frames, value)) if frames.is_none() => {
                let n = value.parse::<usize>().map_err(|_| {
                    BvhError::syntax(
                        line,
                        format!("'Frames:' needs a whole number >= 0, found {}", show(value)),
                    )
                })?;
                frames = Some((n, line));
            }
            Some((Header::FrameTime, value)) if frame_time.is_none() => {
                let t = Token { text: value, line };
                let dt = parse_finite(&t)
                    .map_err(|m| BvhError::syntax(line, format!("'Frame Time:' {m}")))?;
                if dt <= 0.0 {
                    return Err(BvhError::syntax(
                        line,
                        format!("'Frame Time:' must be > 0 seconds per frame, found {value}"),
                    ));
                }
                frame_time = Some(dt);
            }
            Some((kind, _)) => {
                return Err(BvhError::syntax(
                    line,
                    format!("a second '{}' line", kind.label()),
                ));
            }
            None => {
                return Err(BvhError::syntax(
                    line,
                    format!(
                        "expected 'Frames: <count>' and 'Frame Time: <seconds>' after MOTION, \
                         found {}",
                        show(text.trim())
                    ),
                ));
            }
        }
    };

    let columns: Vec<(&str, Channel)> = joints
        .iter()
        .flat_map(|j| j.channels.iter().map(move |&c| (j.name.as_str(), c)))
        .collect();
    let width = columns.len();
    let total = num_frames.checked_mul(width).ok_or_else(|| {
        BvhError::syntax(
            frames_line,
            format!(
                "'Frames: {num_frames}' times {width} channels is more values than fit in memory"
            ),
        )
    })?;
    let mut values = Vec::with_capacity(total.min(MAX_RESERVE));
    // With no channels a frame is an empty line, and blank lines are skipped.
    let mut read = if width == 0 { num_frames } else { 0 };
    for (line, text) in lines {
        last_line = line;
        if read == num_frames {
            let why = if width == 0 {
                "the hierarchy declares no channels, so frame lines must be empty".to_string()
            } else {
                format!(
                    "more motion lines than the {num_frames} frames declared by 'Frames:' at \
                     line {frames_line}"
                )
            };
            return Err(BvhError::syntax(line, why));
        }
        let mut count = 0;
        for word in text.split_whitespace() {
            if let Some((joint, channel)) = columns.get(count) {
                let value = parse_finite(&Token { text: word, line }).map_err(|m| {
                    BvhError::syntax(
                        line,
                        format!(
                            "frame {} value {} ({channel} of joint '{joint}'): {m}",
                            read + 1,
                            count + 1
                        ),
                    )
                })?;
                values.push(value);
            }
            count += 1;
        }
        if count != width {
            return Err(BvhError::syntax(
                line,
                format!(
                    "frame {} has {count} values, expected {width} (one per channel in the \
                     hierarchy)",
                    read + 1
                ),
            ));
        }
        read += 1;
    }
    if read < num_frames {
        return Err(BvhError::syntax(
            last_line,
            format!(
                "the file ends after {read} of the {num_frames} frames declared by 'Frames:' at \
                 line {frames_line}: truncated motion",
            ),
        ));
    }
    Ok(MotionSection {
        num_frames,
        frame_time,
        values,
    })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Header {
    Frames,
    FrameTime,
}

impl Header {
    fn label(self) -> &'static str {
        match self {
            Header::Frames => "Frames:",
            Header::FrameTime => "Frame Time:",
        }
    }
}

/// Splits `Frames: 10` / `Frame  Time :0.033` into the header kind and its trimmed value.
fn header(text: &str) -> Option<(Header, &str)> {
    let (key, value) = text.split_once(':')?;
    let mut words = key.split_whitespace();
    let kind = match (words.next(), words.next(), words.next()) {
        (Some(a), None, None) if a.eq_ignore_ascii_case("Frames") => Header::Frames,
        (Some(a), Some(b), None)
            if a.eq_ignore_ascii_case("Frame") && b.eq_ignore_ascii_case("Time") =>
        {
            Header::FrameTime
        }
        _ => return None,
    };
    Some((kind, value.trim()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_lines_tolerate_spacing_and_case() {
        assert_eq!(header("Frames: 10"), Some((Header::Frames, "10")));
        assert_eq!(header("\tframes :3\r"), Some((Header::Frames, "3")));
        assert_eq!(
            header("Frame  Time:\t0.0083333"),
            Some((Header::FrameTime, "0.0083333"))
        );
        assert_eq!(header("Frame Time"), None);
        assert_eq!(header("Frames Time: 1"), None);
        assert_eq!(header("0.1 0.2"), None);
    }
}
