//! Gradients reach every parameter; the loss terms match hand-computed values; zero-weight
//! terms are not computed.

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Gradients, Tensor, TensorData};
use dyad_model::{ForwardKinematics, LossWeights, MotionLoss, noise};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{bools, random_conditions, tiny_config};

/// Collects the parameters whose gradient is missing or identically zero.
pub struct DeadParameters<'a> {
    pub grads: &'a Gradients,
    pub path: Vec<String>,
    pub dead: Vec<String>,
    pub seen: usize,
}

impl<'a> DeadParameters<'a> {
    pub fn check<M: Module>(module: &M, grads: &'a Gradients) -> (usize, Vec<String>) {
        let mut visitor = Self {
            grads,
            path: vec![],
            dead: vec![],
            seen: 0,
        };
        module.visit(&mut visitor);
        (visitor.seen, visitor.dead)
    }
}

impl ModuleVisitor for DeadParameters<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.seen += 1;
        let alive = param
            .val()
            .grad(self.grads)
            .is_some_and(|g| g.abs().max().into_scalar::<f32>() > 0.0);
        if !alive {
            self.dead.push(self.path.join("."));
        }
    }
}

/// A 65-joint chain (each joint 0.1 m above its parent), for loss tests that need the layout
/// but not the Mixamo offsets. Feet: left = joints 1, 2; right = joint 3.
fn chain_loss(weights: LossWeights) -> MotionLoss {
    let parents: Vec<Option<usize>> = (0..65usize).map(|j| j.checked_sub(1)).collect();
    let offsets = vec![[0.0, 0.1, 0.0]; 65];
    let fk = ForwardKinematics::new(&parents, &offsets).unwrap();
    MotionLoss::new(weights, fk, [vec![1, 2], vec![3]]).unwrap()
}

#[test]
fn gradient_reaches_every_parameter_of_the_denoiser() {
    let device = Device::flex().autodiff();
    device.seed(0);
    let config = tiny_config();
    let model = config.init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut c = random_conditions(&mut rng, &config, 2, &device);
    // One sample masked (null tokens get gradient), one not (partner projections do).
    c.partner_masked = Some(bools(&[true, false], &device));
    let x0 = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let x_t = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let prediction = model.forward(x_t, t, &c).unwrap();
    let loss = chain_loss(LossWeights::default());
    let terms = loss.forward(prediction, x0, c.past_motion.clone()).unwrap();
    let grads = terms.total.backward();
    let (seen, dead) = DeadParameters::check(&model, &grads);
    assert!(seen > 20, "visited only {seen} parameters");
    assert!(dead.is_empty(), "parameters without gradient: {dead:?}");
}

fn rest_motion(frames: usize, device: &Device) -> Vec<f32> {
    let mut frame = [1.0f32, 0.0, 0.0, 0.0, 1.0, 0.0].repeat(65);
    frame.extend([0.0, 0.9, 0.0, 1.0, 1.0]);
    let _ = device;
    frame.repeat(frames)
}

fn tensor(values: Vec<f32>, frames: usize, device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(values, [1, frames, 395]), device)
}

#[test]
fn terms_match_hand_computed_values() {
    let device = Device::flex();
    // Target and past: rest pose, root at (0, 0.9, 0), both feet in contact. Prediction: the
    // root shifted along x by 0.1, 0.3, 0.5 in frames 0..3 (velocity 0.2 per frame).
    let target = rest_motion(3, &device);
    let mut prediction = target.clone();
    for (f, shift) in [0.1f32, 0.3, 0.5].into_iter().enumerate() {
        prediction[f * 395 + 390] += shift;
    }
    let past = tensor(rest_motion(2, &device), 2, &device);
    let loss = chain_loss(LossWeights::default());
    let terms = loss
        .forward(
            tensor(prediction.clone(), 3, &device),
            tensor(target.clone(), 3, &device),
            past.clone(),
        )
        .unwrap();
    let value = |name: &str| {
        terms
            .get(name)
            .unwrap()
            .value
            .clone()
            .unwrap()
            .into_scalar::<f32>() as f64
    };
    let want = [
        ("samp", (0.01 + 0.09 + 0.25) / (3.0 * 395.0)),
        ("pos", (0.01 + 0.09 + 0.25) / 3.0 / 3.0),
        ("vel", 0.04 / 3.0),
        ("smo", 0.01 / 3.0),
        ("foot", 0.04 / 3.0),
    ];
    for (name, w) in want {
        assert!(
            (value(name) - w).abs() < 1e-6,
            "{name}: {} vs {w}",
            value(name)
        );
    }
    let total: f64 = want
        .iter()
        .zip(LossWeights::default().named())
        .map(|((_, v), (_, w))| v * w)
        .sum();
    assert!((terms.total.clone().into_scalar::<f32>() as f64 - total).abs() < 1e-6);

    // Contact gating: no right contact leaves the (equal) left-foot velocity; no contact at
    // all gives 0.
    let mut gated = target.clone();
    for f in 0..3 {
        gated[f * 395 + 394] = 0.0;
    }
    let terms = loss
        .forward(
            tensor(prediction.clone(), 3, &device),
            tensor(gated.clone(), 3, &device),
            past.clone(),
        )
        .unwrap();
    let foot = terms
        .get("foot")
        .unwrap()
        .value
        .clone()
        .unwrap()
        .into_scalar::<f32>();
    assert!((foot as f64 - 0.04 / 3.0).abs() < 1e-6, "{foot}");
    for f in 0..3 {
        gated[f * 395 + 393] = 0.0;
    }
    let terms = loss
        .forward(
            tensor(prediction, 3, &device),
            tensor(gated, 3, &device),
            past,
        )
        .unwrap();
    assert_eq!(
        terms
            .get("foot")
            .unwrap()
            .value
            .clone()
            .unwrap()
            .into_scalar::<f32>(),
        0.0
    );
}

#[test]
fn zero_weight_terms_are_not_computed_and_the_total_is_the_rest() {
    let device = Device::flex();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let prediction = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let target = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let past = noise::gaussian(&mut rng, [2, 3, 395], &device);
    let only_samp = LossWeights {
        samp: 1.0,
        pos: 0.0,
        vel: 0.0,
        smo: 0.0,
        foot: 0.0,
    };
    let terms = chain_loss(only_samp)
        .forward(prediction.clone(), target.clone(), past.clone())
        .unwrap();
    let names: Vec<_> = terms
        .terms
        .iter()
        .map(|t| (t.name, t.value.is_some()))
        .collect();
    assert_eq!(
        names,
        [
            ("samp", true),
            ("pos", false),
            ("vel", false),
            ("smo", false),
            ("foot", false)
        ]
    );
    let mse = (prediction.clone() - target.clone())
        .square()
        .mean()
        .into_scalar::<f32>();
    assert_eq!(terms.total.into_scalar::<f32>(), mse);

    let only_vel = LossWeights {
        samp: 0.0,
        pos: 0.0,
        vel: 0.5,
        smo: 0.0,
        foot: 0.0,
    };
    let terms = chain_loss(only_vel)
        .forward(prediction, target, past)
        .unwrap();
    assert!(
        terms.get("samp").unwrap().value.is_none() && terms.get("vel").unwrap().value.is_some()
    );

    let none = LossWeights {
        samp: 0.0,
        pos: 0.0,
        vel: 0.0,
        smo: 0.0,
        foot: 0.0,
    };
    assert!(
        none.validate()
            .unwrap_err()
            .to_string()
            .contains("at least one")
    );
    let negative = LossWeights {
        pos: -1.0,
        ..Default::default()
    };
    assert!(
        negative
            .validate()
            .unwrap_err()
            .to_string()
            .contains("pos = -1")
    );
}

#[test]
fn mixamo_loss_gates_the_foot_term_by_contact() {
    let device = Device::flex();
    let rig = dyad_data::skeleton::Skeleton::mixamo();
    let loss = MotionLoss::from_skeleton(LossWeights::default(), &rig).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let prediction = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let past = noise::gaussian(&mut rng, [2, 3, 395], &device);
    let foot = |contact: f32| {
        let mut target = crate::values(noise::gaussian(&mut rng.clone(), [2, 4, 395], &device));
        for row in target.chunks_mut(395) {
            row[393] = contact;
            row[394] = contact;
        }
        let target = Tensor::<3>::from_data(TensorData::new(target, [2, 4, 395]), &device);
        let terms = loss
            .forward(prediction.clone(), target, past.clone())
            .unwrap();
        assert!(terms.total.clone().into_scalar::<f32>().is_finite());
        terms
            .get("foot")
            .unwrap()
            .value
            .clone()
            .unwrap()
            .into_scalar::<f32>()
    };
    assert!(foot(1.0) > 0.0);
    assert_eq!(foot(0.0), 0.0);
}
