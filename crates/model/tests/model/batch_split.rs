//! Batch-split inference (issue 11, `dyad_model`'s `batch_split`): on Flex without autodiff
//! the batch is cut into one chunk per rayon thread, each chunk's encoder run serially on its
//! own core. The split must not change the function: the same model and inputs give the same
//! x0 in a one-thread pool (never split) and in pools of 2-4 threads (chunks of 1-3 samples),
//! on the full and on the cached path, for the motion denoiser and the trajectory model. A
//! chunk out of order or a wrong cut would swap or corrupt samples and fail here.

use burn::tensor::Device;
use dyad_model::{
    DiffusionConfig, InferencePath, MotionDenoiserConfig, TrajectoryModelConfig, TransformerConfig,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::ThreadPoolBuilder;

use crate::{bools, max_abs_diff, random_conditions, trajectory_window_conditions, values};

fn transformer() -> TransformerConfig {
    TransformerConfig {
        d_model: 32,
        n_heads: 4,
        n_layers: 2,
        d_ff: 64,
        dropout: 0.2,
    }
}

/// Runs `f` in a rayon pool of `threads` threads.
fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

fn assert_close(whole: &[f32], split: &[f32], what: &str) {
    let scale = whole.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let diff = max_abs_diff(whole, split);
    assert!(scale > 0.0, "{what}: all zero");
    assert!(diff <= 1e-5 * scale, "{what}: {diff} of {scale}");
}

#[test]
fn a_split_batch_gives_the_whole_batchs_motion_on_both_paths() {
    let device = Device::flex();
    for cacheable in [false, true] {
        device.seed(21);
        let config = MotionDenoiserConfig {
            transformer: transformer(),
            token_vocab: 16,
            cacheable_conditions: cacheable,
            ..Default::default()
        };
        let model = config.init(&device).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // Three persons, one with its partner masked: the guided batch has 6 samples.
        let mut c = random_conditions(&mut rng, &config, 3, &device);
        c.partner_masked = Some(bools(&[false, true, false], &device));
        let diffusion = DiffusionConfig::default().init().unwrap();
        let window = || {
            let mut predictor = model.predictor(&c, 2.5).unwrap();
            let path = predictor.path();
            let x0 = diffusion
                .sample(
                    [3, 45, 395],
                    &mut ChaCha8Rng::seed_from_u64(6),
                    &device,
                    |x_t, t| predictor.predict(x_t, t),
                )
                .unwrap();
            (path, values(x0))
        };
        let (path, whole) = on_threads(1, window);
        let want = if cacheable {
            InferencePath::Cached
        } else {
            InferencePath::Full
        };
        assert_eq!(path, want);
        for threads in [2, 4] {
            let (_, split) = on_threads(threads, window);
            assert_close(&whole, &split, &format!("{want:?}, {threads} threads"));
        }
    }
}

#[test]
fn a_split_batch_gives_the_whole_batchs_trajectories_on_both_paths() {
    let device = Device::flex();
    for cacheable in [false, true] {
        device.seed(22);
        let config = TrajectoryModelConfig {
            transformer: transformer(),
            token_vocab: 16,
            cacheable_conditions: cacheable,
            ..Default::default()
        };
        let model = config.init(&device).unwrap();
        let c = trajectory_window_conditions(
            &mut ChaCha8Rng::seed_from_u64(9),
            &[2.0, 5.0, 8.0],
            &[false, true, true, false, false, false],
            &device,
        );
        let diffusion = DiffusionConfig::default().init().unwrap();
        let window = || {
            let mut predictor = model.predictor(&c).unwrap();
            let x0 = diffusion
                .sample(
                    [3, 45, 16],
                    &mut ChaCha8Rng::seed_from_u64(10),
                    &device,
                    |x_t, t| predictor.predict(x_t, t),
                )
                .unwrap();
            values(x0)
        };
        let whole = on_threads(1, window);
        for threads in [2, 3] {
            let split = on_threads(threads, window);
            assert_close(
                &whole,
                &split,
                &format!("cacheable {cacheable}, {threads} threads"),
            );
        }
    }
}
