//! The ground-truth sidecar `<dir>/synth_truth.json`: what the generator scripted, so that
//! tests and metrics can check that structure survives loading, retargeting and learning.
//!
//! In: the scripts, scenes and file names of a generated set. Out: [`SynthTruth`], written
//! as pretty JSON (serde_json; field order fixed by these structs, so the bytes are
//! deterministic). All times are seconds from the clip start; positions are metres in the
//! clip's world frame (the InterAct BVH root positions are in that frame too, / 100 for cm);
//! paths are relative to `<dir>` with `/` separators.

use super::config::{InteractionKind, SynthConfig};
use super::scene::{Phase, PhaseKind, Scene};
use super::script::{PersonScript, Span};
use dyad_data::rotation::Vec3;
use serde::{Deserialize, Serialize};

/// Version of the sidecar's layout; bumped on any change of meaning.
pub const TRUTH_FORMAT: u32 = 1;

fn first_generator() -> u32 {
    1
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynthTruth {
    pub format: u32,
    /// The generator version that made the set ([`crate::GENERATOR_VERSION`]); sidecars of
    /// the generator before versions have none and read as 1.
    #[serde(default = "first_generator")]
    pub generator: u32,
    /// The config the set was generated with (including the seed).
    pub config: SynthConfig,
    pub conversations: Vec<ConversationTruth>,
    pub beat: Vec<BeatTruth>,
}

/// One two-person conversation of the InterAct layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConversationTruth {
    /// `<date>_<scenario>`, the pairing key of the InterAct loader.
    pub name: String,
    pub date: String,
    pub scenario: String,
    pub fps: f64,
    pub frames: usize,
    pub seconds: f64,
    /// Person 0 and person 1.
    pub persons: Vec<PersonTruth>,
    pub phases: Vec<PhaseTruth>,
    pub events: Vec<EventTruth>,
}

/// What one person says and does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonTruth {
    pub actor: String,
    /// The person's BVH and WAV, relative to the output directory.
    pub bvh: String,
    pub wav: String,
    /// Every syllable onset (own speech and backchannels), sorted.
    pub syllable_onsets: Vec<f64>,
    /// The stressed subset (bigger strokes, speaker nods).
    pub stressed_onsets: Vec<f64>,
    /// Own phrases (not backchannels): the hands gesture over these while standing.
    pub phrases: Vec<Span>,
    pub backchannels: Vec<Span>,
    /// Speaking turns; the other person listens.
    pub turns: Vec<Span>,
    /// Nods made while listening, in the partner's pauses.
    pub listener_nods: Vec<Span>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseTruth {
    pub kind: PhaseKind,
    pub start: f64,
    pub end: f64,
}

/// A scripted interaction. Hands move in over `[start, contact_start]`, touch over
/// `[contact_start, contact_end]` and withdraw until `end`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventTruth {
    pub kind: InteractionKind,
    pub start: f64,
    pub end: f64,
    pub contact_start: f64,
    pub contact_end: f64,
    /// World point (metres) the hands meet at; `null` for a wave (no contact).
    pub meeting_point: Option<[f64; 3]>,
    /// The joints that meet, `[person 0, person 1]` lists (empty for a wave).
    pub hands: Vec<Vec<String>>,
}

/// One single-person clip of the BEAT layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeatTruth {
    /// `<id>_<name>_<type>_<start>_<end>`, the file stem.
    pub clip: String,
    pub speaker_id: usize,
    pub name: String,
    /// `train` or `test` (as written to `train_test_split.csv` when that is enabled).
    pub split: String,
    pub fps: f64,
    pub frames: usize,
    pub seconds: f64,
    /// BVH, WAV and speech script of the speaker (`actor` is the speaker name).
    pub person: PersonTruth,
    /// The clip before retargeting: the Mixamo rig (plain names, cm, XYZ), same fps.
    pub truth_bvh: String,
}

impl PersonTruth {
    pub fn new(actor: &str, bvh: String, wav: String, s: &PersonScript) -> PersonTruth {
        let round = |v: f64| (v * 1e6).round() / 1e6;
        let span = |s: Span| Span::new(round(s.start), round(s.end));
        PersonTruth {
            actor: actor.to_string(),
            bvh,
            wav,
            syllable_onsets: {
                let mut o: Vec<f64> = s.onsets().into_iter().map(round).collect();
                o.sort_by(f64::total_cmp);
                o
            },
            stressed_onsets: s
                .syllables()
                .filter(|x| x.stress)
                .map(|x| round(x.onset))
                .collect(),
            phrases: s
                .phrases
                .iter()
                .filter(|p| !p.backchannel)
                .map(|p| span(p.span()))
                .collect(),
            backchannels: s
                .phrases
                .iter()
                .filter(|p| p.backchannel)
                .map(|p| span(p.span()))
                .collect(),
            turns: s.turns.iter().copied().map(span).collect(),
            listener_nods: s.listener_nods.iter().copied().map(span).collect(),
        }
    }
}

pub fn phases(scene: &Scene) -> Vec<PhaseTruth> {
    scene
        .phases
        .iter()
        .map(|&Phase { kind, span }| PhaseTruth {
            kind,
            start: span.start,
            end: span.end,
        })
        .collect()
}

pub fn event(
    kind: InteractionKind,
    span: Span,
    contact: Span,
    meeting: Option<Vec3>,
) -> EventTruth {
    let hands = match kind {
        InteractionKind::Wave => vec![],
        InteractionKind::Handshake | InteractionKind::HighFive => {
            vec![vec!["RightHand".to_string()], vec!["RightHand".to_string()]]
        }
        InteractionKind::Hug => {
            let both = vec!["LeftHand".to_string(), "RightHand".to_string()];
            vec![both.clone(), both]
        }
    };
    EventTruth {
        kind,
        start: span.start,
        end: span.end,
        contact_start: contact.start,
        contact_end: contact.end,
        meeting_point: meeting.map(|m| m.to_array()),
        hands,
    }
}

impl SynthTruth {
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self)
            .expect("the sidecar has only plain data and finite numbers");
        s.push('\n');
        s
    }

    pub fn from_json(text: &str) -> Result<SynthTruth, serde_json::Error> {
        serde_json::from_str(text)
    }

    /// Reads `<dir>/synth_truth.json` of a generated set.
    pub fn load(dir: &std::path::Path) -> Result<SynthTruth, super::SynthError> {
        let path = dir.join(super::SIDECAR);
        let text = std::fs::read_to_string(&path).map_err(|source| super::SynthError::Io {
            action: "read",
            path: path.clone(),
            source,
        })?;
        let truth = SynthTruth::from_json(&text).map_err(|e| super::SynthError::Sidecar {
            path: path.clone(),
            message: e.to_string(),
        })?;
        if truth.format != TRUTH_FORMAT {
            let message = format!(
                "sidecar format {} but this build reads format {TRUTH_FORMAT}; re-run `dyad synth`",
                truth.format
            );
            return Err(super::SynthError::Sidecar { path, message });
        }
        Ok(truth)
    }
}
