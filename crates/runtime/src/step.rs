//! One window of both persons (SPEC 6, paper sec. 3.3): the motion step and the trajectory
//! step.
//!
//! [`MotionStep::run`]: given the last P *played* frames of both persons (world space), both
//! persons' next F speech rows and each person's future trajectory (world space), returns the
//! next F frames of the persons it generates, in world space. Each person is normalised as
//! its own primary: its root x/z at the last past frame moved to the origin and the window
//! turned so that the person faces +Z there (the facing of its root path), as training cuts
//! its windows (`WindowConfig::face_forward`); the partner is expressed in that frame. Each
//! person's `m_ref` is the partner's same P played frames, so neither sees the other's output
//! of this window. The generated persons go through the denoiser as one batch per diffusion
//! step (doubled for guidance when gamma != 1), DDPM ancestral sampling over the configured
//! steps in the model's diffusion space, then the sample is de-standardised (a standardised
//! model), the normalisation is inverted and the 6D re-orthonormalised. With the model's
//! `root_from_trajectory` every step's x0 estimate has its root x / z set to the control
//! path's first (the root follows the path; `dyad_model::MotionOptions`).
//!
//! [`TrajectoryStep::run`]: G_traj once per window for both persons jointly: its past is both
//! persons' last P played root paths, normalised with the origin person as the primary (its
//! last path position at the origin, facing +Z); an activity level; each person's anchor
//! (where the conversation started) when the model reads one; optionally a target point per
//! person (else the target's null token). Returns both future paths in world space.
//!
//! ## Why the window frame turns with the person (issue 23)
//! Before issue 23 a window was moved to the origin but kept the world's yaw. Whatever part of
//! a model's output does not turn with its inputs (a bias of the root channels, a facing the
//! model settles on) was then the same *world* displacement and facing in every window and
//! for both persons, who share the weights: the runtime added it up window after window and
//! the pair walked away in tandem in one world direction, every facing settling on one world
//! yaw. In the person's own frame the step is a function of the inputs relative to the
//! person only, so a rotation of the whole scene rotates its output exactly, for any weights
//! (`dyad_runtime::probe` measures it). A bias is then a motion relative to the body, which
//! training sees and corrects, not a drift of the world.

use burn::tensor::{Bool, Device, Tensor, TensorData};
use dyad_data::dataset::Normalisation;
use dyad_data::layout::{MOTION_DIM, ROOT, SPEECH_DIM, TRAJ_DIM};
use dyad_model::noise::{constant_timestep, gaussian};
use dyad_model::{
    Diffusion, MotionConditions, MotionDenoiser, TrajectoryConditions, TrajectoryModel,
};
use rand::Rng;

use crate::error::RuntimeError;
use crate::rows::{canonical_row, root_xz};

/// The inputs of one two-person motion window. Rows are frame-major, world space.
#[derive(Debug, Clone)]
pub struct MotionStepInput<'a> {
    /// Each person's last P played frames, `[P][395]`.
    pub past: [&'a [Vec<f32>]; 2],
    /// Each person's next F speech rows, flattened `[F * 29]`.
    pub speech: [&'a [f32]; 2],
    /// Each person's future trajectory, `[F][8]`.
    pub trajectory: [&'a [[f32; TRAJ_DIM]]; 2],
    /// Each person's facing (yaw about +Y, radians; 0 faces +Z) at its last past frame, from
    /// its root path: the window is turned so that the person faces +Z there.
    pub facing: [f64; 2],
    /// Which persons to generate (given-partner mode generates one).
    pub generate: [bool; 2],
    /// Force a person's partner groups to their null tokens (no reaction to the partner).
    pub partner_masked: [bool; 2],
    /// Replace both speech groups of a person by their null tokens (audio off); needs a model
    /// with an own-speech null token ([`MotionDenoiser::has_speech_null`]).
    pub speech_masked: [bool; 2],
}

/// The motion denoiser with its diffusion process and guidance scale.
#[derive(Debug, Clone)]
pub struct MotionStep {
    pub model: MotionDenoiser,
    pub diffusion: Diffusion,
    /// Classifier-free guidance gamma (1 = conditional only).
    pub gamma: f32,
    /// Guidance over the own speech (1 = none; `dyad_model::guidance`).
    pub speech_gamma: f32,
    pub device: Device,
}

fn tensor(values: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// The window frame of a person: its last past root at the origin, facing +Z.
fn normalisation_of(past: &[Vec<f32>], facing: f64) -> Normalisation {
    let (x, z) = root_xz(past.last().expect("P > 0 past frames"));
    Normalisation {
        origin_x: x,
        origin_z: z,
        yaw: -facing,
    }
}

impl MotionStep {
    /// Past frames P the model reads.
    pub fn past_frames(&self) -> usize {
        self.model.config.past_frames
    }

    /// Future frames F the model writes.
    pub fn future_frames(&self) -> usize {
        self.model.config.future_frames
    }

    /// The x0 estimate (model space) with its root x / z columns set to `x` and `z`, the
    /// control path's in the model space (`root_from_trajectory`).
    ///
    /// # Shapes
    /// - x0, output: `[batch, F, 395]`; x, z: `[batch, F, 1]`
    fn root_on_path(x0: Tensor<3>, x: Tensor<3>, z: Tensor<3>) -> Tensor<3> {
        let [b, f, _] = x0.dims();
        let r = ROOT.start;
        x0.slice_assign([0..b, 0..f, r..r + 1], x)
            .slice_assign([0..b, 0..f, r + 2..r + 3], z)
    }

    /// Generates the next F frames of the persons in `input.generate`. Each person's noise
    /// comes from its own stream (`rngs[person]`), so a person's result does not depend on
    /// whether the other is generated in the same batch.
    ///
    /// # Shapes
    /// - past: 2 x `[P][395]`; speech: 2 x `[F * 29]`; trajectory: 2 x `[F][8]`
    /// - output: per person `Some([F][395])` when generated, else `None`
    pub fn run(
        &self,
        input: &MotionStepInput,
        rngs: &mut [impl Rng; 2],
    ) -> Result<[Option<Vec<Vec<f32>>>; 2], RuntimeError> {
        let (p, f) = (self.past_frames(), self.future_frames());
        for person in 0..2 {
            if input.past[person].len() != p
                || input.speech[person].len() != f * SPEECH_DIM
                || input.trajectory[person].len() != f
            {
                return Err(RuntimeError::Input(format!(
                    "person {}: {} past frames, {} speech values, {} trajectory rows; the model needs {p}, {}, {f}",
                    ["A", "B"][person],
                    input.past[person].len(),
                    input.speech[person].len(),
                    input.trajectory[person].len(),
                    f * SPEECH_DIM
                )));
            }
        }
        let persons: Vec<usize> = (0..2).filter(|&i| input.generate[i]).collect();
        if persons.is_empty() {
            return Ok([None, None]);
        }
        let b = persons.len();
        let mut past = Vec::with_capacity(b * p * MOTION_DIM);
        let mut partner = Vec::with_capacity(b * p * MOTION_DIM);
        let mut trajectory = Vec::with_capacity(b * f * TRAJ_DIM);
        let mut speech = Vec::with_capacity(b * f * SPEECH_DIM);
        let mut partner_speech = Vec::with_capacity(b * f * SPEECH_DIM);
        let mut norms = Vec::with_capacity(b);
        for &me in &persons {
            let other = 1 - me;
            let norm = normalisation_of(input.past[me], input.facing[me]);
            for (rows, out) in [
                (input.past[me], &mut past),
                (input.past[other], &mut partner),
            ] {
                for row in rows {
                    let mut r = row.clone();
                    norm.apply_motion(&mut r);
                    out.extend_from_slice(&r);
                }
            }
            for row in input.trajectory[me] {
                let mut r = *row;
                norm.apply_trajectory(&mut r);
                trajectory.extend_from_slice(&r);
            }
            speech.extend_from_slice(input.speech[me]);
            partner_speech.extend_from_slice(input.speech[other]);
            norms.push(norm);
        }
        let d = &self.device;
        let masked: Vec<bool> = persons.iter().map(|&i| input.partner_masked[i]).collect();
        let speech_masked: Vec<bool> = persons.iter().map(|&i| input.speech_masked[i]).collect();
        // `root_from_trajectory`: the control path's x / z (window frame) in the model's
        // diffusion space, `[b, F, 1]` each, written into every step's x0 estimate.
        let control_xz = self.model.config.root_from_trajectory.then(|| {
            let column = |c: usize, root: usize| {
                let (mean, std) = match &self.model.config.standardise {
                    Some(s) => (s.motion_mean[root], s.motion_std[root]),
                    None => (0.0, 1.0),
                };
                let values = trajectory
                    .chunks_exact(TRAJ_DIM)
                    .map(|row| (row[c] - mean) / std)
                    .collect();
                tensor(values, [b, f, 1], d)
            };
            (column(0, ROOT.start), column(1, ROOT.start + 2))
        });
        let conditions = MotionConditions {
            past_motion: tensor(past, [b, p, MOTION_DIM], d),
            trajectory: tensor(trajectory, [b, f, TRAJ_DIM], d),
            speech: tensor(speech, [b, f, SPEECH_DIM], d),
            partner_motion: tensor(partner, [b, p, MOTION_DIM], d),
            partner_speech: tensor(partner_speech, [b, f, SPEECH_DIM], d),
            partner_masked: masked
                .iter()
                .any(|&m| m)
                .then(|| Tensor::<1, Bool>::from_data(TensorData::new(masked, [b]), d)),
            speech_masked: speech_masked
                .iter()
                .any(|&m| m)
                .then(|| Tensor::<1, Bool>::from_data(TensorData::new(speech_masked, [b]), d)),
        };
        let noise = |rngs: &mut [_; 2]| {
            Tensor::cat(
                persons
                    .iter()
                    .map(|&i| gaussian(&mut rngs[i], [1, f, MOTION_DIM], d))
                    .collect(),
                0,
            )
        };
        // The model's own inference path: with `cacheable_conditions` the condition tokens
        // are encoded once per window and each step runs only the step and x_t tokens.
        let mut predictor = self
            .model
            .predictor(&conditions, self.gamma)?
            .with_speech_guidance(self.speech_gamma)?;
        let mut x = noise(rngs);
        for t in (0..self.diffusion.steps()).rev() {
            let mut x0 = predictor.predict(x.clone(), constant_timestep(t, b, d))?;
            if let Some((cx, cz)) = &control_xz {
                x0 = Self::root_on_path(x0, cx.clone(), cz.clone());
            }
            let z = if t == 0 {
                Tensor::zeros([b, f, MOTION_DIM], d)
            } else {
                noise(rngs)
            };
            x = self.diffusion.p_step(x, x0, t, z);
        }
        // Back from the model's diffusion space (standardised features) to raw features.
        let x0 = self.model.from_model_space(x);
        let values: Vec<f32> = x0
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| RuntimeError::Input(format!("reading the model output: {e:?}")))?;
        let mut out: [Option<Vec<Vec<f32>>>; 2] = [None, None];
        for (k, &me) in persons.iter().enumerate() {
            let rows = values[k * f * MOTION_DIM..(k + 1) * f * MOTION_DIM]
                .chunks_exact(MOTION_DIM)
                .map(|r| {
                    let mut r = r.to_vec();
                    norms[k].invert_motion(&mut r);
                    canonical_row(&r)
                })
                .collect::<Vec<_>>();
            if rows.iter().flatten().any(|v| !v.is_finite()) {
                return Err(RuntimeError::NonFinite(format!(
                    "the motion model produced a non-finite value for person {}",
                    ["A", "B"][me]
                )));
            }
            out[me] = Some(rows);
        }
        Ok(out)
    }
}

/// The inputs of one trajectory window (both persons jointly). World space.
#[derive(Debug, Clone)]
pub struct TrajectoryStepInput<'a> {
    /// Each person's last P played root paths, `[P][8]`.
    pub past: [&'a [[f32; TRAJ_DIM]]; 2],
    /// Each person's next F speech rows, flattened `[F * 29]`.
    pub speech: [&'a [f32]; 2],
    /// Activity level in [0, 10].
    pub activity: f32,
    /// Each person's anchor, the path row where its conversation started (world space); read
    /// by a model with an anchor group ([`TrajectoryModel::has_anchor`]).
    pub anchor: [[f32; TRAJ_DIM]; 2],
    /// Optional target floor position (x, z) per person.
    pub target: [Option<(f64, f64)>; 2],
    /// Whose last past position is the window's origin (0 = A, 1 = B). Training puts either
    /// person there ("alternant" primary), so both are in distribution; at run time the person
    /// at the origin has no anchor of its own, and a bias in its predicted path compounds
    /// window after window. With one person given (Table 4), the generator puts the given one
    /// there: a generated A at the origin beside a given B walked 25 m away in 30 s, with the
    /// origin at B it stays 0.1-0.6 m beside it (the synthetic benchmark's Full model).
    pub origin: usize,
}

/// The trajectory model with its diffusion process.
#[derive(Debug, Clone)]
pub struct TrajectoryStep {
    pub model: TrajectoryModel,
    pub diffusion: Diffusion,
    pub device: Device,
}

impl TrajectoryStep {
    /// Both persons' future paths `[F][8]`, world space.
    ///
    /// # Shapes
    /// - past: 2 x `[P][8]`; speech: 2 x `[F * 29]`
    /// - output: 2 x `[F][8]`
    pub fn run(
        &self,
        input: &TrajectoryStepInput,
        rng: &mut impl Rng,
    ) -> Result<[Vec<[f32; TRAJ_DIM]>; 2], RuntimeError> {
        let (p, f) = (
            self.model.config.past_frames,
            self.model.config.future_frames,
        );
        for person in 0..2 {
            if input.past[person].len() != p || input.speech[person].len() != f * SPEECH_DIM {
                return Err(RuntimeError::Input(format!(
                    "trajectory model, person {}: {} past rows and {} speech values; it needs {p} and {}",
                    ["A", "B"][person],
                    input.past[person].len(),
                    input.speech[person].len(),
                    f * SPEECH_DIM
                )));
            }
        }
        if input.origin > 1 {
            return Err(RuntimeError::Input(format!(
                "trajectory origin person {} (0 = A, 1 = B)",
                input.origin
            )));
        }
        let last = input.past[input.origin][p - 1];
        // The origin person faces +Z at the window's origin (module docs).
        let norm = Normalisation {
            origin_x: f64::from(last[0]),
            origin_z: f64::from(last[1]),
            yaw: -dyad_data::dataset::trajectory::row_yaw(&last),
        };
        let d = &self.device;
        let past = |person: usize| {
            let mut rows: Vec<f32> = input.past[person].iter().flatten().copied().collect();
            norm.apply_trajectory(&mut rows);
            tensor(rows, [1, p, TRAJ_DIM], d)
        };
        let mut target = Vec::with_capacity(4);
        let mut target_masked = Vec::with_capacity(2);
        for t in input.target {
            let (x, z) = t.unwrap_or((norm.origin_x, norm.origin_z));
            let mut row = dyad_data::dataset::trajectory::trajectory_row(x, z, 0.0);
            norm.apply_trajectory(&mut row);
            target.extend_from_slice(&row[..2]);
            target_masked.push(t.is_none());
        }
        let anchor = self.model.has_anchor().then(|| {
            input.anchor.map(|row| {
                let mut row = row;
                norm.apply_trajectory(&mut row);
                tensor(row.to_vec(), [1, 1, TRAJ_DIM], d)
            })
        });
        let conditions = TrajectoryConditions {
            past: [past(0), past(1)],
            anchor,
            speech: [
                tensor(input.speech[0].to_vec(), [1, f, SPEECH_DIM], d),
                tensor(input.speech[1].to_vec(), [1, f, SPEECH_DIM], d),
            ],
            activity: Tensor::from_data(TensorData::new(vec![input.activity], [1]), d),
            target: Tensor::from_data(TensorData::new(target, [1, 2, 2]), d),
            target_masked: Some(Tensor::from_data(TensorData::new(target_masked, [1, 2]), d)),
        };
        let mut predictor = self.model.predictor(&conditions)?;
        let x0 = self
            .diffusion
            .sample([1, f, 2 * TRAJ_DIM], rng, d, |x_t, t| {
                predictor.predict(x_t, t)
            })?;
        // Back from the model's diffusion space (standardised paths) to the window frame.
        let x0 = self.model.from_model_space(x0);
        let mut values: Vec<f32> = x0
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| RuntimeError::Input(format!("reading the trajectory output: {e:?}")))?;
        if values.iter().any(|v| !v.is_finite()) {
            return Err(RuntimeError::NonFinite(
                "the trajectory model produced a non-finite value".into(),
            ));
        }
        let mut persons = [Vec::with_capacity(f), Vec::with_capacity(f)];
        for frame in values.chunks_exact_mut(2 * TRAJ_DIM) {
            for (person, rows) in persons.iter_mut().enumerate() {
                let row = &mut frame[person * TRAJ_DIM..(person + 1) * TRAJ_DIM];
                norm.invert_trajectory(row);
                // Re-orthonormalise the facing: back to a proper yaw rotation.
                let yaw = f64::from(row[4]).atan2(f64::from(row[2]));
                rows.push(dyad_data::dataset::trajectory::trajectory_row(
                    f64::from(row[0]),
                    f64::from(row[1]),
                    yaw,
                ));
            }
        }
        Ok(persons)
    }
}
