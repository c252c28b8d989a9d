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
    let (motions, audios) = at_page_rates(input, fps, &mut warnings)?;
    let samples_per_frame = f64::from(PIPELINE_RATE) / fps;
    let frames = motions
        .iter()
        .flatten()
        .map(Motion::num_frames)
        .chain(
            audios
                .iter()
                .flatten()
                .flatten()
                .map(|a| audio_frames(a, samples_per_frame)),
        )
        .max()
        .unwrap_or(0);
    if frames == 0 {
        return Err(ViewError::Empty);
    }
    let timeline = Timeline {
        fps,
        frames,
        samples_per_frame,
        total_samples: (frames as f64 * samples_per_frame).round() as usize,
    };

    let mut blobs = Blobs::default();
    let mut pairs = Vec::new();
    for (p, pair) in input.pairs.iter().enumerate() {
        let mut persons = Vec::new();
        for (i, person) in pair.persons.iter().enumerate() {
            let track = Track {
                person,
                motion: &motions[p][i],
                audio: audios[p][i].as_deref(),
                color: COLORS[p][i],
            };
            persons.push(person_meta(&track, &timeline, &mut blobs, &mut warnings)?);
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
    let html = page_html(&input.title, &meta, &blobs.base64);
    let report = ViewReport {
        frames,
        fps,
        bytes: html.len(),
        motion_bytes: blobs.motion_bytes,
        audio_bytes: blobs.audio_bytes,
        warnings,
    };
    Ok((html, report))
}

/// Per pair and person: the audio at 16 kHz, when the person has any.
type Audios = Vec<Vec<Option<Vec<f32>>>>;

/// Per pair and person: the motion at the page's rate and the audio at 16 kHz.
fn at_page_rates(
    input: &ViewInput,
    fps: f64,
    warnings: &mut Vec<String>,
) -> Result<(Vec<Vec<Motion>>, Audios), ViewError> {
    let mut motions: Vec<Vec<Motion>> = Vec::new();
    let mut audios: Audios = Vec::new();
    for pair in &input.pairs {
        let (mut ms, mut auds) = (Vec::new(), Vec::new());
        for person in &pair.persons {
            ms.push(at_fps(person, fps, warnings)?);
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
    Ok((motions, audios))
}

/// Frames of motion that `audio` at 16 kHz spans.
fn audio_frames(audio: &[f32], samples_per_frame: f64) -> usize {
    (audio.len() as f64 / samples_per_frame).round() as usize
}

/// The page's shared timeline.
struct Timeline {
    fps: f64,
    frames: usize,
    samples_per_frame: f64,
    /// Audio samples at 16 kHz that span `frames`.
    total_samples: usize,
}

/// One person's input at the page's rates.
struct Track<'a> {
    person: &'a PersonInput,
    motion: &'a Motion,
    audio: Option<&'a [f32]>,
    color: [u8; 3],
}

/// The page's blobs (base64) in the order they were added, and the byte counts the report
/// gives.
#[derive(Default)]
struct Blobs {
    base64: Vec<String>,
    motion_bytes: usize,
    audio_bytes: usize,
    /// Speech already stored, with its blob index: the same speech in both pairs (generated
    /// vs ground truth) is stored once.
    audio: Vec<(Vec<i16>, usize)>,
}

impl Blobs {
    fn push(&mut self, bytes: &[u8]) -> usize {
        self.base64.push(base64(bytes));
        self.base64.len() - 1
    }
}

/// One person's blobs (positions, flags, speech) added to `blobs`, and its header entry.
fn person_meta(
    track: &Track,
    timeline: &Timeline,
    blobs: &mut Blobs,
    warnings: &mut Vec<String>,
) -> Result<PersonMeta, ViewError> {
    let (person, motion, a) = (track.person, track.motion, track.audio);
    let (fps, frames) = (timeline.fps, timeline.frames);
    let mut positions = motion.world_positions();
    let n = positions.len();
    let mut warned = false;
    if let Some(a) = a {
        let af = audio_frames(a, timeline.samples_per_frame);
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
    blobs.motion_bytes += gz.len();
    let motion_blob = blobs.push(&gz);

    let flags = frame_flags(track, &positions, timeline)?;
    let flags_blob = blobs.push(&gzip(&flags));

    let (audio, audio_samples) = match a {
        Some(a) => {
            let mut pcm = adpcm::to_i16(a);
            pcm.resize(timeline.total_samples, 0);
            let blob = match blobs.audio.iter().find(|(s, _)| *s == pcm) {
                Some((_, b)) => *b,
                None => {
                    let bytes = adpcm::encode(&pcm);
                    blobs.audio_bytes += bytes.len();
                    let b = blobs.push(&bytes);
                    blobs.audio.push((pcm, b));
                    b
                }
            };
            (Some(blob), timeline.total_samples)
        }
        None => (None, 0),
    };
    let skeleton = motion.skeleton();
    Ok(PersonMeta {
        name: person.name.clone(),
        color: track.color,
        joints: skeleton.names().map(str::to_string).collect(),
        parents: (0..joints)
            .map(|j| skeleton.parent(j).map_or(-1, |q| q as i64))
            .collect(),
        motion: motion_blob,
        flags: flags_blob,
        audio,
        audio_samples,
    })
}

/// One byte per frame: bit 0 speaking, bits 1 and 2 left/right foot contact.
fn frame_flags(
    track: &Track,
    positions: &[Vec<Vec3>],
    timeline: &Timeline,
) -> Result<Vec<u8>, ViewError> {
    let frames = timeline.frames;
    let activity = match track.audio {
        Some(a) => speech_activity(a, PIPELINE_RATE, timeline.fps.round() as u32, frames).map_err(
            |source| ViewError::Resample {
                person: track.person.name.clone(),
                source,
            },
        )?,
        None => crate::speech::SpeechActivity {
            energy_db: vec![0.0; frames],
            speaking: vec![false; frames],
        },
    };
    let contacts = foot_contacts(track.motion.skeleton(), positions);
    Ok((0..frames)
        .map(|f| {
            u8::from(activity.speaking[f])
                | (u8::from(contacts[f][0] > 0.5) << 1)
                | (u8::from(contacts[f][1] > 0.5) << 2)
        })
        .collect())
}

/// The HTML template filled with the title, the JSON header, the blobs and the script.
fn page_html(title: &str, meta: &Meta, blobs: &[String]) -> String {
    let json = serde_json::to_string(meta)
        .expect("the page header is plain data")
        .replace("</", "<\\/");
    let mut blob_html = String::with_capacity(blobs.iter().map(|b| b.len() + 64).sum());
    for (k, b) in blobs.iter().enumerate() {
        blob_html.push_str(&format!(
            "<script type=\"application/octet-stream\" id=\"dyad-blob-{k}\">{b}</script>\n"
        ));
    }
    let script = JS.replace("</script", "<\\/script");
    fill(
        HTML,
        &[
            ("{{TITLE}}", &escape_html(title)),
            ("{{META}}", &json),
            ("{{BLOBS}}", &blob_html),
            ("{{SCRIPT}}", &script),
        ],
    )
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
