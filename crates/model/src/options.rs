//! What an experiment chooses for each model: [`MotionOptions`] (`[model]` of an experiment
//! config, SPEC 4.1) and [`TrajectoryOptions`] (`[trajectory]`, SPEC 4.4). They are the one
//! place where those options are declared, documented and given their defaults: the trainer's
//! config takes them as they are, and the models' configs are built from them.
//!
//! In: the options (typed TOML through the trainer's config) and what the data and the
//! training decide: the window length P and F (`data.window`), the own-speech null token
//! (trained when `train.speech_mask_probability > 0`) and, for `standardise`, the caches'
//! feature statistics (filled in by the trainer). Out: [`MotionDenoiserConfig`] and
//! [`TrajectoryModelConfig`], the configs stored with every checkpoint and bundle (their
//! format is unchanged: a model's config lists every field flat, so old files load).
//! `MotionDenoiserConfig::default()` and `TrajectoryModelConfig::default()` are these
//! defaults at P = 10, F = 45; a test checks that every option reaches the model's config.

use serde::{Deserialize, Serialize};

use crate::backbone::TransformerConfig;
use crate::denoiser::{ConditionTokens, MotionDenoiserConfig};
use crate::sequence::MotionArchitecture;
use crate::trajectory::TrajectoryModelConfig;

/// The past frames P of the models' defaults (SPEC 3.3).
pub const DEFAULT_PAST_FRAMES: usize = 10;
/// The future frames F of the models' defaults (SPEC 3.3).
pub const DEFAULT_FUTURE_FRAMES: usize = 45;

/// The motion denoiser's architecture and ablation switches: `[model]` of an experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionOptions {
    /// Encoder size (the paper's printout by default).
    pub transformer: TransformerConfig,
    /// Condition on the partner's past motion (false: ablation "w/o ref.Mot", group removed).
    pub partner_motion: bool,
    /// Condition on the own future trajectory (false: ablation "w/o traj", group removed).
    pub trajectory: bool,
    /// Condition on the partner's future speech (false: "w/o partner speech", group removed).
    pub partner_speech: bool,
    /// Separate tokens per group (paper) or merged per frame ("w/o SCT").
    pub condition_tokens: ConditionTokens,
    /// Semantic token vocabulary: the speech rows' token column is looked up in a learned
    /// table of this many entries (1024 covers SpeechTokenizer's first RVQ layer; the built-in
    /// tokenizer's K = 256 fits).
    pub token_vocab: usize,
    /// Cacheable conditions (SPEC 4.1 "Option", not in the paper): condition tokens attend
    /// only to condition tokens, so inference computes them once per window and runs only the
    /// step and `x_t` tokens per diffusion step. Off by default until its quality is shown;
    /// checkpoints without the key load with it off.
    pub cacheable_conditions: bool,
    /// Standardise motion and speech features by the training statistics of the caches
    /// (`dyad prepare` stores them; `dyad_data::dataset::stats`; the trainer puts them into
    /// [`MotionDenoiserConfig::standardise`]); false: raw features.
    pub standardise: bool,
    /// With `standardise`: the root joint's 6D and root x / z, which the caches' statistics
    /// leave raw, are standardised too, by statistics of training windows (the trainer's
    /// `root_stats`; issue 24, `docs/training.md`); false: they stay raw. The model config
    /// does not carry it: the trainer folds it into the statistics it fills in.
    pub standardise_root: bool,
    /// Sampling (dyad's, not in the paper; issue 24, `docs/training.md`): the root follows
    /// the control path. At every diffusion step of the runtime's motion step, the x0
    /// estimate's root x / z columns are replaced by the window's control trajectory (the
    /// blended path `P_blend`, in the window frame) before the posterior step, so the body is
    /// generated around a root that is where the trajectory says (inpainting). Training is
    /// unchanged. Needs `trajectory` on (the path is then also a condition) and the
    /// autoregressive architecture; off by default, and checkpoints without the key load
    /// with it off.
    pub root_from_trajectory: bool,
    /// The skip gate of the x0 prediction ([`crate::Backbone::gated`], issue 24): the readout
    /// plus a learned per-step, per-column share of `x_t`, as `trajectory.skip_gate` does for
    /// G_traj. Autoregressive model only; off by default, and checkpoints without the key
    /// load without it.
    pub skip_gate: bool,
    /// A per-frame share of `x_t` in the x0 prediction (dyad's; issue 24, `docs/training.md`,
    /// "The gate that does not read the speech"): a zero-initialised `Linear(d_model -> 395)`
    /// of each `x_t` row's encoder state, so the share of the noisy input a frame keeps
    /// depends on what the model read (its speech, its partner, its past), not on the step
    /// alone as `skip_gate`'s does: x0 = readout + (g(t) + g_frame) * x_t. Autoregressive
    /// model only; runs on the uncached inference path. Off by default, and checkpoints
    /// without the key load without it.
    pub frame_gate: bool,
    /// The own speech also added to the noisy rows of the same frames (dyad's, not in the
    /// paper; issue 24, `docs/training.md`, "The speech is not read"): a `Linear(28 ->
    /// d_model)` of each frame's speech features (the semantic token column left out) added
    /// to that frame's `x_t` token, so the row that predicts a frame holds its speech without
    /// having to find the frame's speech token among the condition tokens by its position.
    /// Autoregressive model only; runs on the uncached inference path. Off by default, and
    /// checkpoints without the key load without it.
    pub aligned_speech: bool,
    /// Frames of speech on each side that the aligned speech reads (dyad's; issue 24): with
    /// `c > 0` the noisy row of frame `f` gets a `Linear(28 (2c + 1) -> d_model)` of the own
    /// speech rows `f - c ..= f + c` (zero, the standardised mean, outside the window), a
    /// learned temporal filter over the speech, so that the row sees where the syllables start
    /// (a change of the spectrum) and not only how its own frame sounds. 0 (the default, and
    /// what checkpoints without the key load with) = the frame alone. Needs `aligned_speech`.
    pub aligned_speech_context: usize,
    /// `autoregressive` (the paper's model; checkpoints without the key load as it) or a
    /// sequence-level baseline: `sequence_single` (LDA-single), `sequence_dual` (LDA-dual);
    /// see [`crate::sequence`].
    pub architecture: MotionArchitecture,
    /// Sequence architectures: a token attends only to tokens within this many frames of its
    /// own frame (local attention, the same neighbourhood at every position of any length).
    pub attention_radius: usize,
    /// Sequence architectures: in training every window's frame positions start at a random
    /// offset in `0..position_offsets`, so that the sinusoidal positions of a whole clip up to
    /// this many frames long are all seen in training (randomised positional encodings).
    pub position_offsets: usize,
}

impl Default for MotionOptions {
    fn default() -> Self {
        Self {
            transformer: TransformerConfig::default(),
            partner_motion: true,
            trajectory: true,
            partner_speech: true,
            condition_tokens: ConditionTokens::Separate,
            token_vocab: 1024,
            cacheable_conditions: false,
            standardise: false,
            standardise_root: false,
            root_from_trajectory: false,
            skip_gate: false,
            frame_gate: false,
            aligned_speech: false,
            aligned_speech_context: 0,
            architecture: MotionArchitecture::Autoregressive,
            attention_radius: 30,
            position_offsets: 9000,
        }
    }
}

impl MotionOptions {
    /// The denoiser's config for windows of `past_frames` + `future_frames`, with the
    /// own-speech null token when `speech_null`. Without the feature statistics: with
    /// `standardise` on, the caller (the trainer) fills in the caches' statistics.
    pub fn config(
        &self,
        past_frames: usize,
        future_frames: usize,
        speech_null: bool,
    ) -> MotionDenoiserConfig {
        MotionDenoiserConfig {
            transformer: self.transformer.clone(),
            past_frames,
            future_frames,
            partner_motion: self.partner_motion,
            trajectory: self.trajectory,
            partner_speech: self.partner_speech,
            condition_tokens: self.condition_tokens,
            token_vocab: self.token_vocab,
            cacheable_conditions: self.cacheable_conditions,
            standardise: None,
            speech_null,
            root_from_trajectory: self.root_from_trajectory,
            skip_gate: self.skip_gate,
            frame_gate: self.frame_gate,
            aligned_speech: self.aligned_speech,
            aligned_speech_context: self.aligned_speech_context,
            architecture: self.architecture,
            attention_radius: self.attention_radius,
            position_offsets: self.position_offsets,
        }
    }
}

/// The trajectory model's size and its target masking: `[trajectory]` of an experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryOptions {
    /// Encoder size. The paper gives no size for G_traj; the default is the motion
    /// denoiser's printout halved in width (d_model 256, 4 heads, ff 1024, 4 layers,
    /// dropout 0.1): its inputs and outputs are 16-d, not 395-d.
    pub transformer: TransformerConfig,
    /// Semantic token vocabulary of the speech rows' token column (as
    /// [`MotionOptions::token_vocab`]).
    pub token_vocab: usize,
    /// Cacheable conditions, as [`MotionOptions::cacheable_conditions`]: condition tokens
    /// attend only to condition tokens (the predictor then computes them once per window).
    /// Off by default; checkpoints without the key load with it off.
    pub cacheable_conditions: bool,
    /// Training: the probability, per person and sample, that the target position is replaced
    /// by the model's null target token (so targets can be omitted at inference). The trainer
    /// draws these masks; the model's config does not keep it.
    pub target_mask_probability: f64,
    /// Each person's anchor, its path row where the clip (the conversation) starts, as a
    /// condition group ([`TrajectoryModelConfig::anchor`]; issue 23). On by default; a stored
    /// model config without the key (before issue 23) loads with it off.
    pub anchor: bool,
    /// Standardised paths and speech ([`TrajectoryModelConfig::standardise`],
    /// [`crate::path_stats`]): the trainer measures the path statistics on its training
    /// windows and takes the speech statistics of the caches. Off by default (the paper's
    /// model reads raw features); stored model configs without the key load raw.
    pub standardise: bool,
    /// The skip gate ([`TrajectoryModelConfig::skip_gate`], [`crate::trajectory`]'s docs):
    /// the x0 prediction is the readout plus a learned per-step, per-column share of `x_t`.
    /// Off by default (the paper's model); stored model configs without the key load
    /// without it.
    pub skip_gate: bool,
    /// G_traj's own band limit ([`TrajectoryModelConfig::dct_bases`]): its x0 prediction
    /// projected onto this many low DCT bases along the frames (0 = off, the default).
    pub dct_bases: usize,
}

impl Default for TrajectoryOptions {
    fn default() -> Self {
        Self {
            transformer: TransformerConfig {
                d_model: 256,
                n_heads: 4,
                n_layers: 4,
                d_ff: 1024,
                dropout: 0.1,
            },
            token_vocab: 1024,
            cacheable_conditions: false,
            target_mask_probability: 0.5,
            anchor: true,
            standardise: false,
            skip_gate: false,
            dct_bases: 0,
        }
    }
}

impl TrajectoryOptions {
    /// The trajectory model's config for windows of `past_frames` + `future_frames`. With
    /// `standardise` on, the caller (the trainer) fills in the statistics.
    pub fn config(&self, past_frames: usize, future_frames: usize) -> TrajectoryModelConfig {
        TrajectoryModelConfig {
            transformer: self.transformer.clone(),
            past_frames,
            future_frames,
            token_vocab: self.token_vocab,
            cacheable_conditions: self.cacheable_conditions,
            anchor: self.anchor,
            standardise: None,
            skip_gate: self.skip_gate,
            dct_bases: self.dct_bases,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The keys and values of a serialisable value's top-level table.
    fn fields(value: impl Serialize) -> serde_json::Map<String, serde_json::Value> {
        match serde_json::to_value(value).expect("a config serialises") {
            serde_json::Value::Object(map) => map,
            other => panic!("not a table: {other}"),
        }
    }

    #[test]
    fn every_motion_option_reaches_the_denoiser_config() {
        // Every option away from its default, so that a dropped or swapped field shows.
        let options = MotionOptions {
            transformer: TransformerConfig {
                d_model: 48,
                n_heads: 3,
                n_layers: 2,
                d_ff: 40,
                dropout: 0.05,
            },
            partner_motion: false,
            trajectory: false,
            partner_speech: false,
            condition_tokens: ConditionTokens::Merged,
            token_vocab: 7,
            cacheable_conditions: true,
            standardise: true,
            standardise_root: true,
            root_from_trajectory: true,
            skip_gate: true,
            frame_gate: true,
            aligned_speech: true,
            aligned_speech_context: 3,
            architecture: MotionArchitecture::SequenceDual,
            attention_radius: 5,
            position_offsets: 11,
        };
        let config = fields(options.config(3, 4, true));
        for (key, value) in fields(&options) {
            if key == "standardise" {
                // The statistics come from the data; the trainer fills them in.
                assert_eq!(config[&key], serde_json::Value::Null);
                continue;
            }
            if key == "standardise_root" {
                // Folded into those statistics by the trainer (`root_stats`).
                assert!(!config.contains_key(&key));
                continue;
            }
            assert_eq!(config.get(&key), Some(&value), "{key}");
        }
        assert_eq!(
            (&config["past_frames"], &config["future_frames"]),
            (&3.into(), &4.into())
        );
        assert_eq!(config["speech_null"], true);
    }

    #[test]
    fn every_trajectory_option_reaches_the_model_config() {
        let options = TrajectoryOptions {
            transformer: TransformerConfig {
                d_model: 20,
                n_heads: 2,
                n_layers: 3,
                d_ff: 30,
                dropout: 0.0,
            },
            token_vocab: 9,
            cacheable_conditions: true,
            target_mask_probability: 0.25,
            anchor: false,
            standardise: true,
            skip_gate: true,
            dct_bases: 4,
        };
        let config = fields(options.config(2, 6));
        for (key, value) in fields(&options) {
            if key == "target_mask_probability" {
                assert!(!config.contains_key(&key), "a training option");
                continue;
            }
            if key == "standardise" {
                // The statistics come from the data; the trainer fills them in.
                assert_eq!(config[&key], serde_json::Value::Null);
                continue;
            }
            assert_eq!(config.get(&key), Some(&value), "{key}");
        }
    }

    #[test]
    fn the_model_configs_defaults_are_the_options_defaults() {
        let (p, f) = (DEFAULT_PAST_FRAMES, DEFAULT_FUTURE_FRAMES);
        assert_eq!(
            MotionDenoiserConfig::default(),
            MotionOptions::default().config(p, f, false)
        );
        assert_eq!(
            TrajectoryModelConfig::default(),
            TrajectoryOptions::default().config(p, f)
        );
    }
}
