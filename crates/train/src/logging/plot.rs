//! The loss-curve PNG (`loss.png` in the run folder), redrawn by the trainer after each
//! validation.
//!
//! In: [`Series`] of `(step, loss)` points, with a name and a colour each, and a title. Out: a
//! 900x500 RGB PNG, written atomically (temporary file in the same folder, then rename): white
//! background, step on x (linear), loss on y (log10), grid lines at the ticks, tick labels
//! such as `2000`, `20k`, `0.3`, `1e-2`, axis names, a legend and the title, all in the
//! built-in bitmap font of [`super::font`]. Points that a log axis cannot show (zero,
//! negative, NaN, infinite) are left out; with nothing left the plot says "no data".
//!
//! It is fast enough to redraw often: each series is decimated to its minimum and maximum per
//! pixel column ([`super::series`]), so 10k or 1M points draw as at most about 1.5k; lines are
//! 2 px Bresenham lines.

use std::path::Path;

use super::axis::draw_axes;
use super::canvas::{Canvas, Rect};
use super::font::{CAP_HEIGHT, text_width};
use super::series::{Series, decimate, loggable};
use super::{LogError, write_atomic};

/// Width of the PNG in pixels.
pub const WIDTH: usize = 900;
/// Height of the PNG in pixels.
pub const HEIGHT: usize = 500;
/// Draws `series` under `title` and writes the PNG to `path` atomically.
pub fn plot_losses(path: &Path, series: &[Series], title: &str) -> Result<(), LogError> {
    let png = render(series, title)
        .encode_png()
        .map_err(|source| LogError::Png {
            path: path.to_path_buf(),
            source,
        })?;
    write_atomic(path, &png, false)
}

/// The plot area (inclusive pixel bounds): the frame of the axes.
pub(crate) const PLOT: Rect = Rect {
    left: 100,
    top: 50,
    right: WIDTH as i32 - 24,
    bottom: HEIGHT as i32 - 60,
};
/// What an empty plot says.
pub(crate) const NO_DATA: &str = "no data";
const NO_DATA_SCALE: usize = 3;
pub(crate) const TEXT: [u8; 3] = [30, 30, 30];
const MUTED: [u8; 3] = [110, 110, 110];
const WHITE: [u8; 3] = [255, 255, 255];

/// Top left corner of `text` at `scale` centred in `rect` (on its cap height).
pub(crate) fn centered_text(rect: Rect, text: &str, scale: usize) -> (i32, i32) {
    let x = (rect.left + rect.right + 1 - text_width(text, scale) as i32) / 2;
    let y = (rect.top + rect.bottom + 1 - (CAP_HEIGHT * scale) as i32) / 2;
    (x, y)
}

/// Renders the whole plot.
pub(crate) fn render(series: &[Series], title: &str) -> Canvas {
    let mut canvas = Canvas::new(WIDTH, HEIGHT, WHITE);
    draw_title(&mut canvas, title);
    let axis_name = "loss (log scale)";
    canvas.text_up(
        14,
        (PLOT.top + PLOT.bottom - text_width(axis_name, 2) as i32) / 2,
        axis_name,
        2,
        TEXT,
    );
    let step_name_x = (PLOT.left + PLOT.right - text_width("step", 2) as i32) / 2;
    canvas.text(step_name_x, PLOT.bottom + 34, "step", 2, TEXT);

    let cleaned: Vec<Vec<(u64, f64)>> = series.iter().map(|s| loggable(&s.points)).collect();
    let all = || cleaned.iter().flatten();
    if let (Some(x_lo), Some(x_hi)) = (all().map(|p| p.0).min(), all().map(|p| p.0).max()) {
        let (mut y_lo, mut y_hi) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
        if y_hi - y_lo < 0.3 {
            let middle = (y_lo + y_hi) / 2.0;
            (y_lo, y_hi) = (middle - 0.15, middle + 0.15);
        } else {
            let pad = 0.05 * (y_hi - y_lo);
            (y_lo, y_hi) = (y_lo - pad, y_hi + pad);
        }
        let (x_lo, x_hi) = if x_lo == x_hi {
            (x_lo as f64 - 1.0, x_hi as f64 + 1.0)
        } else {
            (x_lo as f64, x_hi as f64)
        };
        let map = Mapping {
            x_lo,
            x_hi,
            y_lo,
            y_hi,
        };
        draw_axes(&mut canvas, &map);
        for (series, points) in series.iter().zip(&cleaned) {
            draw_series(&mut canvas, &map, points, series.color);
        }
    } else {
        let (x, y) = centered_text(PLOT, NO_DATA, NO_DATA_SCALE);
        canvas.text(x, y, NO_DATA, NO_DATA_SCALE, MUTED);
    }
    canvas.frame(PLOT, TEXT);
    draw_legend(&mut canvas, series);
    canvas
}

/// Data to pixel coordinates (y in log10 units).
pub(crate) struct Mapping {
    pub(crate) x_lo: f64,
    pub(crate) x_hi: f64,
    pub(crate) y_lo: f64,
    pub(crate) y_hi: f64,
}

impl Mapping {
    pub(crate) fn x(&self, step: f64) -> f64 {
        PLOT.left as f64
            + 1.0
            + (step - self.x_lo) / (self.x_hi - self.x_lo) * f64::from(PLOT.right - PLOT.left - 2)
    }
    pub(crate) fn y(&self, log_value: f64) -> f64 {
        PLOT.bottom as f64
            - (log_value - self.y_lo) / (self.y_hi - self.y_lo) * f64::from(PLOT.bottom - PLOT.top)
    }
}

fn draw_series(canvas: &mut Canvas, map: &Mapping, points: &[(u64, f64)], color: [u8; 3]) {
    let pixels: Vec<(f64, f64)> = points
        .iter()
        .map(|&(s, v)| (map.x(s as f64), map.y(v)))
        .collect();
    let line = decimate(&pixels);
    let inside = Rect {
        left: PLOT.left + 1,
        top: PLOT.top + 1,
        right: PLOT.right - 1,
        bottom: PLOT.bottom - 1,
    };
    if let [(x, y)] = line[..] {
        let (x, y) = (x.round() as i32, y.round() as i32);
        canvas.fill(
            Rect {
                left: x - 3,
                top: y - 3,
                right: x + 3,
                bottom: y + 3,
            },
            inside,
            color,
        );
    }
    for pair in line.windows(2) {
        let [a, b] = [pair[0], pair[1]].map(|(x, y)| (x.round() as i32, y.round() as i32));
        canvas.line(a, b, inside, color);
    }
}

fn draw_title(canvas: &mut Canvas, title: &str) {
    let room = WIDTH - 40;
    let scale = if text_width(title, 3) <= room { 3 } else { 2 };
    let fits = room / (6 * scale);
    let fitting: String = if title.chars().count() <= fits {
        title.to_string()
    } else {
        title.chars().take(fits - 3).chain("...".chars()).collect()
    };
    let x = (WIDTH - text_width(&fitting, scale)) / 2;
    canvas.text(x as i32, 14, &fitting, scale, TEXT);
}

fn draw_legend(canvas: &mut Canvas, series: &[Series]) {
    if series.is_empty() {
        return;
    }
    let row = 22;
    let room = ((PLOT.bottom - PLOT.top - 28) / row) as usize;
    let shown = if series.len() > room {
        room - 1
    } else {
        series.len()
    };
    let mut names: Vec<String> = series[..shown]
        .iter()
        .map(|s| s.name.chars().take(32).collect())
        .collect();
    if shown < series.len() {
        names.push(format!("+{} more", series.len() - shown));
    }
    let widest = names.iter().map(|n| text_width(n, 2)).max().unwrap_or(0) as i32;
    let width = 10 + 28 + 8 + widest + 12;
    let right = PLOT.right - 10;
    let top = PLOT.top + 10;
    let area = Rect {
        left: right - width,
        top,
        right,
        bottom: top + 8 + row * names.len() as i32,
    };
    canvas.fill(area, area, WHITE);
    canvas.frame(area, [180, 180, 180]);
    for (i, name) in names.iter().enumerate() {
        let y = top + 8 + row * i as i32;
        let mid = y + CAP_HEIGHT as i32;
        if let Some(series) = series[..shown].get(i) {
            canvas.fill(
                Rect {
                    left: area.left + 10,
                    top: mid - 1,
                    right: area.left + 38,
                    bottom: mid,
                },
                area,
                series.color,
            );
        }
        canvas.text(area.left + 46, y, name, 2, TEXT);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logging::font::text_pixels;
    use crate::logging::series::PALETTE;

    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut rgb).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        (info.width, info.height, rgb)
    }

    /// Rows of the middle column of the plot where `color` is.
    fn rows_of(rgb: &[u8], color: [u8; 3]) -> Vec<usize> {
        let x = (PLOT.left + PLOT.right) as usize / 2;
        (0..HEIGHT)
            .filter(|y| rgb[(y * WIDTH + x) * 3..][..3] == color)
            .collect()
    }

    fn constant(name: &str, color: [u8; 3], value: f64) -> Series {
        Series {
            name: name.into(),
            color,
            points: (0..=1000).map(|s| (s, value)).collect(),
        }
    }

    #[test]
    fn writes_a_png_with_every_series_on_a_log_axis() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("loss.png");
        let series = [
            constant("a", PALETTE[0], 1.0),
            constant("b", PALETTE[1], 0.1),
            constant("c", PALETTE[2], 0.01),
        ];
        plot_losses(&path, &series, "three decades").unwrap();
        let (width, height, rgb) = decode(&path);
        assert_eq!((width as usize, height as usize), (WIDTH, HEIGHT));
        assert_eq!(rgb[..3], WHITE, "white background");
        let rows: Vec<f64> = series
            .iter()
            .map(|s| {
                let rows = rows_of(&rgb, s.color);
                assert_eq!(
                    rows.len(),
                    2,
                    "{} is a 2 px line in the middle column: {rows:?}",
                    s.name
                );
                (rows[0] + rows[1]) as f64 / 2.0
            })
            .collect();
        assert!(
            rows[0] < rows[1] && rows[1] < rows[2],
            "larger losses are higher up: {rows:?}"
        );
        assert!(
            ((rows[1] - rows[0]) - (rows[2] - rows[1])).abs() <= 1.0,
            "equal decades, equal spacing: {rows:?}"
        );
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary file is left"
        );
    }

    #[test]
    fn empty_or_unloggable_data_still_makes_a_png_that_says_no_data() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("loss.png");
        let nan = Series {
            name: "nan".into(),
            color: PALETTE[3],
            points: vec![(1, f64::NAN), (2, 0.0), (3, -1.0)],
        };
        for series in [vec![], vec![nan]] {
            plot_losses(&path, &series, "nothing yet").unwrap();
            let (width, height, rgb) = decode(&path);
            assert_eq!((width as usize, height as usize), (WIDTH, HEIGHT));
            let (x0, y0) = centered_text(PLOT, NO_DATA, NO_DATA_SCALE);
            let mut pixels = 0;
            text_pixels(NO_DATA, NO_DATA_SCALE, |dx, dy| {
                let (x, y) = (x0 as usize + dx, y0 as usize + dy);
                assert_eq!(
                    rgb[(y * WIDTH + x) * 3..][..3],
                    MUTED,
                    "'no data' pixel ({x}, {y})"
                );
                pixels += 1;
            });
            assert!(pixels > 100);
            assert!(
                rows_of(&rgb, PALETTE[3]).is_empty(),
                "nothing drawn for unloggable points"
            );
        }
    }
}
