use super::*;
use crate::dropout_mask;

/// Deterministic values spread over about [-3, 3].
fn values(n: usize, salt: usize) -> Vec<f32> {
    (0..n)
        .map(|i| (((i + salt) * 7919) % 6007) as f32 / 1000.0 - 3.0)
        .collect()
}

/// `LN(z) gamma + beta` of one row in f64.
fn norm_f64(z: &[f64], gamma: &[f32], beta: &[f32], eps: f64) -> Vec<f64> {
    let d = z.len() as f64;
    let mean = z.iter().sum::<f64>() / d;
    let var = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / d;
    z.iter()
        .zip(gamma.iter().zip(beta))
        .map(|(v, (&g, &b))| (v - mean) / (var + eps).sqrt() * g as f64 + b as f64)
        .collect()
}

#[test]
fn the_forward_matches_f64_with_and_without_the_residual_dropout() {
    // 70 rows (two full blocks and a part) of 24.
    let (rows, d, eps) = (70, 24, 1e-5f32);
    let x = values(rows * d, 0);
    let s = values(rows * d, 99);
    let gamma = values(d, 5);
    let beta = values(d, 17);
    let stream = DropoutStream::new(42, 0.8);
    let mut mask = vec![0.0; rows * d];
    dropout_mask(42, 0.8, &mut mask);
    for case in 0..3 {
        let residual = match case {
            0 => None,
            1 => Some(Residual {
                sublayer: &s,
                dropout: None,
            }),
            _ => Some(Residual {
                sublayer: &s,
                dropout: Some(stream),
            }),
        };
        let (mut y, mut xhat, mut rstd) =
            (vec![0.0; rows * d], vec![0.0; rows * d], vec![0.0; rows]);
        layer_norm_forward(
            &x, residual, &gamma, &beta, eps, &mut y, &mut xhat, &mut rstd,
        );
        for r in 0..rows {
            let z: Vec<f64> = (r * d..(r + 1) * d)
                .map(|i| match case {
                    0 => x[i] as f64,
                    1 => x[i] as f64 + s[i] as f64,
                    _ => x[i] as f64 + mask[i] as f64 * s[i] as f64,
                })
                .collect();
            let want = norm_f64(&z, &gamma, &beta, eps as f64);
            let plain = norm_f64(&z, &vec![1.0; d], &vec![0.0; d], eps as f64);
            for j in 0..d {
                let i = r * d + j;
                assert!((y[i] as f64 - want[j]).abs() < 2e-5, "case {case} y[{i}]");
                assert!(
                    (xhat[i] as f64 - plain[j]).abs() < 2e-5,
                    "case {case} xhat[{i}]"
                );
            }
        }
    }
}

#[test]
fn the_backward_is_the_gradient_of_the_forward() {
    // Central differences of L = sum(w * y) in f64 against the kernel's gradients.
    let (rows, d, eps) = (37, 16, 1e-5f32);
    let x = values(rows * d, 3);
    let s = values(rows * d, 11);
    let gamma = values(d, 23);
    let beta = values(d, 31);
    let w = values(rows * d, 47);
    let stream = DropoutStream::new(7, 0.75);
    let mut mask = vec![0.0; rows * d];
    dropout_mask(7, 0.75, &mut mask);
    let loss = |x: &[f64], s: &[f64], gamma: &[f32], beta: &[f32]| -> f64 {
        (0..rows)
            .map(|r| {
                let z: Vec<f64> = (r * d..(r + 1) * d)
                    .map(|i| x[i] + mask[i] as f64 * s[i])
                    .collect();
                norm_f64(&z, gamma, beta, eps as f64)
                    .iter()
                    .zip(&w[r * d..(r + 1) * d])
                    .map(|(y, &w)| y * w as f64)
                    .sum::<f64>()
            })
            .sum()
    };
    let (mut y, mut xhat, mut rstd) = (vec![0.0; rows * d], vec![0.0; rows * d], vec![0.0; rows]);
    let residual = Residual {
        sublayer: &s,
        dropout: Some(stream),
    };
    layer_norm_forward(
        &x,
        Some(residual),
        &gamma,
        &beta,
        eps,
        &mut y,
        &mut xhat,
        &mut rstd,
    );
    let (mut dx, mut ds) = (vec![0.0; rows * d], vec![0.0; rows * d]);
    let grads = layer_norm_backward(
        &w,
        &xhat,
        &rstd,
        &gamma,
        Some(stream),
        &mut dx,
        Some(&mut ds),
    );
    let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
    let s64: Vec<f64> = s.iter().map(|&v| v as f64).collect();
    let h = 1e-5;
    for i in (0..rows * d).step_by(13) {
        let (mut up, mut down) = (x64.clone(), x64.clone());
        up[i] += h;
        down[i] -= h;
        let num = (loss(&up, &s64, &gamma, &beta) - loss(&down, &s64, &gamma, &beta)) / (2.0 * h);
        assert!(
            (dx[i] as f64 - num).abs() < 1e-3 * num.abs().max(1.0),
            "dx[{i}] {} vs {num}",
            dx[i]
        );
        let (mut up, mut down) = (s64.clone(), s64.clone());
        up[i] += h;
        down[i] -= h;
        let num = (loss(&x64, &up, &gamma, &beta) - loss(&x64, &down, &gamma, &beta)) / (2.0 * h);
        assert!(
            (ds[i] as f64 - num).abs() < 1e-3 * num.abs().max(1.0),
            "ds[{i}] {} vs {num}",
            ds[i]
        );
    }
    for j in 0..d {
        // gamma and beta enter linearly: the sums are exact formulas.
        let want_g: f64 = (0..rows)
            .map(|r| w[r * d + j] as f64 * xhat[r * d + j] as f64)
            .sum();
        let want_b: f64 = (0..rows).map(|r| w[r * d + j] as f64).sum();
        assert!((grads.gamma[j] as f64 - want_g).abs() < 1e-4 * want_g.abs().max(1.0));
        assert!((grads.beta[j] as f64 - want_b).abs() < 1e-4 * want_b.abs().max(1.0));
    }
    // Without ds the same dx; without dropout ds equals dx.
    let mut dx2 = vec![0.0; rows * d];
    layer_norm_backward(&w, &xhat, &rstd, &gamma, Some(stream), &mut dx2, None);
    assert_eq!(dx, dx2);
    let mut ds2 = vec![0.0; rows * d];
    layer_norm_backward(&w, &xhat, &rstd, &gamma, None, &mut dx2, Some(&mut ds2));
    assert_eq!(ds2, dx);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (rows, d) = (300, 40);
    let x = values(rows * d, 1);
    let gamma = values(d, 2);
    let beta = values(d, 3);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (mut y, mut xhat, mut rstd) =
                (vec![0.0; rows * d], vec![0.0; rows * d], vec![0.0; rows]);
            layer_norm_forward(&x, None, &gamma, &beta, 1e-5, &mut y, &mut xhat, &mut rstd);
            let mut dx = vec![0.0; rows * d];
            let g = layer_norm_backward(&y, &xhat, &rstd, &gamma, None, &mut dx, None);
            (y, dx, g)
        })
    };
    assert_eq!(run(1), run(3));
}

#[test]
#[should_panic(expected = "not 3 rows of 4")]
fn a_ragged_input_is_refused() {
    let mut out = vec![0.0; 12];
    let mut xhat = vec![0.0; 12];
    let mut rstd = vec![0.0; 3];
    layer_norm_forward(
        &[0.0; 11], None, &[1.0; 4], &[0.0; 4], 1e-5, &mut out, &mut xhat, &mut rstd,
    );
}
