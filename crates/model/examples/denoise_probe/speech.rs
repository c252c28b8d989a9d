//! The probe's speech measurements: the speech reliance table and the one-window gating
//! (module docs of `main.rs`).

use burn::tensor::{Tensor, TensorData};
use dyad_data::layout::MOTION_DIM;
use dyad_model::noise::{constant_timestep, gaussian};
use dyad_model::{Diffusion, MotionConditions, MotionDenoiser};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::values;

/// Pearson correlation of two equally long series.
fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt().max(1e-30)
}

/// Whether the sampled arms move where the ground truth's do: per window, the RMS frame-to-frame
/// change of the arm columns (raw 6D features of the shoulders, arms, forearms and hands) of `out` and of `gt`; the windows are split at the
/// ground truth's median into its *moving* and *still* halves. Printed: the mean of each half
/// for the ground truth and the sample (their ratio is the gating, about the battery's
/// speak/listen ratio for a model whose gestures follow the speech), and the correlation over
/// windows.
pub fn gating(out: &[f32], gt: &[f32], b: usize, f: usize) {
    // Shoulders, arms, forearms and the hands themselves; not the fingers.
    let rig = dyad_data::skeleton::Skeleton::mixamo();
    let arms: Vec<usize> = rig
        .names()
        .enumerate()
        .filter(|(_, n)| n.contains("Shoulder") || n.contains("Arm") || n.ends_with("Hand"))
        .flat_map(|(j, _)| 6 * j..6 * j + 6)
        .collect();
    let speed = |x: &[f32], w: usize| {
        let mut s = 0.0;
        for k in 1..f {
            for &c in &arms {
                let at = |k: usize| f64::from(x[(w * f + k) * MOTION_DIM + c]);
                s += (at(k) - at(k - 1)).powi(2);
            }
        }
        (s / ((f - 1) * arms.len()) as f64).sqrt()
    };
    let (g, o): (Vec<f64>, Vec<f64>) = (0..b).map(|w| (speed(gt, w), speed(out, w))).unzip();
    let mut sorted = g.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[b / 2];
    let half = |v: &[f64], moving: bool| {
        let sel: Vec<f64> = (0..b)
            .filter(|&w| (g[w] >= median) == moving)
            .map(|w| v[w])
            .collect();
        sel.iter().sum::<f64>() / sel.len().max(1) as f64
    };
    println!(
        "  gating: arm speed in the ground truth's moving / still windows: gt {:.4} / {:.4} ({:.2}x), sample {:.4} / {:.4} ({:.2}x); correlation over windows {:.2}",
        half(&g, true),
        half(&g, false),
        half(&g, true) / half(&g, false).max(1e-12),
        half(&o, true),
        half(&o, false),
        half(&o, true) / half(&o, false).max(1e-12),
        correlation(&g, &o)
    );
}

/// The speech-reliance table of the module docs.
pub fn speech_reliance(
    model: &MotionDenoiser,
    diffusion: &Diffusion,
    conditions: &MotionConditions,
    gt_model: Tensor<3>,
    b: usize,
    f: usize,
) {
    let d = &gt_model.device();
    let arms: Vec<usize> = dyad_model::smoothing::SlowColumns::mask(MOTION_DIM)
        .iter()
        .enumerate()
        .filter(|(_, slow)| **slow == 0.0)
        .map(|(c, _)| c)
        .collect();
    // Window k gets window k + 1's speech (own and partner's: the whole audio of another
    // moment).
    let shift = |x: &Tensor<3>| {
        Tensor::cat(
            vec![x.clone().narrow(0, 1, b - 1), x.clone().narrow(0, 0, 1)],
            0,
        )
    };
    let swapped = MotionConditions {
        speech: shift(&conditions.speech),
        partner_speech: shift(&conditions.partner_speech),
        ..conditions.clone()
    };
    let silent = model.has_speech_null().then(|| MotionConditions {
        speech_masked: Some(Tensor::from_data(TensorData::new(vec![true; b], [b]), d)),
        ..conditions.clone()
    });
    let gt = values(&gt_model);
    // How much the speech varies, and whether the arms move more where it is loud.
    let speech = values(&conditions.speech);
    let width = speech.len() / (b * f);
    let column_std = |c: usize| {
        let v: Vec<f64> = speech
            .chunks_exact(width)
            .map(|r| f64::from(r[c]))
            .collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    let stds: Vec<String> = (0..width)
        .map(|c| format!("{:.2}", column_std(c)))
        .collect();
    println!(
        "own speech: {width} columns, std over frames and windows: {}",
        stds.join(" ")
    );
    let mel_sum = |x: &[f32]| -> Vec<f64> {
        x.chunks_exact(width)
            .map(|r| {
                r[..width.min(27)]
                    .iter()
                    .map(|v| f64::from(*v))
                    .sum::<f64>()
            })
            .collect()
    };
    let loudness = mel_sum(&speech);
    println!(
        "correlation of the own and the partner's mel sums: {:.3}",
        correlation(&loudness, &mel_sum(&values(&conditions.partner_speech)))
    );
    let arm_speed: Vec<f64> = (0..b * f)
        .map(|i| {
            let (w, k) = (i / f, i % f);
            if k == 0 {
                return 0.0;
            }
            let row = |k: usize| &gt[(w * f + k) * MOTION_DIM..(w * f + k + 1) * MOTION_DIM];
            arms.iter()
                .map(|&c| f64::from(row(k)[c] - row(k - 1)[c]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    println!(
        "correlation of the mel sum with the ground truth's arm speed (model space): {:.3}",
        correlation(&loudness, &arm_speed)
    );
    let arm_mse = |x0: &[f32]| {
        let rows = x0.chunks_exact(MOTION_DIM).zip(gt.chunks_exact(MOTION_DIM));
        let sum: f64 = rows
            .map(|(x, g)| {
                arms.iter()
                    .map(|&c| f64::from(x[c] - g[c]).powi(2))
                    .sum::<f64>()
            })
            .sum();
        sum / (b * f * arms.len()) as f64
    };
    println!(
        "speech reliance: arm-column x0 MSE (model space) per step, own speech / another window's / audio off"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for t in 0..diffusion.steps() {
        let eps = gaussian(&mut rng, [b, f, MOTION_DIM], d);
        let tt = constant_timestep(t, b, d);
        let x_t = diffusion.q_sample(gt_model.clone(), tt.clone(), eps);
        let mse = |c: &MotionConditions| {
            arm_mse(&values(
                &model.forward(x_t.clone(), tt.clone(), c).expect("forward"),
            ))
        };
        let (own, other) = (mse(conditions), mse(&swapped));
        let off = silent
            .as_ref()
            .map_or("-".to_string(), |c| format!("{:.4}", mse(c)));
        println!(
            "  t={t}: {own:.4} / {other:.4} ({:+.1} %) / {off}",
            100.0 * (other / own - 1.0)
        );
    }
}
