//! A [`ViewInput`] -> the page's data: a JSON header plus base64 blobs, spliced into
//! `web/viewer.html` with `web/viewer.js` inline.
//!
//! Per person: world joint positions from dyad-data's FK ([`Motion::world_positions`],
//! encoded by [`crate::encode`]), one flag byte per frame (bit 0 speaking from
//! [`crate::speech`], bits 1 and 2 left/right foot contact from
//! [`dyad_data::dataset::contacts::foot_contacts`]), and the speech as 16 kHz IMA ADPCM
//! ([`crate::adpcm`]). All persons share one timeline of `frames` frames at `fps`: a shorter
//! motion holds its last pose, a shorter audio track is padded with silence (each a warning).

use crate::encode::{POSITION_STEP, base64, encode_positions, gzip};
use crate::input::{PersonInput, ViewInput};
use crate::speech::speech_activity;
use crate::{ViewError, adpcm};
use dyad_data::audio::resample::{PIPELINE_RATE, to_pipeline_rate};
use dyad_data::dataset::contacts::foot_contacts;
use dyad_data::motion::Motion;
use dyad_data::resample::resample;
use dyad_data::rotation::Vec3;
use serde::Serialize;

const HTML: &str = include_str!("../web/viewer.html");
const JS: &str = include_str!("../web/viewer.js");

/// Person colours, `[pair][person]`, sRGB. The page uses these exact values for the bones and
/// nowhere else (the browser test finds each person by them).
pub const COLORS: [[[u8; 3]; 2]; 2] = [
    [[255, 122, 26], [26, 140, 255]],
    [[224, 60, 170], [40, 200, 110]],
];

/// What was built, for the caller to print.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewReport {
    /// Frames of the shared timeline.
    pub frames: usize,
    pub fps: f64,
    /// Bytes of the page.
    pub bytes: usize,
    /// Bytes of the motion blobs and of the audio blobs, before base64.
    pub motion_bytes: usize,
    pub audio_bytes: usize,
    /// One line per problem that was handled (length mismatches, resampling).
    pub warnings: Vec<String>,
}

#[derive(Serialize)]
struct Meta {
    title: String,
    fps: f64,
    frames: usize,
    step: f64,
    sample_rate: u32,
    pairs: Vec<PairMeta>,
}

#[derive(Serialize)]
struct PairMeta {
    label: String,
    persons: Vec<PersonMeta>,
}

#[derive(Serialize)]
struct PersonMeta {
    name: String,
    color: [u8; 3],
    joints: Vec<String>,
    parents: Vec<i64>,
    /// Blob index of the encoded positions.
    motion: usize,
    /// Blob index of the per-frame flags (gzip).
    flags: usize,
    /// Blob index of the ADPCM speech, when there is any.
    audio: Option<usize>,
    audio_samples: usize,
}

/// The page as one HTML string.
pub fn render(input: &ViewInput) -> Result<(String, ViewReport), ViewError> {
    if input.pairs.is_empty() || input.pairs.len() > 2 {
        return Err(ViewError::PairCount(input.pairs.len()));
    }
    let fps = input.pairs[0].persons[0].motion.fps();
    let mut warnings = Vec::new();
    // Motions at the page's rate, audio at 16 kHz.
    let mut motions: Vec<Vec<Motion>> = Vec::new();
    let mut audios: Vec<Vec<Option<Vec<f32>>>> = Vec::new();
    for pair in &input.pairs {
        let (mut ms, mut auds) = (Vec::new(), Vec::new());
        for person in &pair.persons {
            ms.push(at_fps(person, fps, &mut warnings)?);
            auds.push(match &person.audio {
                Some(a) => Some(
                    to_pipeline_rate(&a.samples, a.sample_rate).map_err(|source| {
                        ViewError::Resample {
                            person: person.name.clone(),
                            source,
                        }
                    })?,
                ),
                None => None,
            });
        }
        motions.push(ms);
        audios.push(auds);
    }
    let samples_per_frame = f64::from(PIPELINE_RATE) / fps;
    let audio_frames = |a: &Vec<f32>| (a.len() as f64 / samples_per_frame).round() as usize;
    let frames = motions
        .iter()
        .flatten()
        .map(Motion::num_frames)
        .chain(audios.iter().flatten().flatten().map(audio_frames))
        .max()
        .unwrap_or(0);
    if frames == 0 {
        return Err(ViewError::Empty);
    }
    let total_samples = (frames as f64 * samples_per_frame).round() as usize;

    let mut blobs: Vec<String> = Vec::new();
    let (mut motion_bytes, mut audio_bytes) = (0usize, 0usize);
    let mut audio_blobs: Vec<(Vec<i16>, usize)> = Vec::new();
    let mut pairs = Vec::new();
    for (p, pair) in input.pairs.iter().enumerate() {
        let mut persons = Vec::new();
        for (i, person) in pair.persons.iter().enumerate() {
            let motion = &motions[p][i];
            let mut positions = motion.world_positions();
            let n = positions.len();
            let a = audios[p][i].as_ref();
            let mut warned = false;
            if let Some(a) = a {
                let af = audio_frames(a);
                if af.abs_diff(n) > 1 {
                    warnings.push(format!(
                        "{}: motion is {n} frames ({:.2} s) but its audio {:.2} s; padding the shorter",
                        person.name,
                        n as f64 / fps,
                        a.len() as f64 / f64::from(PIPELINE_RATE)
                    ));
                    warned = true;
                }
            }
            if n + 1 < frames && !warned {
                warnings.push(format!(
                    "{}: motion is {n} frames, the page {frames} (a longer track beside it); \
                     holding its last pose",
                    person.name
                ));
            }
            if n < frames {
                let last = positions.last().cloned().ok_or(ViewError::Empty)?;
                positions.resize(frames, last);
            }
            let joints = motion.skeleton().len();
            let gz = encode_positions(&positions, joints);
            motion_bytes += gz.len();
            let motion_blob = push(&mut blobs, &gz);

            let activity = match a {
                Some(a) => speech_activity(a, PIPELINE_RATE, fps.round() as u32, frames).map_err(
                    |source| ViewError::Resample {
                        person: person.name.clone(),
                        source,
                    },
                )?,
                None => crate::speech::SpeechActivity {
                    energy_db: vec![0.0; frames],
                    speaking: vec![false; frames],
                },
            };
            let contacts = foot_contacts(motion.skeleton(), &positions);
            let flags: Vec<u8> = (0..frames)
                .map(|f| {
                    u8::from(activity.speaking[f])
                        | (u8::from(contacts[f][0] > 0.5) << 1)
                        | (u8::from(contacts[f][1] > 0.5) << 2)
                })
                .collect();
            let flags_blob = push(&mut blobs, &gzip(&flags));

            let (audio, audio_samples) = match a {
                Some(a) => {
                    let mut pcm = adpcm::to_i16(a);
                    pcm.resize(total_samples, 0);
                    // The same speech in both pairs (generated vs ground truth) is stored once.
                    let blob = match audio_blobs.iter().find(|(s, _)| *s == pcm) {
                        Some((_, b)) => *b,
                        None => {
                            let bytes = adpcm::encode(&pcm);
                            audio_bytes += bytes.len();
                            let b = push(&mut blobs, &bytes);
                            audio_blobs.push((pcm, b));
                            b
                        }
                    };
                    (Some(blob), total_samples)
                }
                None => (None, 0),
            };
            let skeleton = motion.skeleton();
            persons.push(PersonMeta {
                name: person.name.clone(),
                color: COLORS[p][i],
                joints: skeleton.names().map(str::to_string).collect(),
                parents: (0..joints)
                    .map(|j| skeleton.parent(j).map_or(-1, |q| q as i64))
                    .collect(),
                motion: motion_blob,
                flags: flags_blob,
                audio,
                audio_samples,
            });
        }
        pairs.push(PairMeta {
            label: pair.label.clone(),
            persons,
        });
    }
    let meta = Meta {
        title: input.title.clone(),
        fps,
        frames,
        step: POSITION_STEP,
        sample_rate: PIPELINE_RATE,
        pairs,
    };
    let json = serde_json::to_string(&meta)
        .expect("the page header is plain data")
        .replace("</", "<\\/");
    let mut blob_html = String::with_capacity(blobs.iter().map(|b| b.len() + 64).sum());
    for (k, b) in blobs.iter().enumerate() {
        blob_html.push_str(&format!(
            "<script type=\"application/octet-stream\" id=\"dyad-blob-{k}\">{b}</script>\n"
        ));
    }
    let script = JS.replace("</script", "<\\/script");
    let html = fill(
        HTML,
        &[
            ("{{TITLE}}", &escape_html(&input.title)),
            ("{{META}}", &json),
            ("{{BLOBS}}", &blob_html),
            ("{{SCRIPT}}", &script),
        ],
    );
    let report = ViewReport {
        frames,
        fps,
        bytes: html.len(),
        motion_bytes,
        audio_bytes,
        warnings,
    };
    Ok((html, report))
}

/// Replaces each placeholder of `template` once, scanning only the template (values may hold
/// placeholder-like text).
fn fill(template: &str, values: &[(&str, &str)]) -> String {
    let mut out =
        String::with_capacity(template.len() + values.iter().map(|v| v.1.len()).sum::<usize>());
    let mut rest = template;
    for (key, value) in values {
        let at = rest
            .find(key)
            .expect("web/viewer.html holds each placeholder once, in this order");
        out.push_str(&rest[..at]);
        out.push_str(value);
        rest = &rest[at + key.len()..];
    }
    out.push_str(rest);
    out
}

fn push(blobs: &mut Vec<String>, bytes: &[u8]) -> usize {
    blobs.push(base64(bytes));
    blobs.len() - 1
}

fn at_fps(person: &PersonInput, fps: f64, warnings: &mut Vec<String>) -> Result<Motion, ViewError> {
    let m = &person.motion;
    if (m.fps() - fps).abs() < 1e-9 {
        return Ok(m.clone());
    }
    warnings.push(format!(
        "{}: motion at {} fps, resampled to the page's {fps} fps",
        person.name,
        m.fps()
    ));
    resample(m, fps).map_err(|source| ViewError::Motion {
        person: person.name.clone(),
        source,
    })
}

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// World positions `[frames][joints]` of `motion` padded to `frames` by holding the last pose:
/// what the page shows (tests compare the page against it).
pub fn padded_positions(motion: &Motion, frames: usize) -> Vec<Vec<Vec3>> {
    let mut p = motion.world_positions();
    if let Some(last) = p.last().cloned() {
        p.resize(frames.max(p.len()), last);
    }
    p
}
