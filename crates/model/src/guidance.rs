//! Classifier-free guidance over the partner groups (SPEC 4.3, paper sec. 3.2 "Random mask on
//! reference").
//!
//! In: `x_t` `[batch, F, 395]`, steps `[batch]`, [`MotionConditions`] and `gamma`.
//! Out: `x0 = G(c, partner = null) + gamma * (G(c) - G(c, partner = null))`, `[batch, F, 395]`.
//! The conditional and the unconditional pass run through the network as one doubled batch
//! `[conditional; unconditional]`. With `gamma = 1` the formula is exactly the conditional
//! pass, so [`MotionDenoiser::forward_guided`] then runs only that (SPEC 6: the runtime's
//! batch is doubled only when gamma != 1).
//!
//! **Guidance over the own speech** (dyad's, not in the paper; issue 24, `docs/training.md`,
//! "The gate that does not read the speech"): for a model with an own-speech null token
//! (`train.speech_mask_probability > 0`), [`MotionDenoiser::forward_speech_guided`] adds
//! `(gamma_s - 1) (G(c) - G(c, audio off))` to the partner-guided prediction, so
//! `x0 = G(c) + (gamma - 1) (G(c) - G(c, partner = null)) + (gamma_s - 1) (G(c) - G(c, audio
//! off))`: each guidance term pushes away from its own null, one batch of up to three passes
//! `[conditional; partner null; audio off]`. `gamma_s = 1` is exactly the partner guidance.

use burn::tensor::{Bool, Int, Tensor};

use crate::denoiser::{MotionConditions, MotionDenoiser};
use crate::error::ModelError;

impl MotionConditions {
    /// The doubled batch `[self; self with both partner groups masked]` for guidance.
    ///
    /// The first half keeps `self`'s own partner mask (none: every partner kept); both halves
    /// keep `self`'s speech mask.
    pub fn with_unconditional(&self) -> Self {
        let unconditional = Self {
            partner_masked: Some(Tensor::<1, Bool>::full(
                [self.batch()],
                true,
                &self.past_motion.device(),
            )),
            ..self.clone()
        };
        Self::cat(&[self, &unconditional])
    }

    /// `self` with the own speech switched off in every sample (the audio-off pass of speech
    /// guidance); the partner mask is kept.
    pub fn with_speech_off(&self) -> Self {
        let b = self.batch();
        let device = self.past_motion.device();
        Self {
            speech_masked: Some(Tensor::<1, Bool>::full([b], true, &device)),
            ..self.clone()
        }
    }
}

impl MotionDenoiser {
    /// True when the model has a partner group for guidance to act on.
    pub fn has_partner(&self) -> bool {
        self.partner_motion.is_some() || self.partner_speech.is_some()
    }

    /// Guided x0 prediction; runs the doubled batch only when `gamma != 1` and the model has
    /// partner groups.
    ///
    /// # Shapes
    /// - x_t: `[batch, F, 395]`
    /// - t: `[batch]`
    /// - output: `[batch, F, 395]`
    pub fn forward_guided(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: &MotionConditions,
        gamma: f32,
    ) -> Result<Tensor<3>, ModelError> {
        if gamma == 1.0 || !self.has_partner() {
            return self.forward(x_t, t, conditions);
        }
        self.forward_doubled(x_t, t, conditions, gamma)
    }

    /// The guidance formula, always through the doubled batch (any `gamma`).
    ///
    /// # Shapes
    /// - x_t: `[batch, F, 395]`
    /// - t: `[batch]`
    /// - output: `[batch, F, 395]`
    pub fn forward_doubled(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: &MotionConditions,
        gamma: f32,
    ) -> Result<Tensor<3>, ModelError> {
        let b = conditions.batch();
        let doubled = conditions.with_unconditional();
        let x_t = Tensor::cat(vec![x_t.clone(), x_t], 0);
        let t = Tensor::cat(vec![t.clone(), t], 0);
        let x0 = self.forward(x_t, t, &doubled)?;
        Ok(guide(x0, b, gamma))
    }
}

impl MotionDenoiser {
    /// Guided x0 prediction over the partner (`gamma`) and the own speech (`speech_gamma`;
    /// module docs). `speech_gamma = 1` is [`MotionDenoiser::forward_guided`]; any other
    /// value needs the own-speech null token ([`MotionDenoiser::has_speech_null`]).
    ///
    /// # Shapes
    /// - x_t: `[batch, F, 395]`
    /// - t: `[batch]`
    /// - output: `[batch, F, 395]`
    pub fn forward_speech_guided(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: &MotionConditions,
        gamma: f32,
        speech_gamma: f32,
    ) -> Result<Tensor<3>, ModelError> {
        if speech_gamma == 1.0 {
            return self.forward_guided(x_t, t, conditions, gamma);
        }
        self.ensure_speech_guidance()?;
        let b = conditions.batch();
        let partner = gamma != 1.0 && self.has_partner();
        let mut batch = if partner {
            conditions.with_unconditional()
        } else {
            conditions.clone()
        };
        batch = MotionConditions::cat(&[&batch, &conditions.with_speech_off()]);
        let passes = if partner { 3 } else { 2 };
        let x_t = Tensor::cat(vec![x_t; passes], 0);
        let t = Tensor::cat(vec![t; passes], 0);
        let x0 = self.forward(x_t, t, &batch)?;
        Ok(guide_speech(x0, b, partner.then_some(gamma), speech_gamma))
    }

    /// An error unless the model can switch its own speech off (speech guidance needs it).
    pub(crate) fn ensure_speech_guidance(&self) -> Result<(), ModelError> {
        if self.has_speech_null() {
            return Ok(());
        }
        Err(ModelError::Config {
            key: "speech_guidance",
            value: "!= 1".into(),
            reason: "needs a motion model with an own-speech null token (trained with \
                     train.speech_mask_probability > 0): set the speech guidance to 1"
                .into(),
        })
    }
}

/// The speech-guidance formula (module docs) on a batch `[conditional; partner null;
/// audio off]` (the partner-null part only with a partner `gamma`).
///
/// # Shapes
/// - x0: `[passes * batch, F, d]`
/// - output: `[batch, F, d]`
pub(crate) fn guide_speech(
    x0: Tensor<3>,
    batch: usize,
    gamma: Option<f32>,
    speech_gamma: f32,
) -> Tensor<3> {
    let conditional = x0.clone().narrow(0, 0, batch);
    let silent_at = if gamma.is_some() { 2 } else { 1 };
    let silent = x0.clone().narrow(0, silent_at * batch, batch);
    let mut out =
        conditional.clone() + (conditional.clone() - silent).mul_scalar(speech_gamma - 1.0);
    if let Some(gamma) = gamma {
        let unconditional = x0.narrow(0, batch, batch);
        out = out + (conditional - unconditional).mul_scalar(gamma - 1.0);
    }
    out
}

/// The guidance formula on a doubled batch's prediction `[conditional; unconditional]`.
///
/// # Shapes
/// - x0: `[2 * batch, F, d]`
/// - output: `[batch, F, d]`
pub(crate) fn guide(x0: Tensor<3>, batch: usize, gamma: f32) -> Tensor<3> {
    let conditional = x0.clone().narrow(0, 0, batch);
    let unconditional = x0.narrow(0, batch, batch);
    unconditional.clone() + (conditional - unconditional).mul_scalar(gamma)
}
