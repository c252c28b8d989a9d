//! Inference time (Inf.Time): the record of a timing, not the timing itself (the runtime
//! measures; this type states what was measured and on what).

use serde::{Deserialize, Serialize};

/// Wall time of generating two-person motion, normalised to 100 frames.
///
/// **Inf.Time** (paper sec. 4): mean wall time to generate 100 frames of two-person motion,
/// with the backend and device named. Unit: ms per 100 two-person frames. Direction: lower is
/// better.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InferenceTime {
    /// Mean milliseconds per 100 generated two-person frames.
    pub ms_per_100_frames: f64,
    /// Burn backend (`flex`, `wgpu`, `cuda`, ...).
    pub backend: String,
    /// The device in words (e.g. `2 CPU cores`, `NVIDIA H100`).
    pub device: String,
    /// Two-person frames timed in total.
    pub frames: usize,
    /// Total wall time of those frames, ms.
    pub total_ms: f64,
}

impl InferenceTime {
    /// From a measurement: `frames` two-person frames took `total_ms` milliseconds.
    /// `None` when no frame was timed.
    pub fn from_measurement(
        frames: usize,
        total_ms: f64,
        backend: impl Into<String>,
        device: impl Into<String>,
    ) -> Option<InferenceTime> {
        (frames > 0 && total_ms.is_finite() && total_ms >= 0.0).then(|| InferenceTime {
            ms_per_100_frames: total_ms * 100.0 / frames as f64,
            backend: backend.into(),
            device: device.into(),
            frames,
            total_ms,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalises_to_100_frames() {
        let t = InferenceTime::from_measurement(450, 18.0, "flex", "2 CPU cores").unwrap();
        assert!((t.ms_per_100_frames - 4.0).abs() < 1e-12);
        assert!(InferenceTime::from_measurement(0, 1.0, "flex", "cpu").is_none());
    }
}
