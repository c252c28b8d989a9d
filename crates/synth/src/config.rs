//! [`SynthConfig`]: every knob of the synthetic dataset, with its default and why.
//!
//! In: a TOML table (all keys optional, unknown keys are errors) or `SynthConfig::default()`
//! plus command-line overrides. Out: a validated config; [`SynthConfig::validate`] names the
//! key and the allowed range of anything out of range.
//!
//! ```toml
//! seed = 7
//! pairs = 2
//! seconds = 30.0
//! beat_clips = 0
//! interactions = ["handshake", "hug"]
//! ```

use super::SynthError;
use serde::{Deserialize, Serialize};

/// The scripted physical interactions (SPEC 3.3, the paper's InterAct++ actions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InteractionKind {
    /// Right hand to right hand at waist height, pumped; the hands meet between the persons.
    Handshake,
    /// Both persons wave with the right hand raised beside the head, at a distance: no contact
    /// (its `meeting_point` in the sidecar is `null`).
    Wave,
    /// Right hand to right hand above head height, a short touch.
    HighFive,
    /// Both arms around the partner's back; the meeting point is between the chests.
    Hug,
}

impl InteractionKind {
    pub const ALL: [InteractionKind; 4] = [
        InteractionKind::Handshake,
        InteractionKind::Wave,
        InteractionKind::HighFive,
        InteractionKind::Hug,
    ];

    pub fn name(self) -> &'static str {
        match self {
            InteractionKind::Handshake => "handshake",
            InteractionKind::Wave => "wave",
            InteractionKind::HighFive => "high_five",
            InteractionKind::Hug => "hug",
        }
    }

    /// Whether both persons' hands touch.
    pub fn has_contact(self) -> bool {
        self != InteractionKind::Wave
    }
}

/// Shortest conversation the scene script fits into (stand, approach, face with one
/// interaction, turn, walk side by side, turn to face, face with a second interaction).
pub const MIN_CONVERSATION_SECONDS: f64 = 16.0;
/// Shortest BEAT-layout clip.
pub const MIN_BEAT_SECONDS: f64 = 2.0;
/// Longest clip of either layout (a clip is generated in memory: 10 min of audio is ~80 MB).
pub const MAX_SECONDS: f64 = 600.0;

/// The synthetic dataset's knobs. Defaults make a set that generates in about a second and
/// still has every behaviour in it (see `dyad synth --help`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SynthConfig {
    /// Root seed; every random choice comes from a named ChaCha8 stream derived from it.
    pub seed: u64,
    /// Two-person conversations in the InterAct layout (two BVH + two WAV files each).
    pub pairs: usize,
    /// Length of each conversation in seconds (at least 16: the scene script needs it).
    pub seconds: f64,
    /// Single-person clips in the BEAT layout (120 fps, BEAT rig).
    pub beat_clips: usize,
    /// Length of each BEAT clip in seconds. Shorter than `seconds` by default because a
    /// 120 fps, 75-joint BVH is ~4x the bytes per second of a 30 fps InterAct one.
    pub beat_seconds: f64,
    /// Distinct BEAT speakers the clips are spread over round-robin (`<speaker_id>/`
    /// folders); with fewer clips than speakers, one speaker per clip.
    pub beat_speakers: usize,
    /// Write `beat/train_test_split.csv` (BEAT's `id,type` format: the last clip of every
    /// speaker is `test`, the rest `train`). With `false` the loader's seeded 8:2 split applies.
    pub beat_split_csv: bool,
    /// Actors that the conversations draw their two persons from (`A01`, `A02`, ...).
    pub actors: usize,
    /// Syllable rate range in Hz (SPEC 3.3: voiced syllables at 3-6 Hz).
    pub syllable_rate: [f64; 2],
    /// Length range of one speaking turn in seconds.
    pub turn_seconds: [f64; 2],
    /// Chance that the listener answers a speaker's pause with a one- or two-syllable
    /// backchannel ("mm-hm").
    pub backchannel_probability: f64,
    /// Chance that the listener nods in a speaker's pause.
    pub listener_nod_probability: f64,
    /// Peak-to-peak of the uniform noise floor added to the audio (full scale = 1).
    pub noise_amplitude: f64,
    /// Mean walking speed in m/s while walking side by side.
    pub walk_speed: f64,
    /// Interactions the two scripted moments of each conversation are drawn from. A wave
    /// happens at a distance, so it is only scheduled while standing apart; the others need
    /// the persons close.
    pub interactions: Vec<InteractionKind>,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            pairs: 4,
            seconds: 20.0,
            beat_clips: 2,
            beat_seconds: 8.0,
            beat_speakers: 2,
            beat_split_csv: true,
            actors: 4,
            syllable_rate: [3.0, 6.0],
            turn_seconds: [2.0, 5.0],
            backchannel_probability: 0.25,
            listener_nod_probability: 0.7,
            noise_amplitude: 0.002,
            walk_speed: 0.7,
            interactions: InteractionKind::ALL.to_vec(),
        }
    }
}

fn bad(key: &str, message: String) -> SynthError {
    SynthError::Config {
        key: key.to_string(),
        message,
    }
}

impl SynthConfig {
    /// Parses a TOML config; `origin` names the file in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<SynthConfig, SynthError> {
        let cfg: SynthConfig = toml::from_str(text).map_err(|e| {
            let e = dyad_fs::toml_error::one_line(text, &e);
            bad(origin, format!("not a valid synth config: {e}"))
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every knob; the error names the key and what is allowed.
    pub fn validate(&self) -> Result<(), SynthError> {
        if self.pairs == 0 && self.beat_clips == 0 {
            return Err(bad(
                "pairs",
                "pairs and beat_clips are both 0: nothing to generate".into(),
            ));
        }
        if self.pairs > 0
            && !(self.seconds.is_finite()
                && (MIN_CONVERSATION_SECONDS..=MAX_SECONDS).contains(&self.seconds))
        {
            return Err(bad(
                "seconds",
                format!(
                    "must be in [{MIN_CONVERSATION_SECONDS}, {MAX_SECONDS}], got {}",
                    self.seconds
                ),
            ));
        }
        if self.beat_clips > 0
            && !(self.beat_seconds.is_finite()
                && (MIN_BEAT_SECONDS..=MAX_SECONDS).contains(&self.beat_seconds))
        {
            return Err(bad(
                "beat_seconds",
                format!(
                    "must be in [{MIN_BEAT_SECONDS}, {MAX_SECONDS}], got {}",
                    self.beat_seconds
                ),
            ));
        }
        if self.pairs > 999 {
            return Err(bad(
                "pairs",
                format!(
                    "at most 999 (scenario ids are 3 digits), got {}",
                    self.pairs
                ),
            ));
        }
        if !(1..=30).contains(&self.beat_speakers) {
            return Err(bad(
                "beat_speakers",
                format!(
                    "must be in [1, 30] (BEAT has 30 English speakers), got {}",
                    self.beat_speakers
                ),
            ));
        }
        if !(2..=99).contains(&self.actors) {
            return Err(bad(
                "actors",
                format!("must be in [2, 99], got {}", self.actors),
            ));
        }
        let [lo, hi] = self.syllable_rate;
        if !(lo.is_finite() && hi.is_finite() && 1.0 <= lo && lo <= hi && hi <= 10.0) {
            return Err(bad(
                "syllable_rate",
                format!("must be [lo, hi] with 1 <= lo <= hi <= 10 Hz, got [{lo}, {hi}]"),
            ));
        }
        let [lo, hi] = self.turn_seconds;
        if !(lo.is_finite() && hi.is_finite() && 0.5 <= lo && lo <= hi && hi <= 60.0) {
            return Err(bad(
                "turn_seconds",
                format!("must be [lo, hi] with 0.5 <= lo <= hi <= 60 s, got [{lo}, {hi}]"),
            ));
        }
        for (key, p) in [
            ("backchannel_probability", self.backchannel_probability),
            ("listener_nod_probability", self.listener_nod_probability),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(bad(
                    key,
                    format!("must be a probability in [0, 1], got {p}"),
                ));
            }
        }
        if !(0.0..=0.5).contains(&self.noise_amplitude) {
            return Err(bad(
                "noise_amplitude",
                format!("must be in [0, 0.5], got {}", self.noise_amplitude),
            ));
        }
        if !(0.2..=1.5).contains(&self.walk_speed) {
            return Err(bad(
                "walk_speed",
                format!("must be in [0.2, 1.5] m/s, got {}", self.walk_speed),
            ));
        }
        if self.pairs > 0 && !self.interactions.iter().any(|k| k.has_contact()) {
            return Err(bad(
                "interactions",
                "needs at least one of handshake, high_five, hug".into(),
            ));
        }
        Ok(())
    }

    /// The contact interactions allowed (in a fixed order, for deterministic draws).
    pub(crate) fn contact_kinds(&self) -> Vec<InteractionKind> {
        let mut k: Vec<InteractionKind> = self
            .interactions
            .iter()
            .copied()
            .filter(|k| k.has_contact())
            .collect();
        k.sort();
        k.dedup();
        k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_toml_overrides_only_what_it_names() {
        SynthConfig::default().validate().unwrap();
        let cfg =
            SynthConfig::from_toml("seed = 3\npairs = 1\ninteractions = [\"hug\"]\n", "x.toml")
                .unwrap();
        assert_eq!((cfg.seed, cfg.pairs, cfg.seconds), (3, 1, 20.0));
        assert_eq!(cfg.contact_kinds(), vec![InteractionKind::Hug]);
    }

    #[test]
    fn bad_values_and_unknown_keys_name_the_key() {
        let err = SynthConfig::from_toml("sedd = 3\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("sedd") && err.contains("x.toml"), "{err}");
        let cases = [
            (
                SynthConfig {
                    seconds: 5.0,
                    ..Default::default()
                },
                "seconds",
            ),
            (
                SynthConfig {
                    syllable_rate: [6.0, 3.0],
                    ..Default::default()
                },
                "syllable_rate",
            ),
            (
                SynthConfig {
                    interactions: vec![InteractionKind::Wave],
                    ..Default::default()
                },
                "interactions",
            ),
            (
                SynthConfig {
                    pairs: 0,
                    beat_clips: 0,
                    ..Default::default()
                },
                "pairs",
            ),
            (
                SynthConfig {
                    beat_speakers: 31,
                    ..Default::default()
                },
                "beat_speakers",
            ),
        ];
        for (cfg, key) in cases {
            let err = cfg.validate().unwrap_err().to_string();
            assert!(err.contains(key), "{err}");
        }
        // Seconds do not matter when no conversation is made.
        SynthConfig {
            pairs: 0,
            seconds: 1.0,
            ..Default::default()
        }
        .validate()
        .unwrap();
    }
}
