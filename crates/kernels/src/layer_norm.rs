//! LayerNorm over rows for training, with the post-norm residual and its dropout fused in:
//! `y = LN(x + dropout(s))`, forward and backward, each one pass over the rows (issue 25).
//!
//! Burn runs LayerNorm under autodiff as its decomposition (mean, subtract, square, mean, add,
//! square root, divide, scale, shift: each op a pass over the tensor and a saved input, and
//! as many again backward), and the residual sum and the dropout before it as three more. Here
//! the forward writes `y`, the normalised rows `xhat` and one reciprocal standard deviation per
//! row (what the backward needs), and the backward gives the gradients of `x`, `s`, `gamma` and
//! `beta` from `dy` in one pass; the dropout factors come from the mask's stream
//! ([`DropoutStream`]), never stored.
//!
//! Per row of `d` values, with `z = x + m * s` (`m` the dropout factors, 1 without dropout):
//! `mean = sum z / d`, `var = sum (z - mean)^2 / d` (two passes, as Burn computes it),
//! `rstd = 1 / sqrt(var + eps)`, `xhat = (z - mean) rstd`, `y = xhat gamma + beta`. Backward
//! with `g = dy gamma`: `dz = rstd (g - mean(g) - xhat mean(g xhat))`, `dx = dz`,
//! `ds = m dz`, `dgamma = sum over rows of dy xhat`, `dbeta = sum over rows of dy`.
//!
//! Rows are cut into blocks of a fixed size, run on rayon's threads; the column sums add each
//! block's partial sums in block order, so every result is the same on any thread count.

use rayon::prelude::*;

use crate::DropoutStream;

/// Rows per block: fixed (not per thread count), so the column sums are reproducible.
const BLOCK_ROWS: usize = 32;

/// The sublayer output added before the norm, with the dropout applied to it.
#[derive(Debug, Clone, Copy)]
pub struct Residual<'a> {
    /// `[rows, d]`, the same shape as `x`.
    pub sublayer: &'a [f32],
    /// The sublayer's dropout mask (`None`: no dropout).
    pub dropout: Option<DropoutStream>,
}

fn check_rows(what: &str, len: usize, rows: usize, d: usize) {
    assert!(
        len == rows * d,
        "layer_norm: {what} has {len} values, not {rows} rows of {d}"
    );
}

/// Sum of a row in 16 lanes (vectorises), then across the lanes.
#[inline(always)]
fn lane_sum(values: impl Iterator<Item = f32>) -> f32 {
    let mut lanes = [0.0f32; crate::LANES];
    for (i, v) in values.enumerate() {
        lanes[i % crate::LANES] += v;
    }
    lanes.iter().sum()
}

/// The forward body for a block of rows, compiled per instruction set by pulp.
struct Forward<'a> {
    first_row: usize,
    x: &'a [f32],
    residual: Option<Residual<'a>>,
    gamma: &'a [f32],
    beta: &'a [f32],
    eps: f32,
    y: &'a mut [f32],
    xhat: &'a mut [f32],
    rstd: &'a mut [f32],
}

impl pulp::WithSimd for Forward<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let d = self.gamma.len();
        let mut factors = vec![1.0f32; d];
        let rows = self
            .y
            .chunks_exact_mut(d)
            .zip(self.xhat.chunks_exact_mut(d));
        for (i, ((y, z), r)) in rows.zip(self.rstd.iter_mut()).enumerate() {
            let x = &self.x[i * d..(i + 1) * d];
            // z = x + m s, kept in the xhat row until it is normalised.
            match &self.residual {
                Some(res) => {
                    let s = &res.sublayer[i * d..(i + 1) * d];
                    if let Some(stream) = &res.dropout {
                        stream.fill((self.first_row + i) * d, &mut factors);
                    }
                    for (((z, &x), &s), &m) in z.iter_mut().zip(x).zip(s).zip(&factors) {
                        *z = x + m * s;
                    }
                }
                None => z.copy_from_slice(x),
            }
            let mean = lane_sum(z.iter().copied()) / d as f32;
            let var = lane_sum(z.iter().map(|&v| (v - mean) * (v - mean))) / d as f32;
            let rstd = 1.0 / (var + self.eps).sqrt();
            *r = rstd;
            for (((y, z), &g), &b) in y
                .iter_mut()
                .zip(z.iter_mut())
                .zip(self.gamma)
                .zip(self.beta)
            {
                *z = (*z - mean) * rstd;
                *y = *z * g + b;
            }
        }
    }
}

/// The forward pass `y = LN(x + dropout(s)) gamma + beta` over the rows of `x` (`[rows, d]`,
/// `d = gamma.len()`), writing `y`, the normalised rows `xhat` (`[rows, d]`) and `rstd`
/// (`[rows]`) for [`layer_norm_backward`]. `beta` of zeros is a norm without shift.
///
/// # Panics
/// If a buffer is not `[rows, d]` (`rstd`: `[rows]`) or `beta` is not as long as `gamma`.
#[allow(clippy::too_many_arguments)]
pub fn layer_norm_forward(
    x: &[f32],
    residual: Option<Residual<'_>>,
    gamma: &[f32],
    beta: &[f32],
    eps: f32,
    y: &mut [f32],
    xhat: &mut [f32],
    rstd: &mut [f32],
) {
    let d = gamma.len();
    assert!(
        d > 0 && beta.len() == d,
        "layer_norm: gamma {d}, beta {}",
        beta.len()
    );
    let rows = rstd.len();
    check_rows("x", x.len(), rows, d);
    check_rows("y", y.len(), rows, d);
    check_rows("xhat", xhat.len(), rows, d);
    if let Some(r) = &residual {
        check_rows("the sublayer output", r.sublayer.len(), rows, d);
    }
    let block = BLOCK_ROWS * d;
    y.par_chunks_mut(block)
        .zip(xhat.par_chunks_mut(block))
        .zip(rstd.par_chunks_mut(BLOCK_ROWS))
        .enumerate()
        .for_each(|(b, ((y, xhat), rstd))| {
            let span = b * block..b * block + y.len();
            pulp::Arch::new().dispatch(Forward {
                first_row: b * BLOCK_ROWS,
                x: &x[span.clone()],
                residual: residual.map(|r| Residual {
                    sublayer: &r.sublayer[span.clone()],
                    dropout: r.dropout,
                }),
                gamma,
                beta,
                eps,
                y,
                xhat,
                rstd,
            })
        });
}

/// The gradients [`layer_norm_backward`] returns for the parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct NormGrads {
    /// `[d]`: sum over rows of `dy * xhat`.
    pub gamma: Vec<f32>,
    /// `[d]`: sum over rows of `dy`.
    pub beta: Vec<f32>,
}

/// The backward body for a block of rows, compiled per instruction set by pulp.
struct Backward<'a> {
    first_row: usize,
    dy: &'a [f32],
    xhat: &'a [f32],
    rstd: &'a [f32],
    gamma: &'a [f32],
    dropout: Option<DropoutStream>,
    dx: &'a mut [f32],
    ds: Option<&'a mut [f32]>,
}

impl pulp::WithSimd for Backward<'_> {
    type Output = NormGrads;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> NormGrads {
        let d = self.gamma.len();
        let mut sums = NormGrads {
            gamma: vec![0.0; d],
            beta: vec![0.0; d],
        };
        let mut factors = vec![1.0f32; d];
        let mut ds = self.ds;
        for (i, (dx, &rstd)) in self.dx.chunks_exact_mut(d).zip(self.rstd).enumerate() {
            let dy = &self.dy[i * d..(i + 1) * d];
            let xhat = &self.xhat[i * d..(i + 1) * d];
            let mean_g = lane_sum(dy.iter().zip(self.gamma).map(|(&a, &g)| a * g)) / d as f32;
            let mean_gx = lane_sum(
                dy.iter()
                    .zip(self.gamma)
                    .zip(xhat)
                    .map(|((&a, &g), &h)| a * g * h),
            ) / d as f32;
            for (((dx, &a), &g), &h) in dx.iter_mut().zip(dy).zip(self.gamma).zip(xhat) {
                *dx = rstd * (a * g - mean_g - h * mean_gx);
            }
            for (((sg, sb), &a), &h) in sums
                .gamma
                .iter_mut()
                .zip(sums.beta.iter_mut())
                .zip(dy)
                .zip(xhat)
            {
                *sg += a * h;
                *sb += a;
            }
            if let Some(ds) = ds.as_deref_mut() {
                let ds = &mut ds[i * d..(i + 1) * d];
                match &self.dropout {
                    Some(stream) => {
                        stream.fill((self.first_row + i) * d, &mut factors);
                        for ((s, &z), &m) in ds.iter_mut().zip(dx.iter()).zip(&factors) {
                            *s = m * z;
                        }
                    }
                    None => ds.copy_from_slice(dx),
                }
            }
        }
        sums
    }
}

/// The backward pass of [`layer_norm_forward`]: from `dy` (`[rows, d]`) and the saved `xhat`
/// and `rstd`, the gradient of `x` into `dx`, of the sublayer output into `ds` when given
/// (through the same `dropout` as the forward), and the parameters' gradients.
///
/// # Panics
/// If a buffer is not `[rows, d]` (`rstd`: `[rows]`).
#[allow(clippy::too_many_arguments)]
pub fn layer_norm_backward(
    dy: &[f32],
    xhat: &[f32],
    rstd: &[f32],
    gamma: &[f32],
    dropout: Option<DropoutStream>,
    dx: &mut [f32],
    ds: Option<&mut [f32]>,
) -> NormGrads {
    let d = gamma.len();
    assert!(d > 0, "layer_norm: empty gamma");
    let rows = rstd.len();
    check_rows("dy", dy.len(), rows, d);
    check_rows("xhat", xhat.len(), rows, d);
    check_rows("dx", dx.len(), rows, d);
    let block = BLOCK_ROWS * d;
    let blocks = rows.div_ceil(BLOCK_ROWS);
    let ds_blocks: Vec<Option<&mut [f32]>> = match ds {
        Some(ds) => {
            check_rows("ds", ds.len(), rows, d);
            ds.chunks_mut(block).map(Some).collect()
        }
        None => (0..blocks).map(|_| None).collect(),
    };
    let partials: Vec<NormGrads> = dx
        .par_chunks_mut(block)
        .zip(ds_blocks)
        .enumerate()
        .map(|(b, (dx, ds))| {
            let span = b * block..b * block + dx.len();
            pulp::Arch::new().dispatch(Backward {
                first_row: b * BLOCK_ROWS,
                dy: &dy[span.clone()],
                xhat: &xhat[span],
                rstd: &rstd[b * BLOCK_ROWS..(b * BLOCK_ROWS + dx.len() / d)],
                gamma,
                dropout,
                dx,
                ds,
            })
        })
        .collect();
    let mut total = NormGrads {
        gamma: vec![0.0; d],
        beta: vec![0.0; d],
    };
    for p in partials {
        for (t, v) in total.gamma.iter_mut().zip(p.gamma) {
            *t += v;
        }
        for (t, v) in total.beta.iter_mut().zip(p.beta) {
            *t += v;
        }
    }
    total
}

#[cfg(test)]
#[path = "layer_norm_tests.rs"]
mod tests;
