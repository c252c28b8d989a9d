//! The encoder's cached inference path ([`super`]), for a backbone with cacheable conditions
//! (SPEC 4.1 "Option").
//!
//! With the condition mask on, condition tokens attend only to condition tokens, so their
//! states in every encoder layer are the same for all diffusion steps of a window. This file
//! computes them once ([`Backbone::cache_conditions`]: the condition tokens alone through the
//! layers, keeping each layer's keys and values) and then, per step, runs only the step token
//! and the `x_t` tokens ([`Backbone::forward_cached`]): in every layer their queries attend to
//! `[cached condition keys | own keys]` (scored against each part in place, one softmax over
//! the joined rows: the cache is never copied), and the condition rows are never recomputed. The
//! result equals the masked full-sequence [`Backbone::forward`] up to float rounding (the keys
//! are summed in another order); `tests` below pins that.
//!
//! The layer is the encoder's one definition ([`super`]), on the pieces every path shares:
//! the projections and attention of [`super::attention`] (here [`attend_with_cache`] for the
//! step rows) and the second half of [`layer`], on dyad's attention and GELU kernels
//! ([`crate::fast_ops`]) and, on Flex with AMX, the packed-weight bf16x3 matmuls
//! ([`crate::packed`]; also the readout), as on the full inference path
//! ([`super::inference`]). No mask is needed here: the split into condition rows and step rows
//! is the mask. On GPU backends the same layers run on Burn's kernels
//! ([`Kernels::for_device`]): the cached keys and values are joined with the step rows'
//! (`Tensor::cat`, one copy per layer and step) for Burn's attention, and nothing is split per
//! thread or read back to the host.
//!
//! Work per step at the paper size: 46 of 201 rows through every projection and feed-forward,
//! and a 46 x 201 instead of a 201 x 201 attention — about a quarter of a full step.

use burn::tensor::{Device, Int, Tensor};

use super::Kernels;
use super::attention::{attend, attend_with_cache, project, split_heads};
use super::layer::{self, FeedForward};
use crate::backbone::{Backbone, TransformerConfig};
use crate::batch_split::{cat_batch, split_batch};

/// Per-layer keys and values of a window's condition tokens, for [`Backbone::forward_cached`].
#[derive(Debug, Clone)]
pub struct ConditionCache {
    /// Per encoder layer: keys and values `[batch, heads, n_conditions, d_k]`.
    layers: Vec<(Tensor<4>, Tensor<4>)>,
    /// Samples the cache was built for.
    batch: usize,
}

impl ConditionCache {
    /// Samples the cache was built for.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// Condition tokens per sample.
    pub fn tokens(&self) -> usize {
        self.layers.first().map_or(0, |(k, _)| k.dims()[2])
    }

    /// The caches of consecutive batch chunks as one (their keys and values joined along the
    /// batch; no copy for a single part).
    pub(crate) fn join(mut parts: Vec<ConditionCache>) -> ConditionCache {
        if parts.len() == 1 {
            return parts.remove(0);
        }
        let batch = parts.iter().map(|p| p.batch).sum();
        let n_layers = parts.first().map_or(0, |p| p.layers.len());
        let layers = (0..n_layers)
            .map(|i| {
                let (keys, values) = parts.iter().map(|p| p.layers[i].clone()).unzip();
                (cat_batch(keys), cat_batch(values))
            })
            .collect();
        ConditionCache { layers, batch }
    }
}

impl TransformerConfig {
    /// Multiply-add FLOPs (2 per MAC) of one sample's window of `steps` steps on the cached
    /// path: the condition cache once (all layers but the last in full, the last only its
    /// keys and values), then per step the step token and `frames` rows through every layer
    /// against `n_conditions + 1 + frames` keys, the step MLP and the readout. Counted like
    /// [`TransformerConfig::flops_per_sample`] (input projections not included).
    pub fn cached_window_flops_per_sample(
        &self,
        n_conditions: usize,
        frames: usize,
        d_out: usize,
        steps: usize,
    ) -> f64 {
        let (d, ff, layers) = (self.d_model as f64, self.d_ff as f64, self.n_layers as f64);
        let rows =
            |r: f64, keys: f64| 2.0 * 4.0 * r * d * d + 4.0 * r * keys * d + 4.0 * r * d * ff;
        let c = n_conditions as f64;
        let cache = (layers - 1.0) * rows(c, c) + 2.0 * 2.0 * c * d * d;
        let r = 1.0 + frames as f64;
        let step =
            layers * rows(r, c + r) + 2.0 * 2.0 * d * d + 2.0 * frames as f64 * d * d_out as f64;
        cache + steps as f64 * step
    }
}

impl Backbone {
    /// Runs the condition tokens alone through the encoder (they attend only to each other)
    /// and keeps every layer's keys and values. The last layer's attention and feed-forward
    /// are skipped: nothing reads the condition rows' outputs.
    ///
    /// # Shapes
    /// - conditions: each `[batch, n_i, d_model]` (positions added), in sequence order
    pub fn cache_conditions(&self, conditions: Vec<Tensor<3>>) -> ConditionCache {
        let kernels = Kernels::for_device(&conditions[0].device());
        self.cache_conditions_with(conditions, kernels)
    }

    /// [`Backbone::cache_conditions`] on a chosen implementation of the attention core and the
    /// activation (Burn's is what GPU backends run; the test below runs it on Flex).
    ///
    /// # Shapes
    /// - conditions: each `[batch, n_i, d_model]` (positions added), in sequence order
    pub fn cache_conditions_with(
        &self,
        conditions: Vec<Tensor<3>>,
        kernels: Kernels,
    ) -> ConditionCache {
        assert!(
            !self.encoder.norm_first,
            "the backbone builds a post-norm encoder (Backbone::new)"
        );
        let tokens = self.dropout.forward(Tensor::cat(conditions, 1));
        let batch = tokens.dims()[0];
        let n_layers = self.encoder.layers.len();
        let packed = self.packed_for(&tokens.device(), kernels);
        // One chunk of the batch per thread, each serially on its own core (crate::batch_split).
        let chunks = split_batch(&tokens.device(), batch, |start, len| {
            let mut x = tokens.clone().narrow(0, start, len);
            let mut layers = Vec::with_capacity(n_layers);
            for (i, layer) in self.encoder.layers.iter().enumerate() {
                let p = packed.as_ref().map(|p| &p.layers[i]);
                let heads = layer.mha.n_heads;
                if i + 1 < n_layers {
                    let (query, keys, values) = project(&layer.mha, &x, p);
                    let attention = attend(
                        &layer.mha,
                        query,
                        keys.clone(),
                        values.clone(),
                        None,
                        kernels,
                        p,
                    );
                    let ff = FeedForward::inference(&layer.pwff, kernels, p);
                    x = layer::finish(layer, x, attention, ff);
                    layers.push((keys, values));
                } else {
                    // The last layer: only the keys and values are read.
                    let (keys, values) = match p {
                        Some(p) => {
                            let mut kv = p.kv.forward_parts::<2>(x.clone(), false);
                            let values = kv.pop().expect("two parts");
                            (kv.pop().expect("two parts"), values)
                        }
                        None => (
                            layer.mha.key.forward(x.clone()),
                            layer.mha.value.forward(x.clone()),
                        ),
                    };
                    layers.push((split_heads(keys, heads), split_heads(values, heads)));
                }
            }
            layers
        });
        let parts = chunks.into_iter().map(|layers| ConditionCache {
            batch: layers.first().map_or(0, |(k, _)| k.dims()[0]),
            layers,
        });
        ConditionCache::join(parts.collect())
    }

    /// [`Backbone::cache_conditions`] of a batch whose condition tokens `tokens(start, len)`
    /// makes chunk by chunk: each chunk's tokenization and cache on its own core
    /// ([`crate::batch_split`]), the caches joined (the predictors' window set-up).
    pub(crate) fn cache_in_chunks<E: Send>(
        &self,
        device: &Device,
        batch: usize,
        tokens: impl Fn(usize, usize) -> Result<Vec<Tensor<3>>, E> + Sync,
    ) -> Result<ConditionCache, E> {
        let parts = split_batch(device, batch, |start, len| {
            Ok(self.cache_conditions(tokens(start, len)?))
        });
        Ok(ConditionCache::join(
            parts.into_iter().collect::<Result<_, _>>()?,
        ))
    }

    /// Predicts x0 from `x_t` and the step against a [`ConditionCache`]; equals
    /// [`Backbone::forward`] with the condition mask on and the cached conditions.
    ///
    /// The caller checks that `x_t` and `t` have the cache's batch.
    ///
    /// # Shapes
    /// - x_t: `[batch, frames, d_x]`
    /// - t: `[batch]`
    /// - output: `[batch, frames, d_x]`
    pub fn forward_cached(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        cache: &ConditionCache,
        x_start: usize,
    ) -> Tensor<3> {
        let kernels = Kernels::for_device(&x_t.device());
        self.forward_cached_with(x_t, t, cache, x_start, kernels)
    }

    /// [`Backbone::forward_cached`] on a chosen implementation of the attention core and the
    /// activation (the benchmark compares both in one process).
    ///
    /// # Shapes
    /// - x_t: `[batch, frames, d_x]`
    /// - t: `[batch]`
    /// - output: `[batch, frames, d_x]`
    pub fn forward_cached_with(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        cache: &ConditionCache,
        x_start: usize,
        kernels: Kernels,
    ) -> Tensor<3> {
        let [batch, frames, _] = x_t.dims();
        let noisy = self.noisy.forward(x_t) + self.positions(x_start, frames);
        let tokens = self
            .dropout
            .forward(Tensor::cat(vec![self.timestep.forward(t), noisy], 1));
        let packed = self.packed_for(&tokens.device(), kernels);
        // One chunk of the batch per thread, each serially on its own core (crate::batch_split).
        let chunks = split_batch(&tokens.device(), batch, |start, len| {
            let mut x = tokens.clone().narrow(0, start, len);
            for (i, (layer, (cached_keys, cached_values))) in
                self.encoder.layers.iter().zip(&cache.layers).enumerate()
            {
                let p = packed.as_ref().map(|p| &p.layers[i]);
                let chunk = |cached: &Tensor<4>| cached.clone().narrow(0, start, len);
                let (cached_keys, cached_values) = (chunk(cached_keys), chunk(cached_values));
                let (query, keys, values) = project(&layer.mha, &x, p);
                let attention = match kernels {
                    Kernels::Dyad => attend_with_cache(
                        &layer.mha,
                        query,
                        (&cached_keys, &cached_values),
                        keys,
                        values,
                        p,
                    ),
                    Kernels::Burn => {
                        let keys = Tensor::cat(vec![cached_keys, keys], 2);
                        let values = Tensor::cat(vec![cached_values, values], 2);
                        attend(&layer.mha, query, keys, values, None, kernels, None)
                    }
                };
                let ff = FeedForward::inference(&layer.pwff, kernels, p);
                x = layer::finish(layer, x, attention, ff);
            }
            let rows = x.narrow(1, 1, frames);
            match &packed {
                Some(p) => p.readout.forward(rows, false),
                None => self.output.forward(rows),
            }
        });
        cat_batch(chunks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::condition_mask;
    use crate::noise;
    use burn::tensor::Device;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn max_abs(x: &[f32]) -> f32 {
        x.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    #[test]
    fn the_cached_window_is_about_a_third_of_the_full_one_at_paper_size() {
        // Issue 11: about 39 of 120 GFLOP per two-person window (batch 4, 8 steps).
        let c = TransformerConfig::default();
        let full = 4.0 * 8.0 * c.flops_per_sample(201, 45, 395);
        let cached = 4.0 * c.cached_window_flops_per_sample(155, 45, 395, 8);
        assert!((35e9..40e9).contains(&cached), "{cached}");
        assert!(cached < full / 3.0, "{cached} vs {full}");
    }

    #[test]
    fn cached_forward_equals_the_masked_full_forward() {
        let device = Device::flex();
        device.seed(5);
        let config = TransformerConfig {
            d_model: 32,
            n_heads: 4,
            n_layers: 3,
            d_ff: 48,
            dropout: 0.2,
        };
        let backbone = Backbone::new(&config, 7, 20, &device);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let conditions = vec![
            noise::gaussian(&mut rng, [3, 5, 32], &device),
            noise::gaussian(&mut rng, [3, 1, 32], &device),
            noise::gaussian(&mut rng, [3, 6, 32], &device),
        ];
        let x_t = noise::gaussian(&mut rng, [3, 6, 7], &device);
        let t = noise::timesteps(&mut rng, 3, 8, &device);
        // The reference: Burn's own encoder with the mask, read out like Backbone::forward.
        let tokens = backbone.tokens(x_t.clone(), t.clone(), conditions.clone(), 5, None);
        let mask = condition_mask(12, 6, &device);
        let encoded = backbone.encode_burn(tokens, Some(mask));
        let full: Vec<f32> = backbone
            .output
            .forward(encoded.narrow(1, 13, 6))
            .into_data()
            .try_to_vec()
            .unwrap();
        assert_eq!(Kernels::for_device(&device), Kernels::Dyad);
        let cache = backbone.cache_conditions(conditions.clone());
        assert_eq!((cache.batch(), cache.tokens()), (3, 12));
        let cached: Vec<f32> = backbone
            .forward_cached(x_t.clone(), t.clone(), &cache, 5)
            .into_data()
            .try_to_vec()
            .unwrap();
        let diff = full.iter().zip(&cached).map(|(a, b)| (a - b).abs());
        let diff = diff.fold(0.0f32, f32::max);
        // The reference is Burn's f32 encoder; the cached path runs on the packed bf16x3
        // matmuls where the CPU has AMX (measured 1.0e-5 of max |x0| here): issue 11's bound.
        let bound = match crate::matmul_precision() {
            crate::MatmulPrecision::F32 => 1e-5,
            crate::MatmulPrecision::Bf16x3 => 1e-4,
        };
        assert!(
            diff <= bound * max_abs(&full),
            "{diff} vs {}",
            max_abs(&full)
        );
        // The GPU backends' form of the cached path (Burn's kernels, the cache joined with the
        // step rows, f32 matmuls throughout) on the same weights.
        let cache = backbone.cache_conditions_with(conditions.clone(), Kernels::Burn);
        let burn: Vec<f32> = backbone
            .forward_cached_with(x_t.clone(), t.clone(), &cache, 5, Kernels::Burn)
            .into_data()
            .try_to_vec()
            .unwrap();
        let diff = full.iter().zip(&burn).map(|(a, b)| (a - b).abs());
        let diff = diff.fold(0.0f32, f32::max);
        assert!(diff <= 1e-5 * max_abs(&full), "Burn's kernels: {diff}");
        // Without the mask the full forward is a different function (the test can fail).
        let unmasked: Vec<f32> = backbone
            .forward(x_t, t, conditions, 5, false, None)
            .into_data()
            .try_to_vec()
            .unwrap();
        let diff = unmasked.iter().zip(&cached).map(|(a, b)| (a - b).abs());
        assert!(diff.fold(0.0f32, f32::max) > 1e-3 * max_abs(&full));
    }
}
