//! The motion losses of SPEC 4.5 as named, weighted terms.
//!
//! In: predicted x0 and ground-truth future motion `[batch, F, 395]`, and the past motion
//! `[batch, P, 395]`. Out: [`LossTerms`]: each term's name, weight and value (`None` when its
//! weight is 0: the term, and the FK it would need, is not computed) and the weighted total
//! `L = L_samp + 0.2 L_pos + 0.5 L_vel + L_smo + L_foot` (paper sec. 3.2 "Training Loss").
//!
//! - `samp`: MSE over all features (of a standardised model: over its standardised features,
//!   [`MotionLoss::forward_in_space`]; every other term is on raw features).
//! - `pos`: MSE of FK world joint positions.
//! - `vel`: MSE of frame-to-frame joint position differences.
//! - `smo`: MSE between the positions of the first generated frame and of the last past frame.
//! - `foot`: mean squared velocity component of the foot joints (`Skeleton::feet()`, each side
//!   gated by its own contact label) over the frame steps `f -> f + 1` whose ground-truth
//!   contact at `f + 1` is 1 (label > 0.5); 0 when no foot is in contact.

use burn::tensor::{Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use dyad_data::layout::{CONTACT, MOTION_DIM};
use dyad_data::skeleton::{Side, Skeleton};

use crate::error::{ModelError, check_shape, ensure};
use crate::fk::ForwardKinematics;

/// Weights of the loss terms; 0 skips a term.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LossWeights {
    /// L_samp (paper: 1).
    pub samp: f64,
    /// L_pos (paper: lambda_pos = 0.2).
    pub pos: f64,
    /// L_vel (paper: lambda_vel = 0.5).
    pub vel: f64,
    /// L_smo (paper: 1).
    pub smo: f64,
    /// L_foot (paper: 1).
    pub foot: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        Self {
            samp: 1.0,
            pos: 0.2,
            vel: 0.5,
            smo: 1.0,
            foot: 1.0,
        }
    }
}

impl LossWeights {
    /// Names and weights in the order of [`LossTerms::terms`].
    pub fn named(&self) -> [(&'static str, f64); 5] {
        [
            ("samp", self.samp),
            ("pos", self.pos),
            ("vel", self.vel),
            ("smo", self.smo),
            ("foot", self.foot),
        ]
    }

    /// Every weight finite and >= 0, at least one > 0.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (name, w) in self.named() {
            ensure(
                w.is_finite() && w >= 0.0,
                "loss weight",
                format!("{name} = {w}"),
                "must be finite and >= 0",
            )?;
        }
        let any = self.named().iter().any(|(_, w)| *w > 0.0);
        ensure(
            any,
            "loss weights",
            "all 0",
            "at least one weight must be > 0",
        )
    }
}

/// One named loss term.
#[derive(Debug, Clone)]
pub struct LossTerm {
    /// `samp`, `pos`, `vel`, `smo` or `foot`.
    pub name: &'static str,
    /// Its weight in the total.
    pub weight: f64,
    /// Its unweighted value `[1]`; `None` when the weight is 0 (not computed).
    pub value: Option<Tensor<1>>,
}

/// All terms and their weighted sum.
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// The five terms in the order samp, pos, vel, smo, foot.
    pub terms: Vec<LossTerm>,
    /// `sum(weight * value)` over the computed terms, `[1]`.
    pub total: Tensor<1>,
}

impl LossTerms {
    /// The term called `name`.
    pub fn get(&self, name: &str) -> Option<&LossTerm> {
        self.terms.iter().find(|t| t.name == name)
    }
}

/// The motion loss of one skeleton.
#[derive(Debug, Clone)]
pub struct MotionLoss {
    weights: LossWeights,
    fk: ForwardKinematics,
    feet: [Vec<i64>; 2],
}

fn mse<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> Tensor<1> {
    (a - b).square().mean()
}

/// `x[:, 1:] - x[:, :-1]` along the frame axis.
fn frame_diff(x: Tensor<4>) -> Tensor<4> {
    let f = x.dims()[1];
    x.clone().narrow(1, 1, f - 1) - x.narrow(1, 0, f - 1)
}

impl MotionLoss {
    /// A loss over `fk`'s skeleton; `feet` are the left and right foot joints (from
    /// `Skeleton::feet()`), gated by the left and right contact labels.
    pub fn new(
        weights: LossWeights,
        fk: ForwardKinematics,
        feet: [Vec<usize>; 2],
    ) -> Result<Self, ModelError> {
        weights.validate()?;
        for side in &feet {
            for &j in side {
                ensure(
                    j < fk.joints(),
                    "feet",
                    j,
                    &format!("must be a joint index < {}", fk.joints()),
                )?;
            }
        }
        let feet = feet.map(|side| side.into_iter().map(|j| j as i64).collect());
        Ok(Self { weights, fk, feet })
    }

    /// The loss of a [`Skeleton`]: its FK layer, and per side the ankle from
    /// `Skeleton::feet()` plus that side's toes (`Skeleton::toes`, the joints the contact
    /// labels are defined on, SPEC 2).
    pub fn from_skeleton(weights: LossWeights, skeleton: &Skeleton) -> Result<Self, ModelError> {
        let fk = ForwardKinematics::from_skeleton(skeleton)?;
        let side = |side: Side| {
            let mut joints: Vec<usize> = skeleton
                .feet()
                .into_iter()
                .filter(|&j| skeleton.side(j) == Some(side))
                .collect();
            joints.extend(skeleton.toes(side));
            joints
        };
        Self::new(weights, fk, [side(Side::Left), side(Side::Right)])
    }

    /// The weights.
    pub fn weights(&self) -> &LossWeights {
        &self.weights
    }

    /// Computes the terms with a non-zero weight and the weighted total.
    ///
    /// # Shapes
    /// - prediction, target: `[batch, F, 395]`
    /// - past: `[batch, P, 395]`
    pub fn forward(
        &self,
        prediction: Tensor<3>,
        target: Tensor<3>,
        past: Tensor<3>,
    ) -> Result<LossTerms, ModelError> {
        self.forward_in_space(prediction.clone(), target.clone(), prediction, target, past)
    }

    /// As [`Self::forward`], with `samp` measured on the model's diffusion space (the
    /// standardised features of a standardised model) and every FK term on raw features.
    ///
    /// # Shapes
    /// - space_prediction, space_target, prediction, target: `[batch, F, 395]`
    /// - past: `[batch, P, 395]` (raw)
    pub fn forward_in_space(
        &self,
        space_prediction: Tensor<3>,
        space_target: Tensor<3>,
        prediction: Tensor<3>,
        target: Tensor<3>,
        past: Tensor<3>,
    ) -> Result<LossTerms, ModelError> {
        let [b, f, _] = target.dims();
        check_shape(
            "space_prediction",
            &space_prediction.dims(),
            &[Some(b), Some(f), Some(MOTION_DIM)],
        )?;
        check_shape(
            "space_target",
            &space_target.dims(),
            &[Some(b), Some(f), Some(MOTION_DIM)],
        )?;
        check_shape(
            "target",
            &target.dims(),
            &[Some(b), Some(f), Some(MOTION_DIM)],
        )?;
        check_shape(
            "prediction",
            &prediction.dims(),
            &[Some(b), Some(f), Some(MOTION_DIM)],
        )?;
        check_shape("past", &past.dims(), &[Some(b), None, Some(MOTION_DIM)])?;
        let w = &self.weights;
        let needs_vel = w.vel > 0.0 || w.foot > 0.0;
        ensure(
            !(needs_vel && f < 2),
            "future_frames",
            f,
            "velocity terms need at least 2 frames",
        )?;
        let on = |weight: f64| weight > 0.0;

        let pred_pos = if on(w.pos) || on(w.vel) || on(w.smo) || on(w.foot) {
            Some(self.fk.forward(prediction.clone())?)
        } else {
            None
        };
        let target_pos = if on(w.pos) || on(w.vel) {
            Some(self.fk.forward(target.clone())?)
        } else {
            None
        };
        let both = || {
            (
                pred_pos.clone().expect("pos/vel need pred_pos"),
                target_pos.clone().expect("pos/vel need target_pos"),
            )
        };

        let samp = on(w.samp).then(|| mse(space_prediction, space_target));
        let pos = on(w.pos).then(|| {
            let (p, t) = both();
            mse(p, t)
        });
        let vel = on(w.vel).then(|| {
            let (p, t) = both();
            mse(frame_diff(p), frame_diff(t))
        });
        let smo = if on(w.smo) {
            let p_frames = past.dims()[1];
            let last_past = self.fk.forward(past.narrow(1, p_frames - 1, 1))?;
            let first = pred_pos
                .clone()
                .expect("smo needs pred_pos")
                .narrow(1, 0, 1);
            Some(mse(first, last_past))
        } else {
            None
        };
        let foot =
            on(w.foot).then(|| self.foot(pred_pos.clone().expect("foot needs pred_pos"), target));

        let values = [samp, pos, vel, smo, foot];
        let mut total: Option<Tensor<1>> = None;
        let mut terms = Vec::with_capacity(5);
        for ((name, weight), value) in w.named().into_iter().zip(values) {
            if let Some(v) = &value {
                let weighted = v.clone().mul_scalar(weight);
                total = Some(match total {
                    None => weighted,
                    Some(t) => t + weighted,
                });
            }
            terms.push(LossTerm {
                name,
                weight,
                value,
            });
        }
        let total = total.expect("LossWeights::validate guarantees one weight > 0");
        Ok(LossTerms { terms, total })
    }

    /// L_foot; see the module docs.
    fn foot(&self, pred_pos: Tensor<4>, target: Tensor<3>) -> Tensor<1> {
        let device = target.device();
        let [b, f, _] = target.dims();
        let velocity = frame_diff(pred_pos);
        let mut sum: Option<Tensor<1>> = None;
        let mut count: Option<Tensor<1>> = None;
        for (side, joints) in self.feet.iter().enumerate() {
            if joints.is_empty() {
                continue;
            }
            let idx = Tensor::<1, Int>::from_data(
                TensorData::new(joints.clone(), [joints.len()]),
                &device,
            );
            let contact = target
                .clone()
                .narrow(2, CONTACT.start + side, 1)
                .narrow(1, 1, f - 1)
                .greater_elem(0.5)
                .float()
                .reshape([b, f - 1, 1, 1]);
            let v2 = velocity.clone().select(2, idx).square();
            let s = (v2 * contact.clone()).sum();
            let c = contact.sum().mul_scalar((3 * joints.len()) as f32);
            sum = Some(sum.map_or(s.clone(), |acc| acc + s));
            count = Some(count.map_or(c.clone(), |acc| acc + c));
        }
        match (sum, count) {
            (Some(s), Some(c)) => s / c.clamp_min(1.0),
            _ => Tensor::zeros([1], &device),
        }
    }
}
