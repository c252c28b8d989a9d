//! The learning-rate schedule: linear warm-up, then cosine decay (Loshchilov & Hutter 2017,
//! "SGDR", without restarts) to a floor.
//!
//! In: the step (0-based, the step about to be taken) and [`TrainConfig`]. Out: the learning
//! rate. A pure function of the step, so a resumed run gets exactly the rates of an
//! uninterrupted one and nothing has to be saved for it.
//!
//! `lr(s) = lr_max * (s + 1) / W` for `s < W`; afterwards, with `u = (s - W) / (S - W)` and
//! floor `f = final_lr_fraction`: `lr(s) = lr_max * (f + (1 - f) * (1 + cos(pi u)) / 2)`.

use crate::config::TrainConfig;

/// The learning rate of step `step`.
pub fn lr_at(step: u64, config: &TrainConfig) -> f64 {
    let (peak, warmup, total) = (config.lr, config.warmup_steps, config.max_steps);
    if step < warmup {
        return peak * (step + 1) as f64 / warmup as f64;
    }
    let span = total.saturating_sub(warmup).max(1);
    let u = ((step - warmup) as f64 / span as f64).min(1.0);
    let floor = config.final_lr_fraction;
    peak * (floor + (1.0 - floor) * 0.5 * (1.0 + (std::f64::consts::PI * u).cos()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> TrainConfig {
        TrainConfig {
            lr: 1e-3,
            warmup_steps: 10,
            max_steps: 110,
            final_lr_fraction: 0.1,
            ..TrainConfig::default()
        }
    }

    #[test]
    fn warmup_is_linear_and_reaches_the_peak() {
        let c = config();
        assert!((lr_at(0, &c) - 1e-4).abs() < 1e-15);
        assert!((lr_at(4, &c) - 5e-4).abs() < 1e-15);
        assert!((lr_at(9, &c) - 1e-3).abs() < 1e-15);
        assert!((lr_at(10, &c) - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn cosine_halfway_and_floor_match_hand_values() {
        let c = config();
        // u = 0.5: f + (1 - f) / 2 = 0.55
        assert!((lr_at(60, &c) - 0.55e-3).abs() < 1e-15);
        assert!((lr_at(110, &c) - 1e-4).abs() < 1e-15);
        assert!((lr_at(500, &c) - 1e-4).abs() < 1e-15);
        let lrs: Vec<f64> = (10..110).map(|s| lr_at(s, &c)).collect();
        assert!(lrs.windows(2).all(|w| w[1] <= w[0]), "decay is monotone");
    }

    #[test]
    fn no_warmup_starts_at_the_peak() {
        let c = TrainConfig {
            warmup_steps: 0,
            ..config()
        };
        assert!((lr_at(0, &c) - 1e-3).abs() < 1e-15);
    }
}
