//! The BVH reader: text or file in, [`Bvh`] out.
//!
//! In: BVH text ([`parse`]) or a path ([`read`]; bytes are checked for UTF-8 with the line of
//! the first bad byte). Out: a [`Bvh`] whose invariants ([`Bvh::validate`]) hold, or a
//! [`BvhError`] naming the line and what was expected there.
//!
//! The hierarchy is read token by token with an explicit stack of open joints (no
//! recursion, so arbitrarily deep nesting cannot overflow); the motion section is
//! line-oriented and lives in [`super::motion`].

use std::path::Path;

use super::error::show;
use super::lexer::{Lexer, Token};
use super::motion::parse_motion;
use super::{Bvh, BvhError, BvhJoint, Channel};

/// Parses BVH text. Errors carry a 1-based line number ([`BvhError::line`]).
pub fn parse(text: &str) -> Result<Bvh, BvhError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lexer = Lexer::new(text);
    let joints = parse_hierarchy(&mut lexer)?;
    let motion_line = lexer.last_content_line();
    let motion = parse_motion(lexer.into_remaining_lines(), &joints, motion_line)?;
    Ok(Bvh {
        joints,
        frame_time: motion.frame_time,
        num_frames: motion.num_frames,
        motion: motion.values,
    })
}

/// Reads and parses a BVH file; every error names `path`.
pub fn read(path: &Path) -> Result<Bvh, BvhError> {
    let bytes = std::fs::read(path).map_err(|cause| BvhError::Io {
        action: "read",
        path: path.to_path_buf(),
        cause,
    })?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let good = bytes.get(..e.valid_up_to()).unwrap_or_default();
        let line = 1 + good.iter().filter(|&&b| b == b'\n').count();
        BvhError::syntax(
            line,
            format!(
                "invalid UTF-8 at byte {}: a BVH file is plain text (is this the right file?)",
                e.valid_up_to()
            ),
        )
        .in_file(path)
    })?;
    parse(text).map_err(|e| e.in_file(path))
}

/// A joint whose `{` has been read but not its `}`.
struct Open {
    joint: usize,
    line: usize,
    has_offset: bool,
    has_channels: bool,
    has_children: bool,
}

fn parse_hierarchy(lx: &mut Lexer<'_>) -> Result<Vec<BvhJoint>, BvhError> {
    match lx.next_token() {
        Some(t) if t.is("HIERARCHY") => {}
        Some(t) => {
            return Err(BvhError::syntax(
                t.line,
                format!(
                    "expected 'HIERARCHY' at the start of a BVH file, found {}",
                    show(t.text)
                ),
            ));
        }
        None => return Err(BvhError::syntax(1, "empty file: expected 'HIERARCHY'")),
    }
    let root = expect_token(lx, "'ROOT' after 'HIERARCHY'")?;
    if !root.is("ROOT") {
        return Err(BvhError::syntax(
            root.line,
            format!(
                "expected 'ROOT <name>' after 'HIERARCHY', found {}",
                show(root.text)
            ),
        ));
    }
    let mut joints = Vec::new();
    let mut stack = vec![open_joint(lx, &mut joints, None, root.line)?];

    while let Some(top) = stack.last_mut() {
        let name = &joints[top.joint].name;
        let t = lx.next_token().ok_or_else(|| {
            BvhError::syntax(
                lx.last_content_line(),
                format!(
                    "the file ends inside joint '{name}' (opened at line {}): expected '}}'",
                    top.line
                ),
            )
        })?;
        if t.is("OFFSET") {
            if top.has_offset || top.has_children {
                return Err(BvhError::syntax(
                    t.line,
                    format!(
                        "unexpected OFFSET: joint '{name}' has one OFFSET, before its children"
                    ),
                ));
            }
            top.has_offset = true;
            joints[top.joint].offset = read_vec3(lx, "OFFSET")?;
        } else if t.is("CHANNELS") {
            if top.has_channels || top.has_children {
                return Err(BvhError::syntax(
                    t.line,
                    format!(
                        "unexpected CHANNELS: joint '{name}' has one CHANNELS line, before its \
                         children"
                    ),
                ));
            }
            top.has_channels = true;
            joints[top.joint].channels = read_channels(lx)?;
        } else if t.is("JOINT") {
            require_offset(top, name, &t)?;
            top.has_children = true;
            let parent = top.joint;
            stack.push(open_joint(lx, &mut joints, Some(parent), t.line)?);
        } else if t.is("End") {
            require_offset(top, name, &t)?;
            if joints[top.joint].end_site.is_some() {
                return Err(BvhError::syntax(
                    t.line,
                    format!("joint '{name}' already has an End Site; a joint has at most one"),
                ));
            }
            top.has_children = true;
            joints[top.joint].end_site = Some(read_end_site(lx)?);
        } else if t.text == "}" {
            require_offset(top, name, &t)?;
            stack.pop();
        } else if t.is("MOTION") || t.is("ROOT") {
            return Err(BvhError::syntax(
                t.line,
                format!(
                    "found {} while joint '{name}' (opened at line {}) is still open: \
                     a '}}' is missing",
                    show(t.text),
                    top.line
                ),
            ));
        } else {
            return Err(BvhError::syntax(
                t.line,
                format!(
                    "unknown token {} in joint '{name}': expected OFFSET, CHANNELS, JOINT, \
                     End Site or '}}'",
                    show(t.text)
                ),
            ));
        }
    }

    match lx.next_token() {
        Some(t) if t.is("MOTION") => {
            if let Some(extra) = lx.next_on_line() {
                return Err(BvhError::syntax(
                    extra.line,
                    format!(
                        "unexpected {} after MOTION: it stands on its own line",
                        show(extra.text)
                    ),
                ));
            }
            Ok(joints)
        }
        Some(t) if t.is("ROOT") => Err(BvhError::syntax(
            t.line,
            "a second ROOT: several skeletons in one file are not supported; split the file \
             into one BVH per ROOT",
        )),
        Some(t) => Err(BvhError::syntax(
            t.line,
            format!(
                "expected 'MOTION' after the hierarchy (the root's closing '}}'), found {}",
                show(t.text)
            ),
        )),
        None => Err(BvhError::syntax(
            lx.last_content_line(),
            "the file ends after the hierarchy: expected 'MOTION', 'Frames:' and 'Frame Time:'",
        )),
    }
}

/// Reads `<name> {` after ROOT/JOINT, adds the joint and returns its open block.
fn open_joint(
    lx: &mut Lexer<'_>,
    joints: &mut Vec<BvhJoint>,
    parent: Option<usize>,
    line: usize,
) -> Result<Open, BvhError> {
    let name = expect_token(lx, "a joint name")?;
    if name.text == "{" || name.text == "}" {
        return Err(BvhError::syntax(
            name.line,
            format!(
                "expected a joint name after ROOT/JOINT, found {}",
                show(name.text)
            ),
        ));
    }
    match lx.next_on_line() {
        Some(t) if t.text == "{" => {}
        Some(t) => {
            return Err(BvhError::syntax(
                t.line,
                format!(
                    "expected '{{' after joint name {}, found {} on the same line: joint names \
                     are one token without spaces",
                    show(name.text),
                    show(t.text)
                ),
            ));
        }
        None => expect_brace(lx, &format!("joint '{}'", name.text))?,
    }
    joints.push(BvhJoint {
        name: name.text.to_string(),
        parent,
        offset: [0.0; 3],
        channels: Vec::new(),
        end_site: None,
    });
    Ok(Open {
        joint: joints.len() - 1,
        line,
        has_offset: false,
        has_channels: false,
        has_children: false,
    })
}

fn require_offset(top: &Open, name: &str, t: &Token<'_>) -> Result<(), BvhError> {
    if top.has_offset {
        return Ok(());
    }
    Err(BvhError::syntax(
        t.line,
        format!(
            "joint '{name}' has no OFFSET: expected 'OFFSET x y z' before {}",
            show(t.text)
        ),
    ))
}

/// Reads `Site { OFFSET x y z }` after the `End` token.
fn read_end_site(lx: &mut Lexer<'_>) -> Result<[f64; 3], BvhError> {
    let site = expect_token(lx, "'Site' after 'End'")?;
    if !site.is("Site") {
        return Err(BvhError::syntax(
            site.line,
            format!(
                "expected 'End Site', found 'End' followed by {}",
                show(site.text)
            ),
        ));
    }
    expect_brace(lx, "End Site")?;
    let offset = expect_token(lx, "'OFFSET x y z' in End Site")?;
    if !offset.is("OFFSET") {
        return Err(BvhError::syntax(
            offset.line,
            format!(
                "expected 'OFFSET x y z' in End Site, found {}",
                show(offset.text)
            ),
        ));
    }
    let v = read_vec3(lx, "End Site OFFSET")?;
    let close = expect_token(lx, "'}' closing End Site")?;
    if close.text != "}" {
        return Err(BvhError::syntax(
            close.line,
            format!(
                "expected '}}' closing End Site after its OFFSET, found {}",
                show(close.text)
            ),
        ));
    }
    Ok(v)
}

/// Reads `n name1 .. namen` after CHANNELS; at most six, each at most once.
fn read_channels(lx: &mut Lexer<'_>) -> Result<Vec<Channel>, BvhError> {
    let count = expect_token(lx, "a channel count after CHANNELS")?;
    let n: usize = count.text.parse().map_err(|_| {
        BvhError::syntax(
            count.line,
            format!(
                "expected a whole channel count after CHANNELS, found {}",
                show(count.text)
            ),
        )
    })?;
    if n > Channel::ALL.len() {
        return Err(BvhError::syntax(
            count.line,
            format!("CHANNELS {n}: a joint has at most 6 channels (3 positions, 3 rotations)"),
        ));
    }
    let mut channels = Vec::with_capacity(n);
    for k in 0..n {
        let what = format!("channel {} of {n}", k + 1);
        let t = expect_token(lx, &what)?;
        let c: Channel = t
            .text
            .parse()
            .map_err(|e| BvhError::syntax(t.line, format!("CHANNELS {n}: {what} is wrong: {e}")))?;
        if channels.contains(&c) {
            return Err(BvhError::syntax(
                t.line,
                format!("channel {c} is listed twice"),
            ));
        }
        channels.push(c);
    }
    Ok(channels)
}

fn read_vec3(lx: &mut Lexer<'_>, what: &str) -> Result<[f64; 3], BvhError> {
    let mut v = [0.0; 3];
    for (slot, axis) in v.iter_mut().zip(["x", "y", "z"]) {
        let t = expect_token(lx, &format!("{what} {axis}"))?;
        *slot = parse_finite(&t)
            .map_err(|m| BvhError::syntax(t.line, format!("{what} {axis}: {m}")))?;
    }
    Ok(v)
}

/// Parses a finite f64 (`1e-5`, `-2.5E+01`, `.5` accepted; NaN and infinities refused).
pub(crate) fn parse_finite(t: &Token<'_>) -> Result<f64, String> {
    match t.text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("{} is not a finite number", show(t.text))),
        Err(_) => Err(format!("expected a number, found {}", show(t.text))),
    }
}

fn expect_token<'a>(lx: &mut Lexer<'a>, what: &str) -> Result<Token<'a>, BvhError> {
    lx.next_token().ok_or_else(|| {
        BvhError::syntax(
            lx.last_content_line(),
            format!("the file ends early: expected {what}"),
        )
    })
}

fn expect_brace(lx: &mut Lexer<'_>, what: &str) -> Result<(), BvhError> {
    let t = expect_token(lx, &format!("'{{' opening {what}"))?;
    if t.text == "{" {
        Ok(())
    } else {
        Err(BvhError::syntax(
            t.line,
            format!("expected '{{' opening {what}, found {}", show(t.text)),
        ))
    }
}
