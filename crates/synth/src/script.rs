//! The turn-taking script: who says which syllable when, and when the listener nods.
//!
//! In: a seeded RNG, the clip length and the config's rates. Out: one [`PersonScript`] per
//! person — phrases of syllables (onset, duration, stress, vowel), speaking turns,
//! backchannels and listener nods. Everything else (audio, gestures, head motion) is derived
//! from these scripts, so the sidecar's onsets are exactly what drives both audio and motion.
//!
//! Structure (SPEC 3.3): a turn is 2-5 s of phrases of 3-9 syllables at a per-phrase rate
//! drawn from 3-6 Hz (each interval jittered +-15 %, clamped to the rate range), separated by
//! 0.25-0.7 s pauses; turns alternate between the two persons with a 0.15-0.5 s gap. In a
//! speaker's pause the listener may nod and may say a 1-2 syllable backchannel.

use super::config::SynthConfig;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A time interval in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Span {
    pub start: f64,
    pub end: f64,
}

impl Span {
    pub fn new(start: f64, end: f64) -> Span {
        Span { start, end }
    }

    pub fn contains(&self, t: f64) -> bool {
        (self.start..self.end).contains(&t)
    }

    pub fn len(&self) -> f64 {
        self.end - self.start
    }
}

/// One voiced syllable: the amplitude rises at `onset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Syllable {
    pub onset: f64,
    pub duration: f64,
    /// Stressed syllables are louder, higher and get a bigger stroke and a speaker nod.
    pub stress: bool,
    /// Index into the vowel table of the audio synthesiser.
    pub vowel: usize,
}

/// Syllables spoken without a pause; gestures are planned per phrase.
#[derive(Debug, Clone, PartialEq)]
pub struct Phrase {
    pub syllables: Vec<Syllable>,
    /// A listener's short "mm-hm": voiced, but no gestures.
    pub backchannel: bool,
}

impl Phrase {
    pub fn span(&self) -> Span {
        let first = self
            .syllables
            .first()
            .expect("phrases have at least one syllable");
        let last = self
            .syllables
            .last()
            .expect("phrases have at least one syllable");
        Span::new(first.onset, last.onset + last.duration)
    }
}

/// Everything one person says and the nods that answer the partner.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PersonScript {
    pub phrases: Vec<Phrase>,
    pub turns: Vec<Span>,
    pub listener_nods: Vec<Span>,
}

impl PersonScript {
    /// All syllable onsets in time order.
    pub fn onsets(&self) -> Vec<f64> {
        self.syllables().map(|s| s.onset).collect()
    }

    pub fn syllables(&self) -> impl Iterator<Item = &Syllable> {
        self.phrases.iter().flat_map(|p| p.syllables.iter())
    }

    /// Pauses between consecutive non-backchannel phrases of the same turn.
    pub fn pauses(&self) -> Vec<Span> {
        let own: Vec<Span> = self
            .phrases
            .iter()
            .filter(|p| !p.backchannel)
            .map(Phrase::span)
            .collect();
        own.windows(2)
            .filter(|w| {
                self.turns
                    .iter()
                    .any(|t| t.start <= w[0].start && w[1].end <= t.end + 1e-9)
            })
            .map(|w| Span::new(w[0].end, w[1].start))
            .collect()
    }
}

/// The vowels the synthesiser knows (see `speech.rs`).
pub const VOWELS: usize = 5;

/// A phrase starting at `start`, ending before `limit`; `None` if not even one syllable fits.
fn phrase(
    rng: &mut ChaCha8Rng,
    start: f64,
    limit: f64,
    syllables: usize,
    cfg: &SynthConfig,
    backchannel: bool,
) -> Option<Phrase> {
    let [lo, hi] = cfg.syllable_rate;
    let rate = if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    };
    let mut out = Vec::with_capacity(syllables);
    let mut onset = start;
    for k in 0..syllables {
        let interval = (rng.random_range(0.85..1.15) / rate).clamp(1.0 / hi, 1.0 / lo);
        let duration = 0.65 * interval;
        if onset + duration > limit {
            break;
        }
        out.push(Syllable {
            onset,
            duration,
            stress: k == 0 || rng.random_bool(0.25),
            vowel: rng.random_range(0..VOWELS),
        });
        onset += interval;
    }
    (!out.is_empty()).then_some(Phrase {
        syllables: out,
        backchannel,
    })
}

/// Phrases filling one turn `[start, end)`.
fn turn_phrases(rng: &mut ChaCha8Rng, start: f64, end: f64, cfg: &SynthConfig) -> Vec<Phrase> {
    let mut phrases = Vec::new();
    let mut t = start;
    while t < end - 0.3 {
        let n = rng.random_range(3..10);
        match phrase(rng, t, end, n, cfg, false) {
            Some(p) => {
                t = p.span().end + rng.random_range(0.25..0.7);
                phrases.push(p);
            }
            None => break,
        }
    }
    phrases
}

/// A single speaker talking for the whole clip (the BEAT layout): one turn of phrases.
pub fn monologue(rng: &mut ChaCha8Rng, seconds: f64, cfg: &SynthConfig) -> PersonScript {
    let turn = Span::new(0.4, seconds - 0.3);
    let phrases = turn_phrases(rng, turn.start, turn.end, cfg);
    PersonScript {
        phrases,
        turns: vec![turn],
        listener_nods: Vec::new(),
    }
}

/// Two persons taking turns; the one not speaking listens, nods in the speaker's pauses and
/// sometimes backchannels there.
pub fn dialogue(rng: &mut ChaCha8Rng, seconds: f64, cfg: &SynthConfig) -> [PersonScript; 2] {
    let mut people = [PersonScript::default(), PersonScript::default()];
    let mut speaker = rng.random_range(0..2usize);
    let mut t = 0.3;
    let [tlo, thi] = cfg.turn_seconds;
    while t < seconds - 1.0 {
        let len = if thi > tlo {
            rng.random_range(tlo..thi)
        } else {
            tlo
        };
        let end = (t + len).min(seconds - 0.3);
        let phrases = turn_phrases(rng, t, end, cfg);
        let Some(last) = phrases.last() else { break };
        let turn = Span::new(t, last.span().end);
        let listener = 1 - speaker;
        for w in phrases.windows(2) {
            let pause = Span::new(w[0].span().end, w[1].span().start);
            if rng.random_bool(cfg.listener_nod_probability) {
                let start = pause.start + 0.05;
                people[listener]
                    .listener_nods
                    .push(Span::new(start, start + 0.6));
            }
            if pause.len() >= 0.45 && rng.random_bool(cfg.backchannel_probability) {
                let n = rng.random_range(1..3);
                if let Some(p) = phrase(rng, pause.start + 0.1, pause.end - 0.05, n, cfg, true) {
                    people[listener].phrases.push(p);
                }
            }
        }
        people[speaker].turns.push(turn);
        people[speaker].phrases.extend(phrases);
        t = turn.end + rng.random_range(0.15..0.5);
        speaker = listener;
    }
    for p in &mut people {
        p.phrases
            .sort_by(|a, b| a.span().start.total_cmp(&b.span().start));
    }
    people
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn dialogue_alternates_turns_at_speech_like_rates() {
        let cfg = SynthConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let [a, b] = dialogue(&mut rng, 30.0, &cfg);
        assert!(!a.turns.is_empty() && !b.turns.is_empty());
        // Turns never overlap between the two persons.
        for ta in &a.turns {
            for tb in &b.turns {
                assert!(ta.end <= tb.start || tb.end <= ta.start, "{ta:?} {tb:?}");
            }
        }
        for p in [&a, &b] {
            for ph in p.phrases.iter().filter(|ph| !ph.backchannel) {
                for w in ph.syllables.windows(2) {
                    let rate = 1.0 / (w[1].onset - w[0].onset);
                    assert!((3.0 - 1e-9..=6.0 + 1e-9).contains(&rate), "{rate}");
                }
            }
            let onsets = p.onsets();
            assert!(
                onsets.windows(2).all(|w| w[0] < w[1]),
                "onsets sorted and distinct"
            );
            assert!(onsets.iter().all(|&t| (0.0..30.0).contains(&t)));
        }
        // The listener's syllables are rare: backchannels only.
        let own_a = a.phrases.iter().filter(|p| !p.backchannel).count();
        assert!(own_a > 3 && !a.pauses().is_empty());
    }

    #[test]
    fn monologue_fills_the_clip_with_pauses() {
        let cfg = SynthConfig::default();
        let s = monologue(&mut ChaCha8Rng::seed_from_u64(1), 10.0, &cfg);
        assert!(s.phrases.len() >= 3);
        assert!(s.pauses().iter().all(|p| p.len() >= 0.25 - 1e-9));
        assert!(s.onsets().last().unwrap() < &9.7);
    }
}
