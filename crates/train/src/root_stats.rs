//! Window-level statistics for the root columns (`model.standardise_root`, issue 24).
//!
//! `dyad prepare` leaves the root joint's 6D and root x / z raw (mean 0, std 1) because their
//! values depend on the window's normalisation (each window moves its primary to the origin
//! and turns it to face +Z; `dyad_data::dataset::stats`), which prepare does not know. Under
//! standardisation the raw columns are then the only ones whose informative variation is far
//! below 1, and the probe of `docs/training.md` finds them the columns that jitter most. With
//! `model.standardise_root` the trainer measures them where the model sees them: over the
//! frames (past and future) of evenly spaced training windows of every source, normalised as
//! training normalises them, and writes their means and floored standard deviations into the
//! model's statistics, so they travel with every checkpoint like the others.

use dyad_data::dataset::stats::{FeatureStats, STD_FLOOR, motion_column_is_raw};
use dyad_data::dataset::{WindowDataset, WindowItem};
use dyad_data::layout::MOTION_DIM;

/// Windows read per source.
pub const WINDOWS_PER_SOURCE: usize = 256;

/// The raw motion columns, in order.
pub fn raw_columns() -> Vec<usize> {
    (0..MOTION_DIM)
        .filter(|&k| motion_column_is_raw(k))
        .collect()
}

/// Mean and floored population std of each raw column over every row of `rows` (frame-major
/// `[n, 395]` slices); `None` without rows.
pub fn raw_column_stats<'a>(rows: impl Iterator<Item = &'a [f32]>) -> Option<Vec<(f32, f32)>> {
    let columns = raw_columns();
    let (mut n, mut sum, mut sq) = (
        0u64,
        vec![0.0f64; columns.len()],
        vec![0.0f64; columns.len()],
    );
    for block in rows {
        for row in block.chunks_exact(MOTION_DIM) {
            n += 1;
            for (i, &k) in columns.iter().enumerate() {
                let v = f64::from(row[k]);
                sum[i] += v;
                sq[i] += v * v;
            }
        }
    }
    (n > 0).then(|| {
        (0..columns.len())
            .map(|i| {
                let mean = sum[i] / n as f64;
                let var = (sq[i] / n as f64 - mean * mean).max(0.0);
                (mean as f32, (var.sqrt() as f32).max(STD_FLOOR))
            })
            .collect()
    })
}

/// Evenly spaced windows of every dataset, at epoch 0.
pub fn sampled_windows<'a>(datasets: impl Iterator<Item = &'a WindowDataset>) -> Vec<WindowItem> {
    let mut items = Vec::new();
    for d in datasets {
        let n = d.len().min(WINDOWS_PER_SOURCE);
        items.extend((0..n).filter_map(|k| d.get_in_epoch(k * d.len() / n, 0)));
    }
    items
}

/// The motion rows of `items` the statistics are taken over: past and future of each.
pub fn window_rows(items: &[WindowItem]) -> impl Iterator<Item = &[f32]> {
    items
        .iter()
        .flat_map(|i| [i.past.as_slice(), i.future.as_slice()])
}

/// Writes the raw columns' statistics of `rows` (frame-major `[n, 395]` slices) into
/// `stats`; unchanged without rows.
pub fn standardise_root<'a>(stats: &mut FeatureStats, rows: impl Iterator<Item = &'a [f32]>) {
    if let Some(values) = raw_column_stats(rows) {
        for (&k, (mean, std)) in raw_columns().iter().zip(values) {
            stats.motion_mean[k] = mean;
            stats.motion_std[k] = std;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dyad_data::layout::ROOT;

    #[test]
    fn the_raw_columns_get_their_rows_mean_and_std_and_nothing_else_changes() {
        assert_eq!(
            raw_columns(),
            vec![0, 1, 2, 3, 4, 5, ROOT.start, ROOT.start + 2]
        );
        // Two rows: root x 1 and 3 (mean 2, std 1); column 0 constant 0.5 (std floored);
        // root y (not raw) differs but is not touched.
        let mut a = vec![0.0f32; MOTION_DIM];
        let mut b = vec![0.0f32; MOTION_DIM];
        a[ROOT.start] = 1.0;
        b[ROOT.start] = 3.0;
        a[0] = 0.5;
        b[0] = 0.5;
        a[ROOT.start + 1] = 9.0;
        let rows = [a.clone(), b.clone()].concat();
        let got = raw_column_stats(std::iter::once(rows.as_slice())).unwrap();
        assert_eq!(got[0], (0.5, STD_FLOOR));
        assert_eq!(got[6], (2.0, 1.0));
        assert!(raw_column_stats(std::iter::empty()).is_none());

        let mut stats = FeatureStats {
            version: dyad_data::dataset::stats::STATS_VERSION,
            frames: 2,
            motion_mean: vec![0.25; MOTION_DIM],
            motion_std: vec![0.5; MOTION_DIM],
            speech_mean: vec![0.0; dyad_data::layout::SPEECH_DIM],
            speech_std: vec![1.0; dyad_data::layout::SPEECH_DIM],
        };
        standardise_root(&mut stats, [a.as_slice(), b.as_slice()].into_iter());
        assert_eq!(
            (stats.motion_mean[ROOT.start], stats.motion_std[ROOT.start]),
            (2.0, 1.0)
        );
        assert_eq!(stats.motion_std[0], STD_FLOOR);
        assert_eq!(
            (
                stats.motion_mean[ROOT.start + 1],
                stats.motion_std[ROOT.start + 1]
            ),
            (0.25, 0.5)
        );
        assert_eq!(stats.motion_std[6], 0.5);
        stats.validate().unwrap();
    }
}
