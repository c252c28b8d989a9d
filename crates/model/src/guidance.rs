//! Classifier-free guidance over the partner groups (SPEC 4.3, paper sec. 3.2 "Random mask on
//! reference").
//!
//! In: `x_t` `[batch, F, 395]`, steps `[batch]`, [`MotionConditions`] and `gamma`.
//! Out: `x0 = G(c, partner = null) + gamma * (G(c) - G(c, partner = null))`, `[batch, F, 395]`.
//! The conditional and the unconditional pass run through the network as one doubled batch
//! `[conditional; unconditional]`. With `gamma = 1` the formula is exactly the conditional
//! pass, so [`MotionDenoiser::forward_guided`] then runs only that (SPEC 6: the runtime's
//! batch is doubled only when gamma != 1).

use burn::tensor::{Bool, Int, Tensor};

use crate::denoiser::{MotionConditions, MotionDenoiser};
use crate::error::ModelError;

impl MotionConditions {
    /// The doubled batch `[self; self with both partner groups masked]` for guidance.
    ///
    /// The first half keeps `self`'s own partner mask (none: every partner kept); both halves
    /// keep `self`'s speech mask.
    pub fn with_unconditional(&self) -> Self {
        let b = self.batch();
        let device = self.past_motion.device();
        let twice = |x: &Tensor<3>| Tensor::cat(vec![x.clone(), x.clone()], 0);
        let twice_bool = |x: &Tensor<1, Bool>| Tensor::cat(vec![x.clone(), x.clone()], 0);
        let conditional = self
            .partner_masked
            .clone()
            .unwrap_or_else(|| Tensor::<1, Bool>::full([b], false, &device));
        let unconditional = Tensor::<1, Bool>::full([b], true, &device);
        Self {
            past_motion: twice(&self.past_motion),
            trajectory: twice(&self.trajectory),
            speech: twice(&self.speech),
            partner_motion: twice(&self.partner_motion),
            partner_speech: twice(&self.partner_speech),
            partner_masked: Some(Tensor::cat(vec![conditional, unconditional], 0)),
            speech_masked: self.speech_masked.as_ref().map(twice_bool),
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
