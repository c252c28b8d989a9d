//! The data side of the loss plot: [`Series`] (named, coloured `(step, value)` points), how
//! they are built from the JSONL log, and how they are thinned before drawing.
//!
//! In: points in any order, possibly with values a log axis cannot show. Out: for drawing,
//! `(step, log10 value)` sorted by step (`loggable`), then pixel points decimated to the
//! minimum and maximum of each pixel column in the order they occur (`decimate`), which
//! keeps every spike visible while bounding the work by the plot's width.

use serde_json::Value;

/// Distinct line colours for series (matplotlib's "tab10" without its grey and olive).
pub const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];

/// One curve of the plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Line colour (RGB).
    pub color: [u8; 3],
    /// `(step, value)` points, in any order.
    pub points: Vec<(u64, f64)>,
}

impl Series {
    /// The series of `key` in the JSONL records (see [`super::read_jsonl`]) whose `kind` is
    /// `kind`, e.g. `("train", "loss")`; `null` values are left out.
    pub fn from_records(
        name: &str,
        color: [u8; 3],
        records: &[Value],
        kind: &str,
        key: &str,
    ) -> Self {
        let points = records
            .iter()
            .filter(|record| record["kind"].as_str() == Some(kind))
            .filter_map(|record| Some((record["step"].as_u64()?, record[key].as_f64()?)))
            .collect();
        Self {
            name: name.to_string(),
            color,
            points,
        }
    }
}

/// The points a log axis can show, as `(step, log10(value))`, sorted by step.
pub(crate) fn loggable(points: &[(u64, f64)]) -> Vec<(u64, f64)> {
    let mut kept: Vec<(u64, f64)> = points
        .iter()
        .filter(|(_, v)| v.is_finite() && *v > 0.0)
        .map(|&(s, v)| (s, v.log10()))
        .collect();
    kept.sort_by_key(|p| p.0); // stable: equal steps keep their order
    kept
}

/// Pixel points of a series, decimated to at most two per pixel column: the minimum and the
/// maximum of the column, in the order they occur (the first point when they coincide).
pub(crate) fn decimate(pixels: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < pixels.len() {
        let column = pixels[start].0.round();
        let end = start
            + pixels[start..]
                .iter()
                .take_while(|p| p.0.round() == column)
                .count();
        let group = &pixels[start..end];
        let (mut low, mut high) = (0, 0);
        for (i, p) in group.iter().enumerate() {
            if p.1 < group[low].1 {
                low = i;
            }
            if p.1 > group[high].1 {
                high = i;
            }
        }
        out.push(group[low.min(high)]);
        if low != high {
            out.push(group[low.max(high)]);
        }
        start = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes_and_bounds_the_point_count() {
        let pixels: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (100.0 + i as f64 * 0.078, ((i * 7919) % 1000) as f64))
            .collect();
        let kept = decimate(&pixels);
        assert!(kept.len() <= 2 * 781, "{} points", kept.len());
        for column in 100..=880 {
            let group: Vec<f64> = pixels
                .iter()
                .filter(|p| p.0.round() == column as f64)
                .map(|p| p.1)
                .collect();
            let kept_group: Vec<f64> = kept
                .iter()
                .filter(|p| p.0.round() == column as f64)
                .map(|p| p.1)
                .collect();
            if let (Some(min), Some(max)) = (
                group.iter().copied().reduce(f64::min),
                group.iter().copied().reduce(f64::max),
            ) {
                assert!(
                    kept_group.contains(&min) && kept_group.contains(&max),
                    "column {column}"
                );
            }
        }
        assert!(kept.windows(2).all(|w| w[0].0 <= w[1].0), "order is kept");
    }

    #[test]
    fn series_come_from_jsonl_records() {
        let records: Vec<Value> = [
            r#"{"step":1,"kind":"train","loss":0.5}"#,
            r#"{"step":2,"kind":"valid","loss":0.7}"#,
            r#"{"step":3,"kind":"train","loss":null}"#,
            r#"{"step":4,"kind":"train","lr":0.1}"#,
            r#"{"step":5,"kind":"train","loss":0.25}"#,
        ]
        .iter()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
        let train = Series::from_records("train", PALETTE[0], &records, "train", "loss");
        assert_eq!(train.points, [(1, 0.5), (5, 0.25)]);
    }
}
