//! Latency accounting (SPEC 6): per window the compute time, the real-time factor (compute /
//! played duration) and whether it missed its deadline (compute longer than the frames it
//! plays last), plus the look-ahead latency a live system has by construction: the denoiser
//! reads F frames of future speech (1.5 s at 45 frames and 30 fps), and the feature extractor
//! needs some audio past a frame before that frame's features are final.

use serde::Serialize;

/// One window's timing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepTiming {
    pub window: u64,
    /// First frame the window played.
    pub start_frame: usize,
    pub played_frames: usize,
    /// Wall time of the whole window (trajectory, blending, motion, decoding), seconds.
    pub compute_seconds: f64,
    /// Of which the input trajectory (the trajectory model when it is the source).
    pub trajectory_seconds: f64,
    /// Duration of the played frames, seconds.
    pub played_seconds: f64,
}

impl StepTiming {
    /// Compute time over played duration (below 1 keeps up with real time).
    pub fn real_time_factor(&self) -> f64 {
        self.compute_seconds / self.played_seconds.max(1e-12)
    }

    /// Whether the window took longer than the frames it plays.
    pub fn missed_deadline(&self) -> bool {
        self.compute_seconds > self.played_seconds
    }
}

/// A summary of a run's timings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LatencyReport {
    pub windows: usize,
    pub frames: usize,
    pub median_ms: f64,
    pub p95_ms: f64,
    pub max_ms: f64,
    /// Total compute over total played duration.
    pub real_time_factor: f64,
    pub deadline_misses: usize,
    /// Future speech the denoiser reads per window, seconds (F / fps).
    pub lookahead_seconds: f64,
    /// Audio the feature extractor needs past a frame's centre before the frame is final.
    pub feature_delay_seconds: f64,
    /// The two together: how far behind the live audio the first frame of a window can start.
    pub total_latency_seconds: f64,
    /// Backend and thread count the numbers were measured on.
    pub backend: String,
    pub threads: usize,
}

/// The `q` quantile (0..=1) of `values` (nearest rank); 0 for none.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

impl LatencyReport {
    /// Summarises `timings`.
    pub fn new(
        timings: &[StepTiming],
        lookahead_seconds: f64,
        feature_delay_seconds: f64,
        backend: &str,
    ) -> Self {
        let ms: Vec<f64> = timings.iter().map(|t| t.compute_seconds * 1e3).collect();
        let compute: f64 = timings.iter().map(|t| t.compute_seconds).sum();
        let played: f64 = timings.iter().map(|t| t.played_seconds).sum();
        LatencyReport {
            windows: timings.len(),
            frames: timings.iter().map(|t| t.played_frames).sum(),
            median_ms: quantile(&ms, 0.5),
            p95_ms: quantile(&ms, 0.95),
            max_ms: ms.iter().copied().fold(0.0, f64::max),
            real_time_factor: compute / played.max(1e-12),
            deadline_misses: timings.iter().filter(|t| t.missed_deadline()).count(),
            lookahead_seconds,
            feature_delay_seconds,
            total_latency_seconds: lookahead_seconds + feature_delay_seconds,
            backend: backend.to_string(),
            threads: rayon::current_num_threads(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(ms: f64) -> StepTiming {
        StepTiming {
            window: 0,
            start_frame: 0,
            played_frames: 15,
            compute_seconds: ms / 1e3,
            trajectory_seconds: 0.0,
            played_seconds: 0.5,
        }
    }

    #[test]
    fn the_report_counts_misses_and_quantiles() {
        let t: Vec<StepTiming> = [100.0, 200.0, 600.0, 300.0].map(timing).to_vec();
        let r = LatencyReport::new(&t, 1.5, 0.4, "flex");
        assert_eq!(r.deadline_misses, 1);
        assert_eq!(r.median_ms, 200.0);
        assert_eq!(r.p95_ms, 600.0);
        assert!((r.real_time_factor - 1.2 / 2.0).abs() < 1e-12);
        assert!((r.total_latency_seconds - 1.9).abs() < 1e-12);
        assert!(t[2].missed_deadline() && !t[0].missed_deadline());
    }
}
