//! The axes of the loss plot: where the ticks go and how their labels read.
//!
//! In: the data range (steps on x, log10 of the loss on y). Out: the tick positions and their
//! labels, which `plot.rs` hands to plotters as the axes' key points (plotters' own log-axis
//! ticks vanish on ranges narrower than a decade). The y axis is log10 with ticks at decades
//! (wide ranges), at 1-2-5 (one to 2.5 decades) or at 1..9 (narrow ranges), labelled `1e-2`,
//! `0.3`, `20`; the x axis is linear with 1-2-5 spacing, labelled `1500`, `20k`, `1.5M`.

/// Ticks of a log10 axis over `[lo, hi]` (log10 units): labelled `(position, label)` and
/// unlabelled minor positions. Decades only for wide ranges, then 1-2-5, then 1..9.
pub(crate) fn log_ticks(lo: f64, hi: f64) -> (Vec<(f64, String)>, Vec<f64>) {
    let span = hi - lo;
    let (major, minor): (&[u32], &[u32]) = match span {
        s if s > 2.5 => (
            &[1],
            if s <= 6.0 {
                &[2, 3, 4, 5, 6, 7, 8, 9]
            } else {
                &[]
            },
        ),
        s if s > 1.0 => (&[1, 2, 5], &[3, 4, 6, 7, 8, 9]),
        _ => (&[1, 2, 3, 4, 5, 6, 7, 8, 9], &[]),
    };
    let decade_stride = (span / 8.0).ceil().max(1.0) as i32;
    let (mut labelled, mut unlabelled) = (Vec::new(), Vec::new());
    for decade in (lo.floor() as i32)..=(hi.ceil() as i32) {
        for &m in major.iter().chain(minor) {
            let position = f64::from(decade) + f64::from(m).log10();
            if position < lo || position > hi {
                continue;
            }
            if major.contains(&m) && decade.rem_euclid(decade_stride) == 0 {
                labelled.push((position, format_loss(m, decade)));
            } else {
                unlabelled.push(position);
            }
        }
    }
    (labelled, unlabelled)
}

/// `m * 10^decade` as a tick label: plain decimals from 0.1 to 9000 (`0.3`, `20`), otherwise
/// `me<exponent>` (`1e-2`, `5e4`).
pub(crate) fn format_loss(m: u32, decade: i32) -> String {
    match decade {
        -1 => format!("0.{m}"),
        0..=3 => (u64::from(m) * 10u64.pow(decade as u32)).to_string(),
        _ => format!("{m}e{decade}"),
    }
}

/// Ticks of the linear step axis at a 1-2-5 spacing (at least 1), about seven of them.
pub(crate) fn step_ticks(lo: f64, hi: f64) -> (Vec<f64>, f64) {
    let raw = (hi - lo) / 7.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let spacing = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude)
        .max(1.0);
    let first = (lo / spacing).ceil() as i64;
    let last = (hi / spacing).floor() as i64;
    (
        (first..=last).map(|i| i as f64 * spacing).collect(),
        spacing,
    )
}

/// A step tick label: `1500`, or with `thousands` `20k`, `2.5k`, `1.2M`.
pub(crate) fn format_step(step: f64, thousands: bool) -> String {
    let (value, suffix) = match step.abs() {
        _ if !thousands || step == 0.0 => return format!("{step:.0}"),
        a if a >= 1e6 => (step / 1e6, "M"),
        _ => (step / 1e3, "k"),
    };
    let text = format!("{value:.1}");
    format!("{}{suffix}", text.strip_suffix(".0").unwrap_or(&text))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_read_like_a_plotting_library() {
        let labels = |lo: f64, hi: f64| {
            log_ticks(lo, hi)
                .0
                .into_iter()
                .map(|t| t.1)
                .collect::<Vec<_>>()
        };
        assert_eq!(labels(-3.2, 0.4), ["1e-3", "1e-2", "0.1", "1"]);
        assert_eq!(labels(-1.1, 0.0), ["0.1", "0.2", "0.5", "1"]);
        assert_eq!(labels(-0.55, -0.2), ["0.3", "0.4", "0.5", "0.6"]);
        assert_eq!(labels(3.5, 5.2), ["5000", "1e4", "2e4", "5e4", "1e5"]);
        assert_eq!(labels(-20.0, 0.0).len(), 7, "every third decade of twenty");
        assert_eq!(
            step_ticks(0.0, 1000.0).0,
            [0.0, 200.0, 400.0, 600.0, 800.0, 1000.0]
        );
        assert_eq!(
            step_ticks(5.0, 7.0).0,
            [5.0, 6.0, 7.0],
            "no fractional steps"
        );
        assert_eq!(format_step(20_000.0, true), "20k");
        assert_eq!(format_step(0.0, true), "0");
        assert_eq!(format_step(2_500.0, true), "2.5k");
        assert_eq!(format_step(1_500_000.0, true), "1.5M");
        assert_eq!(format_step(1_500.0, false), "1500");
    }
}
