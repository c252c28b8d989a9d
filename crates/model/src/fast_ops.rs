//! The inference encoder's element-wise and attention ops on [`dyad_kernels`] (issue 11).
//!
//! Burn Flex runs the exact GELU with libm's scalar `erff` and the softmax inside its fused
//! attention kernel with scalar `exp`; together about 15 % of a paper-size window's CPU time
//! before this file, plus the contiguous copies the fused kernel makes of every head-split
//! `q`, `k`, `v`. Here a tensor's `f32` buffer is taken out of Burn (`into_data`: no copy for
//! a freshly computed, unshared tensor), a vectorised kernel runs over it in place, and the
//! buffer goes back into a tensor (no copy either). The attention matmuls stay Burn's
//! (Flex's gemm, which reads strided views, so the head split and the `K^T` cost no copy); the
//! linear layers run on weights packed once ([`crate::packed`]) where the model has them.
//!
//! - [`linear_gelu`]: `gelu(x W + b)`, the matmul on all rows at once (`[batch * n, d]`), the
//!   bias add fused into the GELU pass.
//! - [`attention`]: `softmax(q k^T / sqrt(d_k), mask) v` as two batched matmuls over
//!   `[batch, heads]` around [`dyad_kernels::softmax_rows`].
//!
//! Both equal Burn's ops up to float rounding; `tests` pins that on random inputs.

use burn::nn::Linear;
use burn::tensor::{Bool, Tensor};

/// Runs `kernel` over the tensor's values (row-major) in place and returns the tensor. No copy
/// for a freshly computed, unshared contiguous tensor: its buffer moves out of Burn and back
/// (a `Vec` round trip would copy twice, to and from Burn's buffer alignment).
pub(crate) fn in_place<const D: usize>(x: Tensor<D>, kernel: impl FnOnce(&mut [f32])) -> Tensor<D> {
    let device = x.device();
    let mut data = x.into_data();
    kernel(
        data.as_mut_slice::<f32>()
            .expect("the inference encoder runs in f32"),
    );
    Tensor::from_data(data, &device)
}

/// The tensor's values (a copy).
pub(crate) fn values<const D: usize>(x: &Tensor<D>) -> Vec<f32> {
    x.to_data()
        .try_to_vec::<f32>()
        .expect("the inference encoder runs in f32")
}

/// The tensor's values, moved out (no copy for an unshared tensor whose buffer has `f32`'s
/// alignment; otherwise one copy).
fn values_of<const D: usize>(x: Tensor<D>) -> Vec<f32> {
    x.into_data()
        .try_into_vec::<f32>()
        .expect("the inference encoder runs in f32")
}

/// A condition mask `[n_q, n_k]` (true = masked) as the flat row-major slice the softmax
/// kernel reads.
pub(crate) fn mask_values(mask: &Tensor<2, Bool>) -> Vec<bool> {
    mask.to_data()
        .try_to_vec::<bool>()
        .expect("a bool tensor reads as bools")
}

/// `gelu(linear(x))` with the exact (erf) GELU.
///
/// # Shapes
/// - x: `[batch, n, d_in]`
/// - output: `[batch, n, d_out]`
pub(crate) fn linear_gelu(linear: &Linear, x: Tensor<3>) -> Tensor<3> {
    let [batch, n, d_in] = x.dims();
    let weight = linear.weight.val();
    let d_out = weight.dims()[1];
    let bias = linear.bias.as_ref().map(|b| values(&b.val()));
    let y = in_place(
        x.reshape([batch * n, d_in]).matmul(weight),
        |y| match &bias {
            Some(bias) => dyad_kernels::bias_gelu_rows(y, bias),
            None => dyad_kernels::gelu(y),
        },
    );
    y.reshape([batch, n, d_out])
}

/// Scaled dot-product attention, scale `1 / sqrt(d_k)` (Burn's `MultiHeadAttention`'s);
/// `mask` from [`mask_values`] (`[n_q, n_k]`, true = masked, the same for every sample and
/// head). Inputs may be strided views (the head split of a projection).
///
/// # Shapes
/// - query: `[batch, heads, n_q, d_k]`; keys, values: `[batch, heads, n_k, d_k]`
/// - output: `[batch, heads, n_q, d_k]`
pub(crate) fn attention(
    query: Tensor<4>,
    keys: Tensor<4>,
    values: Tensor<4>,
    mask: Option<&[bool]>,
) -> Tensor<4> {
    let d_k = query.dims()[3];
    let n_k = keys.dims()[2];
    let scale = 1.0 / (d_k as f32).sqrt();
    let weights = in_place(query.matmul(keys.swap_dims(2, 3)), |s| {
        dyad_kernels::softmax_rows(s, n_k, scale, mask)
    });
    weights.matmul(values)
}

/// [`attention`] over the keys/values `[cached | own]` without concatenating them: the scores
/// against each part are joined row by row (`n_q x (n_c + n_k)` values, a few percent of the
/// keys' and values' size), one softmax runs over the joined rows, and the weighted sum is
/// the sum of the two parts' products. The cached path's per-step attention: the cached
/// condition keys/values are read in place, never copied.
///
/// # Shapes
/// - query: `[batch, heads, n_q, d_k]`
/// - cached_keys, cached_values: `[batch, heads, n_c, d_k]`; keys, values: `[batch, heads, n_k, d_k]`
/// - output: `[batch, heads, n_q, d_k]`
pub(crate) fn attention_with_cache(
    query: Tensor<4>,
    (cached_keys, cached_values): (&Tensor<4>, &Tensor<4>),
    keys: Tensor<4>,
    values: Tensor<4>,
) -> Tensor<4> {
    let [batch, heads, n_q, d_k] = query.dims();
    let (n_c, n_k) = (cached_keys.dims()[2], keys.dims()[2]);
    let cached_scores = query.clone().matmul(cached_keys.clone().swap_dims(2, 3));
    let own_scores = values_of(query.matmul(keys.swap_dims(2, 3)));
    let n = n_c + n_k;
    // The joined rows go into a buffer Burn allocated (its alignment: no copy on the way back).
    let joined = Tensor::<4>::empty([batch, heads, n_q, n], &cached_scores.device());
    let cached_scores = values_of(cached_scores);
    let weights = in_place(joined, |w| {
        let parts = cached_scores
            .chunks_exact(n_c)
            .zip(own_scores.chunks_exact(n_k));
        for (row, (c, s)) in w.chunks_exact_mut(n).zip(parts) {
            row[..n_c].copy_from_slice(c);
            row[n_c..].copy_from_slice(s);
        }
        dyad_kernels::softmax_rows(w, n, 1.0 / (d_k as f32).sqrt(), None);
    });
    weights
        .clone()
        .narrow(3, 0, n_c)
        .matmul(cached_values.clone())
        + weights.narrow(3, n_c, n_k).matmul(values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise;
    use burn::nn::LinearConfig;
    use burn::tensor::activation::{gelu, softmax};
    use burn::tensor::{Device, TensorData};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn max_diff(a: Tensor<4>, b: Tensor<4>) -> (f32, f32) {
        let a: Vec<f32> = a.into_data().try_to_vec().unwrap();
        let b: Vec<f32> = b.into_data().try_to_vec().unwrap();
        let scale = a.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let diff = a
            .iter()
            .zip(&b)
            .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
        (diff, scale)
    }

    #[test]
    fn linear_gelu_equals_burns_linear_then_gelu() {
        let device = Device::flex();
        device.seed(7);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Inputs scaled by 3: pre-activations cover the whole curved part of the GELU.
        let x = noise::gaussian(&mut rng, [3, 37, 24], &device) * 3.0;
        for bias in [true, false] {
            let linear = LinearConfig::new(24, 40).with_bias(bias).init(&device);
            let want = gelu(linear.forward(x.clone())).unsqueeze_dim::<4>(0);
            let got = linear_gelu(&linear, x.clone()).unsqueeze_dim::<4>(0);
            let (diff, scale) = max_diff(want, got);
            assert!(
                diff <= 2e-6 * scale.max(1.0),
                "bias {bias}: {diff} of {scale}"
            );
        }
    }

    #[test]
    fn attention_equals_burns_softmax_chain_with_and_without_a_mask() {
        let device = Device::flex();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (b, h, nq, nk, dk) = (2, 3, 9, 13, 8);
        // A head-split view, as the encoder passes it: [b, n, h * dk] -> [b, h, n, dk].
        let split = |x: Tensor<3>, n: usize| x.reshape([b, n, h, dk]).swap_dims(1, 2);
        let q = split(
            noise::gaussian(&mut rng, [b, nq, h * dk], &device) * 2.0,
            nq,
        );
        let k = split(
            noise::gaussian(&mut rng, [b, nk, h * dk], &device) * 2.0,
            nk,
        );
        let v = split(noise::gaussian(&mut rng, [b, nk, h * dk], &device), nk);
        let mask: Vec<bool> = (0..nq * nk).map(|i| (i % nk) % 4 == 1).collect();
        let mask_tensor =
            Tensor::<2, Bool>::from_data(TensorData::new(mask.clone(), [nq, nk]), &device);
        assert_eq!(mask_values(&mask_tensor), mask);
        for masked in [false, true] {
            // Burn's MultiHeadAttention chain: scores, scale, mask fill, softmax, weighted sum.
            let mut scores = q.clone().matmul(k.clone().swap_dims(2, 3)) / (dk as f32).sqrt();
            if masked {
                let m = mask_tensor
                    .clone()
                    .unsqueeze_dims::<4>(&[0, 1])
                    .expand([b, h, nq, nk]);
                scores = scores.mask_fill(m, f32::NEG_INFINITY);
            }
            let want = softmax(scores, 3).matmul(v.clone());
            let got = attention(q.clone(), k.clone(), v.clone(), masked.then_some(&mask[..]));
            let (diff, scale) = max_diff(want, got);
            assert!(diff <= 1e-6 * scale, "masked {masked}: {diff} of {scale}");
        }
        // Split keys: the first 5 as the cache, the other 8 as the step's own.
        let part = |x: &Tensor<4>, start, len| x.clone().narrow(2, start, len);
        let (kc, vc) = (part(&k, 0, 5), part(&v, 0, 5));
        let got = attention_with_cache(q.clone(), (&kc, &vc), part(&k, 5, 8), part(&v, 5, 8));
        let (diff, scale) = max_diff(attention(q, k, v, None), got);
        assert!(diff <= 1e-6 * scale, "with cache: {diff} of {scale}");
    }
}
