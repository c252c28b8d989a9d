//! `--no-audio` (the interaction task without speech): how the speech is switched off for
//! the model at hand.

use dyad_runtime::Voice;

/// How `--no-audio` switches the speech off for the model at hand (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AudioOff {
    /// Both speech groups replaced by their learned null tokens (the trajectory model hears
    /// silence).
    NullTokens,
    /// The model has no own-speech null token: both voices replaced by silence.
    Silence,
}

impl AudioOff {
    /// One line for the console.
    pub fn describe(self) -> &'static str {
        match self {
            AudioOff::NullTokens => {
                "audio off: both speech groups replaced by the model's null tokens (the trajectory model hears silence)"
            }
            AudioOff::Silence => {
                "audio off: the model has no null token for its own speech (trained with train.speech_mask_probability = 0), so both voices are replaced by silence, an approximation of the paper's null speech tokens"
            }
        }
    }
}

pub(super) fn silent(voice: &Voice) -> Voice {
    let mut v = voice.clone();
    v.pcm.samples.iter_mut().for_each(|s| *s = 0.0);
    v.tokens = None;
    v.name = format!("{} (silenced)", voice.name);
    v
}
