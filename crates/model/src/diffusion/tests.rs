//! Tests of the diffusion schedule, sampler and x0 readout (`super`).

use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn assert_close(got: &[f32], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        assert!((g as f64 - w).abs() <= tol, "{what}[{i}]: {g} vs {w}");
    }
}

#[test]
fn schedule_is_pinned_to_the_spec_values() {
    let d = DiffusionConfig::default().init().unwrap();
    assert_eq!(d.steps(), 8);
    // SPEC 4.2, printed to 6 decimals.
    let alpha_bar = [
        0.957805, 0.847012, 0.684227, 0.493844, 0.304395, 0.144272, 0.037472,
    ];
    assert_close(&d.alpha_bar()[..7], &alpha_bar, 1e-6, "alpha_bar");
    assert!(
        (d.alpha_bar()[7] as f64 - 3.7e-5).abs() < 5e-7,
        "{}",
        d.alpha_bar()[7]
    );
    assert_eq!(d.betas()[7], 0.999, "the last beta is capped");
    let coef1 = [
        1.0, 0.739971, 0.560139, 0.454719, 0.387556, 0.339155, 0.292124, 0.193390,
    ];
    let coef2 = [
        0.0, 0.259367, 0.435448, 0.530012, 0.571276, 0.559628, 0.453090, 0.030439,
    ];
    assert_close(d.posterior_mean_coef1(), &coef1, 1e-6, "coef1");
    assert_close(d.posterior_mean_coef2(), &coef2, 1e-6, "coef2");
    assert_eq!(d.posterior_std()[0], 0.0);
}

#[test]
fn karras_schedule_puts_the_steps_at_the_configured_noise_levels() {
    let d = DiffusionConfig {
        schedule: Schedule::Karras,
        sigma_min: 0.01,
        sigma_max: 10.0,
        rho: 1.0,
        steps: 4,
        ..Default::default()
    }
    .init()
    .unwrap();
    // rho = 1: sigmas evenly spaced 0.01, 3.34, 6.67, 10; alpha_bar = 1 / (1 + sigma^2).
    let sigmas = [0.01, 0.01 + 9.99 / 3.0, 0.01 + 2.0 * 9.99 / 3.0, 10.0];
    let want: Vec<f64> = sigmas.iter().map(|s| 1.0 / (1.0 + s * s)).collect();
    assert_close(d.alpha_bar(), &want, 1e-6, "alpha_bar");
    // The betas reproduce the table (no cap reached).
    let mut product = 1.0f64;
    for (beta, want) in d.betas().iter().zip(&want) {
        product *= 1.0 - f64::from(*beta);
        assert!((product - want).abs() < 1e-6);
    }
    let bad = DiffusionConfig {
        schedule: Schedule::Karras,
        sigma_max: 0.001,
        ..Default::default()
    };
    assert!(
        bad.init()
            .unwrap_err()
            .to_string()
            .contains("diffusion.sigma_max")
    );
}

#[test]
fn x0_smoothing_is_applied_to_the_prediction_of_every_step() {
    let device = Device::flex();
    let smooth = DiffusionConfig {
        x0_smoothing: 2.0,
        ..Default::default()
    }
    .init()
    .unwrap();
    let plain = DiffusionConfig::default().init().unwrap();
    // An oracle that returns an alternating (pure jitter) x0: the smoothed sampler's
    // result at t = 0 is the smoothed x0, the plain one returns it as is.
    let jitter: Vec<f32> = (0..20)
        .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    let target = Tensor::<3>::from_data(TensorData::new(jitter.clone(), [1, 20, 1]), &device);
    let oracle = |_x: Tensor<3>, _t: Tensor<1, Int>| Ok(target.clone());
    let run = |d: &Diffusion| {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        d.sample([1, 20, 1], &mut rng, &device, oracle)
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
    };
    let (p, s) = (run(&plain), run(&smooth));
    for (got, want) in p.iter().zip(&jitter) {
        assert!((got - want).abs() < 1e-5);
    }
    let interior = s[5..15].iter().map(|v| v.abs()).fold(0.0f32, f32::max);
    assert!(
        interior < 0.05,
        "alternating x0 survives smoothing: {interior}"
    );
}

#[test]
fn x0_smoothing_slow_smooths_the_slow_columns_more_and_leaves_the_arms_to_x0_smoothing() {
    use dyad_data::layout::{CONTACT, MOTION_DIM, ROOT};
    use dyad_data::skeleton::Skeleton;
    let device = Device::flex();
    let frames = 30;
    // Every column the same 4-frame sinusoid (7.5 Hz at 30 fps: the motion model's jitter).
    let wave: Vec<f32> = (0..frames)
        .flat_map(|f| {
            let v = (std::f32::consts::TAU * f as f32 / 4.0).sin();
            std::iter::repeat_n(v, MOTION_DIM)
        })
        .collect();
    let x = || {
        Tensor::<3>::from_data(
            TensorData::new(wave.clone(), [1, frames, MOTION_DIM]),
            &device,
        )
    };
    let config = |fast: f64, slow: f64| DiffusionConfig {
        x0_smoothing: fast,
        x0_smoothing_slow: slow,
        ..Default::default()
    };
    let out = |c: DiffusionConfig| {
        c.init()
            .unwrap()
            .smooth_x0(x())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
    };
    // Largest amplitude left in the interior frames, per column.
    let left = |v: &[f32], c: usize| {
        (8..frames - 8)
            .map(|f| v[f * MOTION_DIM + c].abs())
            .fold(0.0f32, f32::max)
    };
    let rig = Skeleton::mixamo();
    let (head, hand) = (
        rig.index_of("Head").unwrap(),
        rig.index_of("LeftHand").unwrap(),
    );
    let both = out(config(0.5, 3.0));
    let one = out(config(0.5, 0.0));
    // The head's and the root's columns get the wide smoother: the wave is gone; the hand's,
    // the contacts' get the narrow one, as without x0_smoothing_slow.
    for c in [6 * head, 6 * head + 5, ROOT.start, ROOT.start + 1] {
        assert!(left(&both, c) < 0.02, "column {c}: {}", left(&both, c));
    }
    for c in [6 * hand, 6 * hand + 3, CONTACT.start] {
        assert_eq!(left(&both, c), left(&one, c), "column {c}");
        assert!(left(&both, c) > 0.3, "column {c}: {}", left(&both, c));
    }
    // Without x0_smoothing the fast columns pass as they are.
    let raw = out(config(0.0, 3.0));
    assert_eq!(left(&raw, 6 * hand), 1.0);
    // A trajectory-model x0 (another width): every column is slow.
    let traj: Vec<f32> = (0..frames)
        .flat_map(|f| std::iter::repeat_n(wave[f * MOTION_DIM], 16))
        .collect();
    let t = Tensor::<3>::from_data(TensorData::new(traj, [1, frames, 16]), &device);
    let smoothed = config(0.0, 3.0)
        .init()
        .unwrap()
        .smooth_x0(t)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert!(smoothed[8 * 16..22 * 16].iter().all(|v| v.abs() < 0.02));
    // Validated like x0_smoothing.
    let err = config(0.0, -1.0).init().unwrap_err().to_string();
    assert!(err.contains("diffusion.x0_smoothing_slow"), "{err}");
}

#[test]
fn the_last_step_returns_the_x0_estimate_and_ignores_its_noise() {
    let device = Device::flex();
    for config in [
        DiffusionConfig::default(),
        DiffusionConfig {
            schedule: Schedule::Karras,
            sigma_min: 0.01,
            sigma_max: 5.0,
            ..Default::default()
        },
    ] {
        let d = config.init().unwrap();
        let x_t = Tensor::<3>::from_data(TensorData::new(vec![5.0f32; 6], [1, 3, 2]), &device);
        let x0 = Tensor::<3>::from_data(
            TensorData::new(vec![0.5f32, -1.0, 2.0, 0.0, 1.5, 3.0], [1, 3, 2]),
            &device,
        );
        let loud = Tensor::<3>::from_data(TensorData::new(vec![100.0f32; 6], [1, 3, 2]), &device);
        let got: Vec<f32> = d
            .p_step(x_t.clone(), x0.clone(), 0, loud)
            .into_data()
            .try_to_vec()
            .unwrap();
        assert_eq!(got, vec![0.5f32, -1.0, 2.0, 0.0, 1.5, 3.0]);
        // At t > 0 the noise is added with the posterior's std.
        let quiet = Tensor::<3>::zeros([1, 3, 2], &device);
        let loud = Tensor::<3>::from_data(TensorData::new(vec![1.0f32; 6], [1, 3, 2]), &device);
        let a: Vec<f32> = d
            .p_step(x_t.clone(), x0.clone(), 3, loud)
            .into_data()
            .try_to_vec()
            .unwrap();
        let b: Vec<f32> = d
            .p_step(x_t, x0, 3, quiet)
            .into_data()
            .try_to_vec()
            .unwrap();
        let std = d.posterior_std()[3];
        assert!(std > 0.0);
        for (a, b) in a.iter().zip(&b) {
            assert!((a - b - std).abs() < 1e-5, "{a} - {b} != {std}");
        }
    }
}

#[test]
fn preconditioning_reads_the_output_as_a_skip_from_x_t() {
    let device = Device::flex();
    let d = DiffusionConfig {
        precondition: true,
        ..Default::default()
    }
    .init()
    .unwrap();
    let plain = DiffusionConfig::default().init().unwrap();
    let x_t = Tensor::<3>::from_data(TensorData::new(vec![2.0f32, 4.0], [2, 1, 1]), &device);
    let out = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, -1.0], [2, 1, 1]), &device);
    let t = Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 7], [2]), &device);
    let got: Vec<f32> = d
        .x0_from_output(x_t.clone(), out.clone(), t.clone())
        .into_data()
        .try_to_vec()
        .unwrap();
    // Hand-computed from the tables: sqrt(ab) x_t + sqrt(1 - ab) F per sample.
    let ab = d.alpha_bar();
    let want = [
        ab[0].sqrt() * 2.0 + (1.0 - ab[0]).sqrt(),
        ab[7].sqrt() * 4.0 - (1.0 - ab[7]).sqrt(),
    ];
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 1e-5, "{g} vs {w}");
    }
    // Near t = 0 the estimate is almost x_t; at t = N - 1 almost the output.
    assert!(
        (got[0] - 2.0).abs() < 0.5 && (got[1] + 1.0).abs() < 0.05,
        "{got:?}"
    );
    // The same reading in the sampler's step: at t = 0 p_step returns it.
    let step: Vec<f32> = d
        .p_step(
            x_t.clone().narrow(0, 0, 1),
            out.clone().narrow(0, 0, 1),
            0,
            Tensor::zeros([1, 1, 1], &device),
        )
        .into_data()
        .try_to_vec()
        .unwrap();
    assert!((step[0] - want[0]).abs() < 1e-5);
    // Without the option the output is x0 itself.
    let same: Vec<f32> = plain
        .x0_from_output(x_t, out, t)
        .into_data()
        .try_to_vec()
        .unwrap();
    assert_eq!(same, vec![1.0f32, -1.0]);
}

#[test]
fn dct_bases_band_limit_the_estimate_in_training_and_sampling() {
    let device = Device::flex();
    let d = DiffusionConfig {
        x0_dct_bases: 5,
        ..Default::default()
    }
    .init()
    .unwrap();
    let jitter: Vec<f32> = (0..20)
        .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    let target = Tensor::<3>::from_data(TensorData::new(jitter, [1, 20, 1]), &device);
    let t = Tensor::<1, Int>::zeros([1], &device);
    let trained: Vec<f32> = d
        .x0_from_output(Tensor::zeros([1, 20, 1], &device), target.clone(), t)
        .into_data()
        .try_to_vec()
        .unwrap();
    let oracle = |_x: Tensor<3>, _t: Tensor<1, Int>| Ok(target.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let sampled: Vec<f32> = d
        .sample([1, 20, 1], &mut rng, &device, oracle)
        .unwrap()
        .into_data()
        .try_to_vec()
        .unwrap();
    assert_eq!(trained, sampled);
    let peak = sampled.iter().map(|v| v.abs()).fold(0.0f32, f32::max);
    assert!(peak < 0.4, "alternating x0 survives the band limit: {peak}");
    let err = DiffusionConfig {
        x0_dct_bases: 20_000,
        ..Default::default()
    }
    .init()
    .unwrap_err()
    .to_string();
    assert!(err.contains("diffusion.x0_dct_bases"), "{err}");
}

#[test]
fn invalid_configs_name_the_key() {
    let bad = DiffusionConfig {
        steps: 0,
        ..Default::default()
    };
    assert!(
        bad.init()
            .unwrap_err()
            .to_string()
            .contains("diffusion.steps")
    );
    let bad = DiffusionConfig {
        max_beta: 1.0,
        ..Default::default()
    };
    assert!(
        bad.init()
            .unwrap_err()
            .to_string()
            .contains("diffusion.max_beta")
    );
}

#[test]
fn q_sample_uses_each_samples_own_step() {
    let device = Device::flex();
    let d = DiffusionConfig::default().init().unwrap();
    let x0 = Tensor::<3>::ones([2, 1, 1], &device);
    let noise = Tensor::<3>::ones([2, 1, 1], &device).mul_scalar(2.0);
    let t = Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 7], [2]), &device);
    let x: Vec<f32> = d.q_sample(x0, t, noise).into_data().try_to_vec().unwrap();
    for (got, step) in x.iter().zip([0usize, 7]) {
        let a = d.alpha_bar()[step] as f64;
        let want = a.sqrt() + 2.0 * (1.0 - a).sqrt();
        assert!(
            (*got as f64 - want).abs() < 1e-6,
            "t={step}: {got} vs {want}"
        );
    }
}

#[test]
fn sampling_with_an_oracle_returns_the_data_and_is_seeded() {
    let device = Device::flex();
    let d = DiffusionConfig::default().init().unwrap();
    let target = gaussian(&mut ChaCha8Rng::seed_from_u64(3), [2, 3, 4], &device);
    let oracle = |_x: Tensor<3>, _t: Tensor<1, Int>| Ok(target.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let x = d.sample([2, 3, 4], &mut rng, &device, oracle).unwrap();
    x.into_data()
        .assert_approx_eq::<f32>(&target.clone().into_data(), Default::default());

    // A predictor that depends on x_t: the result depends on the seed, reproducibly.
    let damp = |x: Tensor<3>, _t: Tensor<1, Int>| Ok(x.mul_scalar(0.5));
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x = d.sample([1, 2, 3], &mut rng, &device, damp).unwrap();
        x.into_data().try_to_vec::<f32>().unwrap()
    };
    assert_eq!(run(1), run(1));
    assert_ne!(run(1), run(2));
}
