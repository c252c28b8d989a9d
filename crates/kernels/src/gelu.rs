//! The exact GELU, `x / 2 * (1 + erf(x / sqrt 2))` (PyTorch's and Burn's default, the one the
//! models are trained with), with `erf` as a rational approximation instead of libm's scalar
//! `erff`: Eigen's `generic_fast_erf_float` (odd degree-13 numerator over even degree-8
//! denominator on `[-4, 4]`, where f32 `erf` reaches +-1), branch-free and vectorisable.
//! Its error is below 5e-7 absolute (a few f32 ulp of 1, largest near |x| = 3.9), so the
//! GELU is within `2e-6 * max(1, |gelu(x)|)` of the exact one.
//!
//! For training, [`gelu_dropout_forward`] applies the feed-forward's dropout in the same pass
//! (`gelu(h) * m`, `m` the mask's factors from its stream, never stored) and
//! [`gelu_backward`] gives `dh = dout * m * gelu'(h)` with
//! `gelu'(h) = (1 + erf(h / sqrt 2)) / 2 + h exp(-h^2 / 2) / sqrt(2 pi)` (Burn's formula), on
//! the same `erf` and [`crate::exp`].

use rayon::prelude::*;

use crate::{DropoutStream, exp, for_row_blocks};

/// `erf(x)` within 5e-7 absolute (see the module docs).
#[inline(always)]
pub fn erf(x: f32) -> f32 {
    let x = x.clamp(-4.0, 4.0);
    let x2 = x * x;
    let mut p = -2.726_142_3e-10_f32;
    p = p * x2 + 2.770_681_4e-8;
    p = p * x2 - 2.101_024e-6;
    p = p * x2 - 5.692_506_4e-5;
    p = p * x2 - 7.349_906_3e-4;
    p = p * x2 - 2.954_600_1e-3;
    p = p * x2 - 1.609_603_3e-2;
    let mut q = -1.456_607_2e-5_f32;
    q = q * x2 - 2.133_740_6e-4;
    q = q * x2 - 1.682_827e-3;
    q = q * x2 - 7.373_329_2e-3;
    q = q * x2 - 1.426_474e-2;
    x * p / q
}

/// GELU of one value.
#[inline(always)]
pub fn gelu_scalar(x: f32) -> f32 {
    0.5 * x * (1.0 + erf(x * std::f32::consts::FRAC_1_SQRT_2))
}

/// The kernel body, compiled once per instruction set by [`pulp::Arch::dispatch`].
struct BiasGelu<'a> {
    /// `[rows, bias.len()]` row-major (any length when `bias` is empty).
    x: &'a mut [f32],
    bias: &'a [f32],
}

impl pulp::WithSimd for BiasGelu<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        if self.bias.is_empty() {
            for v in self.x.iter_mut() {
                *v = gelu_scalar(*v);
            }
        } else {
            for row in self.x.chunks_exact_mut(self.bias.len()) {
                for (v, b) in row.iter_mut().zip(self.bias) {
                    *v = gelu_scalar(*v + *b);
                }
            }
        }
    }
}

/// GELU in place over any buffer.
pub fn gelu(x: &mut [f32]) {
    const BLOCK: usize = 4096;
    for_row_blocks(x, BLOCK.min(x.len().max(1)), |_, block| {
        pulp::Arch::new().dispatch(BiasGelu {
            x: block,
            bias: &[],
        })
    });
}

/// `x = gelu(x + bias)` in place, `x` `[rows, bias.len()]` row-major: a linear layer's bias
/// and its activation in one pass over the matmul's output.
///
/// # Panics
/// If `x.len()` is not a multiple of `bias.len()` (or `bias` is empty).
pub fn bias_gelu_rows(x: &mut [f32], bias: &[f32]) {
    assert!(
        !bias.is_empty() && x.len().is_multiple_of(bias.len()),
        "bias_gelu_rows: {} values are not rows of {}",
        x.len(),
        bias.len()
    );
    for_row_blocks(x, bias.len(), |_, block| {
        pulp::Arch::new().dispatch(BiasGelu { x: block, bias })
    });
}

/// Elements per block of the training kernels (fixed: the dropout index of each element is
/// its index in the buffer, whatever the thread count).
const TRAIN_BLOCK: usize = 1 << 13;

/// The derivative of the exact GELU.
#[inline(always)]
fn gelu_derivative(h: f32) -> f32 {
    const INV_SQRT_2PI: f32 = 0.398_942_3;
    0.5 * (1.0 + erf(h * std::f32::consts::FRAC_1_SQRT_2)) + h * INV_SQRT_2PI * exp(-0.5 * h * h)
}

/// The training kernels' body for one block, compiled per instruction set by pulp.
struct Train<'a> {
    first: usize,
    h: &'a [f32],
    /// `Some`: backward, the output's gradient.
    dout: Option<&'a [f32]>,
    dropout: Option<DropoutStream>,
    out: &'a mut [f32],
}

impl pulp::WithSimd for Train<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let mut factors = vec![1.0f32; self.out.len()];
        if let Some(stream) = &self.dropout {
            stream.fill(self.first, &mut factors);
        }
        match self.dout {
            None => {
                for ((o, &h), &m) in self.out.iter_mut().zip(self.h).zip(&factors) {
                    *o = m * gelu_scalar(h);
                }
            }
            Some(dout) => {
                let values = self.out.iter_mut().zip(self.h).zip(dout).zip(&factors);
                for (((o, &h), &g), &m) in values {
                    *o = g * m * gelu_derivative(h);
                }
            }
        }
    }
}

fn train_blocks(h: &[f32], dout: Option<&[f32]>, dropout: Option<DropoutStream>, out: &mut [f32]) {
    out.par_chunks_mut(TRAIN_BLOCK)
        .enumerate()
        .for_each(|(b, out)| {
            let span = b * TRAIN_BLOCK..b * TRAIN_BLOCK + out.len();
            pulp::Arch::new().dispatch(Train {
                first: span.start,
                h: &h[span.clone()],
                dout: dout.map(|d| &d[span]),
                dropout,
                out,
            })
        });
}

/// `out = gelu(h) * m` with `m` the factors of `dropout`'s mask (1 without), element `i` of
/// the buffer taking the mask's element `i`.
///
/// # Panics
/// If `out` is not as long as `h`.
pub fn gelu_dropout_forward(h: &[f32], dropout: Option<DropoutStream>, out: &mut [f32]) {
    assert_eq!(h.len(), out.len(), "gelu_dropout_forward: h and out differ");
    train_blocks(h, None, dropout, out);
}

/// The gradient of [`gelu_dropout_forward`]: `dh = dout * m * gelu'(h)`.
///
/// # Panics
/// If the buffers' lengths differ.
pub fn gelu_backward(h: &[f32], dout: &[f32], dropout: Option<DropoutStream>, dh: &mut [f32]) {
    assert!(
        h.len() == dout.len() && h.len() == dh.len(),
        "gelu_backward: h {}, dout {}, dh {}",
        h.len(),
        dout.len(),
        dh.len()
    );
    train_blocks(h, Some(dout), dropout, dh);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// erf in f64 from its Maclaurin series (converges everywhere; at |x| <= 4.5 the largest
    /// term is about 1e7, so the f64 sum is good to about 1e-9); beyond 4.5 it is +-1 to
    /// 1e-10, and the series would lose its digits.
    fn erf_f64(x: f64) -> f64 {
        if x.abs() > 4.5 {
            return x.signum();
        }
        let mut term = x; // (-1)^n x^(2n+1) / n!
        let mut sum = 0.0;
        for n in 0..200 {
            sum += term / (2 * n + 1) as f64;
            term *= -x * x / (n + 1) as f64;
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    }

    #[test]
    fn erf_is_within_5e_7_of_the_series() {
        let mut worst = (0.0f64, 0.0f32);
        for i in -45_000..=45_000 {
            let x = i as f32 * 1e-4;
            let e = (erf(x) as f64 - erf_f64(x as f64)).abs();
            if e > worst.0 {
                worst = (e, x);
            }
        }
        assert!(worst.0 < 5e-7, "worst absolute error {worst:?}");
        assert_eq!(erf(10.0), erf(4.0));
        assert!((erf(4.0) - 1.0).abs() < 5e-7);
    }

    #[test]
    fn gelu_and_bias_gelu_match_the_f64_formula_on_a_large_buffer() {
        // Large enough to take the rayon path; values spread over [-8, 8].
        let d = 96;
        let x: Vec<f32> = (0..d * 700)
            .map(|i| ((i * 7919) % 16001) as f32 / 1000.0 - 8.0)
            .collect();
        let bias: Vec<f32> = (0..d).map(|j| j as f32 / 50.0 - 1.0).collect();
        let want = |v: f64| 0.5 * v * (1.0 + erf_f64(v / std::f64::consts::SQRT_2));
        let mut plain = x.clone();
        gelu(&mut plain);
        let mut biased = x.clone();
        bias_gelu_rows(&mut biased, &bias);
        for (i, &v) in x.iter().enumerate() {
            let a = want(v as f64);
            let b = want((v + bias[i % d]) as f64);
            let (ea, eb) = ((plain[i] as f64 - a).abs(), (biased[i] as f64 - b).abs());
            assert!(ea <= 2e-6 * a.abs().max(1.0), "{v}: {} vs {a}", plain[i]);
            assert!(eb <= 2e-6 * b.abs().max(1.0), "{v}: {} vs {b}", biased[i]);
        }
    }

    #[test]
    fn the_training_gelu_applies_the_mask_and_its_backward_is_the_derivative() {
        let n = 3 * TRAIN_BLOCK + 101;
        let h: Vec<f32> = (0..n)
            .map(|i| ((i * 7919) % 16001) as f32 / 1000.0 - 8.0)
            .collect();
        let dout: Vec<f32> = (0..n)
            .map(|i| ((i * 104_729) % 2001) as f32 / 1000.0 - 1.0)
            .collect();
        let stream = DropoutStream::new(3, 0.8);
        let mut mask = vec![0.0; n];
        crate::dropout_mask(3, 0.8, &mut mask);
        let gelu64 = |v: f64| 0.5 * v * (1.0 + erf_f64(v / std::f64::consts::SQRT_2));
        for dropout in [None, Some(stream)] {
            let m = |i: usize| {
                if dropout.is_some() {
                    mask[i] as f64
                } else {
                    1.0
                }
            };
            let mut out = vec![0.0; n];
            gelu_dropout_forward(&h, dropout, &mut out);
            let mut dh = vec![0.0; n];
            gelu_backward(&h, &dout, dropout, &mut dh);
            for i in 0..n {
                let v = h[i] as f64;
                let want = m(i) * gelu64(v);
                assert!(
                    (out[i] as f64 - want).abs() <= 3e-6 * want.abs().max(1.0),
                    "{i}"
                );
                // The f64 derivative, checked against a central difference where the series
                // is good to about 1e-9 (|v| < 5; steps of 1e-4: below 1e-5 of error).
                let slope = 0.5 * (1.0 + erf_f64(v / std::f64::consts::SQRT_2))
                    + v * (-0.5 * v * v).exp() / (2.0 * std::f64::consts::PI).sqrt();
                let e = 1e-4;
                let numeric = (gelu64(v + e) - gelu64(v - e)) / (2.0 * e);
                if v.abs() < 5.0 {
                    assert!((slope - numeric).abs() < 2e-5, "{v}: {slope} vs {numeric}");
                }
                let want = dout[i] as f64 * m(i) * slope;
                assert!(
                    (dh[i] as f64 - want).abs() <= 3e-6 * want.abs().max(1.0),
                    "{i}: {} vs {want}",
                    dh[i]
                );
            }
        }
    }

    #[test]
    #[should_panic(expected = "are not rows of")]
    fn bias_gelu_rejects_a_ragged_buffer() {
        bias_gelu_rows(&mut [0.0; 10], &[0.0; 3]);
    }
}
