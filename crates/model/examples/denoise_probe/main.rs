//! Where a trained motion denoiser's jitter comes from (issue 24, `docs/training.md`): on the
//! test windows of a prepared cache, per diffusion step t,
//! - **one step from the ground truth**: x_t = q(x0_gt, t, eps), x0_hat = G(x_t, t): the
//!   rotation columns' MSE, the jitter of x0_hat against the ground truth's (mean squared third
//!   difference along the frames, rotation columns, raw features) and the *pass-through*
//!   `k = <x0_hat - x0, e> / <e, e>` with `e = x_t / sqrt(alpha_bar) - x0` (the noise as an
//!   identity denoiser would leave it): 0 removes the noise, 1 copies it;
//! - **the sampling chain** from pure noise: the jitter of the x0 prediction at each step and
//!   of the final sample, for the DDPM sampler as the runtime runs it and for DDIM (eta 0).
//!
//! - **speech reliance**: per step t, the x0 error of the arm columns (shoulders, arms, hands,
//!   fingers; model space) with the window's own speech, with another window's speech in its
//!   place, and with the audio switched off (models trained with a positive
//!   `train.speech_mask_probability`): a model that reads the speech errs more with the wrong
//!   speech, most at the noisy steps where x_t tells little.
//!
//! - **speech guidance** (models with the own-speech null token): the DDPM chain with
//!   `x0 = x0(audio off) + g (x0(speech) - x0(audio off))` at g = 2 and 3.
//! - **gating**: after each chain, whether the sample's arms move in the windows where the
//!   ground truth's move (the one-window view of the battery's speak/listen ratio).
//!
//! Jitter is reported as a ratio to the ground truth's, for the first and the last 15 frames
//! of the window. No guidance (gamma 1); windows are the self-primary ones of validation.
//!
//! `denoise_probe <run|checkpoint|bundle> <cache> [windows] [test|train]` (build: `cargo build --workspace
//! --examples`; run `target/debug/examples/denoise_probe`; the speech measurements are in `speech.rs`).

use std::path::PathBuf;
use std::sync::Arc;

mod speech;

use burn::tensor::{Device, Int, Tensor, TensorData};
use dyad_data::dataset::cache::Cache;
use dyad_data::dataset::{Split, WindowConfig, WindowDataset, WindowItem};
use dyad_data::layout::{MOTION_DIM, ROT6D, SPEECH_DIM, TRAJ_DIM};
use dyad_model::noise::{constant_timestep, gaussian};
use dyad_model::stored::{CheckpointChoice, load};
use dyad_model::{Diffusion, MotionConditions, MotionDenoiser};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn stack(
    items: &[WindowItem],
    rows: usize,
    width: usize,
    f: impl Fn(&WindowItem) -> &[f32],
    d: &Device,
) -> Tensor<3> {
    let data: Vec<f32> = items.iter().flat_map(|i| f(i).iter().copied()).collect();
    Tensor::from_data(TensorData::new(data, [items.len(), rows, width]), d)
}

fn values(x: &Tensor<3>) -> Vec<f32> {
    x.clone()
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32 tensor")
}

/// Mean squared third difference along frames of the rotation columns, over frames `range`.
fn jitter(x: &[f32], batch: usize, frames: usize, range: std::ops::Range<usize>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for b in 0..batch {
        for f in range.start.max(3)..range.end.min(frames) {
            for c in ROT6D {
                let at = |k: usize| f64::from(x[(b * frames + k) * MOTION_DIM + c]);
                let d3 = at(f) - 3.0 * at(f - 1) + 3.0 * at(f - 2) - at(f - 3);
                sum += d3 * d3;
                n += 1;
            }
        }
    }
    sum / n.max(1) as f64
}

/// RMS third difference (per frame^3) of columns `cols` over all windows and frames.
fn rms3(x: &[f32], batch: usize, frames: usize, cols: std::ops::Range<usize>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for b in 0..batch {
        for f in 3..frames {
            for c in cols.clone() {
                let at = |k: usize| f64::from(x[(b * frames + k) * MOTION_DIM + c]);
                let d3 = at(f) - 3.0 * at(f - 1) + 3.0 * at(f - 2) - at(f - 3);
                sum += d3 * d3;
                n += 1;
            }
        }
    }
    (sum / n.max(1) as f64).sqrt()
}

/// The column groups whose jitter is printed: hips 6D, spine+neck+head 6D, arms 6D, root x/z, root y.
const GROUPS: [(&str, std::ops::Range<usize>); 5] = [
    ("hips", 0..6),
    ("spine", 6..36),
    ("l_arm", 42..66),
    ("root_x", 390..391),
    ("root_y", 391..392),
];

fn groups(x: &[f32], gt: &[f32], batch: usize, frames: usize) -> String {
    GROUPS
        .iter()
        .map(|(name, cols)| {
            format!(
                "{name} {:.2}",
                rms3(x, batch, frames, cols.clone())
                    / rms3(gt, batch, frames, cols.clone()).max(1e-9)
            )
        })
        .collect::<Vec<_>>()
        .join("  ")
}

fn rot_dot(a: &[f32], b: &[f32]) -> f64 {
    a.chunks_exact(MOTION_DIM)
        .zip(b.chunks_exact(MOTION_DIM))
        .map(|(x, y)| {
            ROT6D
                .map(|c| f64::from(x[c]) * f64::from(y[c]))
                .sum::<f64>()
        })
        .sum()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (model_path, cache_path) = (PathBuf::from(&args[1]), PathBuf::from(&args[2]));
    let n: usize = args
        .get(3)
        .map_or(32, |s| s.parse().expect("a window count"));
    let device = Device::flex();
    let trained = load(&model_path, CheckpointChoice::Best, &device).expect("a trained model");
    let model: MotionDenoiser = trained.motion.expect("a motion model");
    let diffusion: Diffusion = trained
        .manifest
        .diffusion
        .init()
        .expect("a diffusion config");
    let (p, f) = (model.config.past_frames, model.config.future_frames);
    let cache = Cache::open(&cache_path, None).expect("a prepared cache");
    let split = match args.get(4).map(String::as_str) {
        None | Some("test") => Split::Test,
        Some("train") => Split::Train,
        Some(other) => panic!("split `{other}`: test or train"),
    };
    let clips = Arc::new(cache.load_clips(Some(split)).expect("clips of the split"));
    let config = WindowConfig {
        past: p,
        future: f,
        stride: 15,
        ..Default::default()
    }
    .for_validation();
    let windows = WindowDataset::new(clips, config, 0, 0);
    let step = (windows.len() / n).max(1);
    let items: Vec<WindowItem> = (0..n).filter_map(|k| windows.get(k * step)).collect();
    let b = items.len();
    let d = &device;
    let conditions = MotionConditions {
        past_motion: stack(&items, p, MOTION_DIM, |i| &i.past, d),
        trajectory: stack(&items, f, TRAJ_DIM, |i| &i.trajectory, d),
        speech: stack(&items, f, SPEECH_DIM, |i| &i.speech, d),
        partner_motion: stack(&items, p, MOTION_DIM, |i| &i.partner_past, d),
        partner_speech: stack(&items, f, SPEECH_DIM, |i| &i.partner_speech, d),
        partner_masked: None,
        speech_masked: None,
    };
    let gt_raw = stack(&items, f, MOTION_DIM, |i| &i.future, d);
    let gt = values(&gt_raw);
    let gt_model = model.to_model_space(gt_raw);
    let (head, tail) = (0..15, f.saturating_sub(15)..f);
    let (j_head, j_tail) = (
        jitter(&gt, b, f, head.clone()),
        jitter(&gt, b, f, tail.clone()),
    );
    println!("{b} windows; ground-truth jitter head {j_head:.3e} tail {j_tail:.3e}");
    let predict = |x_t: Tensor<3>, t: usize| {
        let x0 = model
            .forward(x_t, constant_timestep(t, b, d), &conditions)
            .expect("forward");
        model.from_model_space(x0)
    };
    println!("one step from the ground truth:");
    println!("  t  alpha_bar  mse_rot     jit_head/gt  jit_tail/gt  passthrough");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for t in 0..diffusion.steps() {
        let eps = gaussian(&mut rng, [b, f, MOTION_DIM], d);
        let tt = Tensor::<1, Int>::from_data(TensorData::new(vec![t as i64; b], [b]), d);
        let x_t = diffusion.q_sample(gt_model.clone(), tt, eps);
        let ab = f64::from(diffusion.alpha_bar()[t]);
        let ident = values(&model.from_model_space(x_t.clone().div_scalar(ab.sqrt() as f32)));
        let x0 = values(&predict(x_t, t));
        if t + 1 >= diffusion.steps() / 2 {
            print!("  t={t} x0_hat");
            speech::gating(&x0, &gt, b, f);
        }
        let err: Vec<f32> = x0.iter().zip(&gt).map(|(a, g)| a - g).collect();
        let e: Vec<f32> = ident.iter().zip(&gt).map(|(a, g)| a - g).collect();
        let k = rot_dot(&err, &e) / rot_dot(&e, &e);
        let mse = rot_dot(&err, &err) / (b * f * ROT6D.len()) as f64;
        println!(
            "  {t}  {ab:.4}     {mse:.3e}   {:10.2}   {:10.2}   {k:.3}",
            jitter(&x0, b, f, head.clone()) / j_head,
            jitter(&x0, b, f, tail.clone()) / j_tail
        );
    }
    for t in [0usize, 3, 7] {
        // The same step with the noise left out: x_t = sqrt(alpha_bar) x0.
        let ab = f64::from(diffusion.alpha_bar()[t]);
        let x0 = values(&predict(gt_model.clone().mul_scalar(ab.sqrt() as f32), t));
        println!(
            "noise-free x_t at t={t}: rms3/gt by group: {}",
            groups(&x0, &gt, b, f)
        );
        let eps = gaussian(&mut rng, [b, f, MOTION_DIM], d);
        let tt = Tensor::<1, Int>::from_data(TensorData::new(vec![t as i64; b], [b]), d);
        let x0 = values(&predict(diffusion.q_sample(gt_model.clone(), tt, eps), t));
        println!(
            "noisy x_t at t={t}:      rms3/gt by group: {}",
            groups(&x0, &gt, b, f)
        );
    }
    speech::speech_reliance(&model, &diffusion, &conditions, gt_model.clone(), b, f);
    println!(
        "ground truth rms3 per group: {}",
        GROUPS
            .iter()
            .map(|(n, c)| format!("{n} {:.2e}", rms3(&gt, b, f, c.clone())))
            .collect::<Vec<_>>()
            .join("  ")
    );
    // The trajectory condition as the runtime makes it: G_traj sampled (targets masked).
    let sampled_trajectory = trained.trajectory.as_ref().map(|traj| {
        let tp = traj.config.past_frames;
        let past_pair = stack(&items, tp, 2 * TRAJ_DIM, |i| &i.pair_trajectory_past, d);
        let tc = dyad_model::TrajectoryConditions {
            past: [
                past_pair.clone().narrow(2, 0, TRAJ_DIM),
                past_pair.narrow(2, TRAJ_DIM, TRAJ_DIM),
            ],
            speech: [conditions.speech.clone(), conditions.partner_speech.clone()],
            activity: Tensor::from_data(
                TensorData::new(items.iter().map(|i| i.activity).collect::<Vec<f32>>(), [b]),
                d,
            ),
            target: Tensor::zeros([b, 2, 2], d),
            target_masked: Some(Tensor::from_data(
                TensorData::new(vec![true; 2 * b], [b, 2]),
                d,
            )),
            anchor: traj.has_anchor().then(|| {
                let pair = stack(&items, 1, 2 * TRAJ_DIM, |i| &i.pair_anchor, d);
                [
                    pair.clone().narrow(2, 0, TRAJ_DIM),
                    pair.narrow(2, TRAJ_DIM, TRAJ_DIM),
                ]
            }),
        };
        // One step from the ground truth, as for the motion model: does G_traj read x_t?
        let gt_pair = stack(&items, f, 2 * TRAJ_DIM, |i| &i.pair_trajectory_future, d);
        let gt_pair_v = values(&gt_pair);
        println!("G_traj one step from the ground truth (x/z columns of both persons, metres):");
        println!("  t  alpha_bar  mse_xz      passthrough   mse (model space, all columns)");
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for t in 0..diffusion.steps() {
            let eps = gaussian(&mut rng, [b, f, 2 * TRAJ_DIM], d);
            let tt = constant_timestep(t, b, d);
            let x_t = diffusion.q_sample(traj.to_model_space(gt_pair.clone()), tt.clone(), eps);
            let ab = f64::from(diffusion.alpha_bar()[t]);
            let ident = values(&traj.from_model_space(x_t.clone().div_scalar(ab.sqrt() as f32)));
            let out = traj.forward(x_t.clone(), tt.clone(), &tc).expect("forward");
            let x0_model = diffusion.x0_from_output(x_t, out, tt);
            // The training loss's view: MSE over all 16 columns in the model's space.
            let model_mse = (x0_model.clone() - traj.to_model_space(gt_pair.clone()))
                .square()
                .mean()
                .into_scalar::<f32>() as f64;
            let x0 = values(&traj.from_model_space(x0_model));
            let (mut ee, mut ek, mut kk) = (0.0, 0.0, 0.0);
            for (k, ((x, g), i)) in x0.iter().zip(&gt_pair_v).zip(&ident).enumerate() {
                if k % TRAJ_DIM < 2 {
                    let (err, e) = (f64::from(x - g), f64::from(i - g));
                    ee += err * err;
                    ek += err * e;
                    kk += e * e;
                }
            }
            println!(
                "  {t}  {ab:.4}     {:.3e}   {:.3}         {model_mse:.3e}",
                ee / (b * f * 4) as f64,
                ek / kk
            );
        }
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let out = diffusion
            .sample([b, f, 2 * TRAJ_DIM], &mut rng, d, |x_t, t| {
                traj.forward(x_t, t, &tc)
            })
            .expect("trajectory sample");
        let out = traj.from_model_space(out);
        let gt_tr = stack(&items, f, TRAJ_DIM, |i| &i.trajectory, d);
        // Floor speed of both persons' paths (m/s at 30 fps): mean and the standing
        // fraction (< 0.05 m/s, the battery's threshold, unsmoothed here).
        let speeds = |v: &[f32]| {
            let (mut sum, mut still, mut n) = (0.0, 0usize, 0usize);
            for bb in 0..b {
                for ff in 1..f {
                    for person in 0..2 {
                        let at = |k: usize, c: usize| {
                            f64::from(v[(bb * f + k) * 2 * TRAJ_DIM + person * TRAJ_DIM + c])
                        };
                        let speed =
                            30.0 * (at(ff, 0) - at(ff - 1, 0)).hypot(at(ff, 1) - at(ff - 1, 1));
                        sum += speed;
                        still += usize::from(speed < 0.05);
                        n += 1;
                    }
                }
            }
            (sum / n as f64, still as f64 / n as f64)
        };
        let (vs, ss) = (speeds(&values(&out)), speeds(&gt_pair_v));
        println!(
            "G_traj sample: floor speed {:.3} m/s, standing {:.3} (gt {:.3} m/s, {:.3})",
            vs.0, vs.1, ss.0, ss.1
        );
        let own = out.narrow(2, 0, TRAJ_DIM);
        let (o, g) = (values(&own), values(&gt_tr));
        let d3 = |v: &[f32]| {
            let mut s = 0.0;
            for bb in 0..b {
                for ff in 3..f {
                    for c in 0..2 {
                        let at = |k: usize| f64::from(v[(bb * f + k) * TRAJ_DIM + c]);
                        let x = at(ff) - 3.0 * at(ff - 1) + 3.0 * at(ff - 2) - at(ff - 3);
                        s += x * x;
                    }
                }
            }
            (s / (b * (f - 3) * 2) as f64).sqrt()
        };
        println!(
            "G_traj sample: path rms3 {:.2e} (gt {:.2e})",
            d3(&o),
            d3(&g)
        );
        own
    });
    let mut chains: Vec<(&str, Option<Tensor<3>>)> = vec![
        ("ddpm", None),
        ("ddim", None),
        ("ddpm+G_traj path", sampled_trajectory),
    ];
    if model.has_speech_null() {
        // Guidance over the own speech: x0 = x0(audio off) + g (x0(speech) - x0(audio off)).
        chains.extend([
            ("ddpm+speech guidance 2", None),
            ("ddpm+speech guidance 3", None),
        ]);
    }
    for (sampler, path) in chains {
        let speech_gamma: Option<f32> = sampler
            .strip_prefix("ddpm+speech guidance ")
            .map(|g| g.parse().expect("a guidance scale"));
        let off = MotionConditions {
            speech_masked: Some(Tensor::from_data(TensorData::new(vec![true; b], [b]), d)),
            ..conditions.clone()
        };
        let conditions = match path {
            Some(tr) => MotionConditions {
                trajectory: tr,
                ..conditions.clone()
            },
            None => conditions.clone(),
        };
        println!("sampling chain ({sampler}): jitter/gt of x0_hat per step, head / tail");
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut x = gaussian(&mut rng, [b, f, MOTION_DIM], d);
        for t in (0..diffusion.steps()).rev() {
            let step = constant_timestep(t, b, d);
            let mut x0_model = model
                .forward(x.clone(), step.clone(), &conditions)
                .expect("forward");
            if let Some(g) = speech_gamma {
                let silent = model.forward(x.clone(), step, &off).expect("forward");
                x0_model = silent.clone() + (x0_model - silent).mul_scalar(g);
            }
            let x0 = values(&model.from_model_space(x0_model.clone()));
            println!(
                "  t={t}: {:10.2} {:10.2}",
                jitter(&x0, b, f, head.clone()) / j_head,
                jitter(&x0, b, f, tail.clone()) / j_tail
            );
            x = if sampler.starts_with("ddpm") {
                let z = if t == 0 {
                    Tensor::zeros([b, f, MOTION_DIM], d)
                } else {
                    gaussian(&mut rng, [b, f, MOTION_DIM], d)
                };
                diffusion.p_step(x, x0_model, t, z)
            } else if t == 0 {
                x0_model
            } else {
                let (ab, prev) = (
                    f64::from(diffusion.alpha_bar()[t]),
                    f64::from(diffusion.alpha_bar()[t - 1]),
                );
                let eps = (x - x0_model.clone().mul_scalar(ab.sqrt() as f32))
                    .div_scalar((1.0 - ab).sqrt() as f32);
                x0_model.mul_scalar(prev.sqrt() as f32) + eps.mul_scalar((1.0 - prev).sqrt() as f32)
            };
        }
        let out = values(&model.from_model_space(x));
        let err: Vec<f32> = out.iter().zip(&gt).map(|(a, g)| a - g).collect();
        println!(
            "  final: {:10.2} {:10.2}  mse_rot {:.3e}",
            jitter(&out, b, f, head.clone()) / j_head,
            jitter(&out, b, f, tail.clone()) / j_tail,
            rot_dot(&err, &err) / (b * f * ROT6D.len()) as f64
        );
        println!("  final rms3/gt by group: {}", groups(&out, &gt, b, f));
        speech::gating(&out, &gt, b, f);
    }
}
