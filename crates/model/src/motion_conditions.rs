//! The conditions of one batch of motion-denoiser calls ([`MotionConditions`], SPEC 4.1):
//! own past motion, trajectory and speech, the partner's past motion and speech, and the
//! per-sample partner and speech masks; their checks against a [`MotionDenoiserConfig`] and
//! the masks as the float factors the denoiser applies.

use burn::tensor::{Bool, Tensor};
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};

use crate::denoiser::MotionDenoiserConfig;
use crate::error::{ModelError, check_shape};

/// The conditions of one batch of [`MotionDenoiser`] calls (SPEC 4.1).
#[derive(Debug, Clone)]
pub struct MotionConditions {
    /// Own past motion `m`: `[batch, P, 395]`.
    pub past_motion: Tensor<3>,
    /// Own future trajectory `p`: `[batch, F, 8]`.
    pub trajectory: Tensor<3>,
    /// Own future speech `s`: `[batch, F, 29]`.
    pub speech: Tensor<3>,
    /// Partner past motion `m_ref`: `[batch, P, 395]`.
    pub partner_motion: Tensor<3>,
    /// Partner future speech `s_ref`: `[batch, F, 29]`.
    pub partner_speech: Tensor<3>,
    /// Per-sample partner mask `[batch]`: true replaces both partner groups by their null
    /// tokens. `None` keeps every partner. Drawn by the caller (SPEC 4.3).
    pub partner_masked: Option<Tensor<1, Bool>>,
    /// Per-sample speech mask `[batch]`: true replaces both speech groups by their null tokens
    /// (audio off). Needs a model with [`MotionDenoiserConfig::speech_null`]. `None` keeps
    /// every voice.
    pub speech_masked: Option<Tensor<1, Bool>>,
}

impl MotionConditions {
    /// Number of samples.
    pub fn batch(&self) -> usize {
        self.past_motion.dims()[0]
    }

    /// Samples `start..start + len` (views, no copy).
    pub fn narrow_batch(&self, start: usize, len: usize) -> Self {
        let rows = |x: &Tensor<3>| x.clone().narrow(0, start, len);
        let mask = |x: &Tensor<1, Bool>| x.clone().narrow(0, start, len);
        Self {
            past_motion: rows(&self.past_motion),
            trajectory: rows(&self.trajectory),
            speech: rows(&self.speech),
            partner_motion: rows(&self.partner_motion),
            partner_speech: rows(&self.partner_speech),
            partner_masked: self.partner_masked.as_ref().map(mask),
            speech_masked: self.speech_masked.as_ref().map(mask),
        }
    }

    /// The batches of `parts` one after the other; a mask that only some parts carry is
    /// false (nothing masked) for the others.
    pub fn cat(parts: &[&Self]) -> Self {
        let rows = |f: fn(&Self) -> &Tensor<3>| {
            Tensor::cat(parts.iter().map(|p| f(p).clone()).collect(), 0)
        };
        let mask = |f: fn(&Self) -> &Option<Tensor<1, Bool>>| {
            parts.iter().any(|p| f(p).is_some()).then(|| {
                let masks = parts.iter().map(|p| {
                    f(p).clone().unwrap_or_else(|| {
                        Tensor::<1, Bool>::full([p.batch()], false, &p.past_motion.device())
                    })
                });
                Tensor::cat(masks.collect(), 0)
            })
        };
        Self {
            past_motion: rows(|c| &c.past_motion),
            trajectory: rows(|c| &c.trajectory),
            speech: rows(|c| &c.speech),
            partner_motion: rows(|c| &c.partner_motion),
            partner_speech: rows(|c| &c.partner_speech),
            partner_masked: mask(|c| &c.partner_masked),
            speech_masked: mask(|c| &c.speech_masked),
        }
    }

    /// Checks every tensor against the config's frame counts and the feature layout.
    pub fn validate(&self, config: &MotionDenoiserConfig) -> Result<(), ModelError> {
        let b = Some(self.batch());
        let (p, f) = (Some(config.past_frames), Some(config.future_frames));
        check_shape(
            "past_motion",
            &self.past_motion.dims(),
            &[b, p, Some(MOTION_DIM)],
        )?;
        check_shape(
            "trajectory",
            &self.trajectory.dims(),
            &[b, f, Some(TRAJ_DIM)],
        )?;
        check_shape("speech", &self.speech.dims(), &[b, f, Some(SPEECH_DIM)])?;
        let partner = self.partner_motion.dims();
        check_shape("partner_motion", &partner, &[b, p, Some(MOTION_DIM)])?;
        check_shape(
            "partner_speech",
            &self.partner_speech.dims(),
            &[b, f, Some(SPEECH_DIM)],
        )?;
        if let Some(mask) = &self.partner_masked {
            check_shape("partner_masked", &mask.dims(), &[b])?;
        }
        if let Some(mask) = &self.speech_masked {
            check_shape("speech_masked", &mask.dims(), &[b])?;
            if !config.speech_null {
                return Err(ModelError::Config {
                    key: "speech_null",
                    value: "false".into(),
                    reason: "the model has no null token for its own speech (trained before \
                             speech masking, or with train.speech_mask_probability = 0): a speech \
                             mask cannot be applied; feed silence instead"
                        .into(),
                });
            }
        }
        Ok(())
    }

    /// The partner mask as `[batch, 1, 1]` floats (1 = masked), if any.
    pub(crate) fn null_mask(&self) -> Option<Tensor<3>> {
        self.partner_masked
            .as_ref()
            .map(|m| m.clone().float().unsqueeze_dims(&[1, 2]))
    }

    /// The speech mask as `[batch, 1, 1]` floats (1 = masked), if any.
    pub(crate) fn speech_mask(&self) -> Option<Tensor<3>> {
        self.speech_masked
            .as_ref()
            .map(|m| m.clone().float().unsqueeze_dims(&[1, 2]))
    }

    /// The partner speech group's mask: partner masked or speech masked, if either is given.
    pub(crate) fn partner_speech_mask(&self) -> Option<Tensor<3>> {
        match (self.null_mask(), self.speech_mask()) {
            (Some(p), Some(s)) => Some((p + s).clamp_max(1.0)),
            (p, s) => p.or(s),
        }
    }
}
