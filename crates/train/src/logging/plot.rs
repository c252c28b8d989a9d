//! The loss-curve plot (`loss.png` in the run folder), drawn with plotters and redrawn by the
//! trainer after each validation.
//!
//! In: [`Series`] of `(step, loss)` points, with a name and a colour each, and a title. Out: a
//! 900x500 RGB PNG, written atomically without fsync ([`plot_losses`]), or the same drawing as
//! SVG text ([`render_svg`]): white background, step on x (linear), loss on y (log10), grid
//! lines at the ticks of [`super::axis`] (labels such as `2000`, `20k`, `0.3`, `1e-2`), axis
//! names, a legend with one entry per series and the title. Text is set in DejaVu Sans (an
//! ASCII subset embedded in the binary, `assets/LICENSE-DejaVu.txt`), so no system font is
//! needed. Points that a log axis cannot show (zero, negative, NaN, infinite) are left out;
//! with nothing left the plot says "no data".
//!
//! It is fast enough to redraw often: each series is decimated to its minimum and maximum per
//! pixel column ([`super::series`]), so 10k or 1M points draw as at most about 1.5k.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};

use super::axis::{format_step, log_ticks, step_ticks};
use super::series::{PALETTE, Series, decimate, loggable};
use super::{JSONL_FILE, LogError, PLOT_FILE, read_jsonl, write_atomic};

/// Width of the plot in pixels.
pub const WIDTH: u32 = 900;
/// Height of the plot in pixels.
pub const HEIGHT: u32 = 500;
/// What an empty plot says.
pub const NO_DATA: &str = "no data";
/// The y axis' name.
pub const Y_NAME: &str = "loss (log scale)";
/// The x axis' name.
pub const X_NAME: &str = "step";

/// Width of the plot area in pixels, about (for decimation only).
const PLOT_WIDTH: f64 = 780.0;
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans-ascii.ttf");
const TEXT: RGBColor = RGBColor(30, 30, 30);
const MUTED: RGBColor = RGBColor(110, 110, 110);
const GRID: RGBColor = RGBColor(222, 222, 222);
const MINOR_GRID: RGBColor = RGBColor(240, 240, 240);

/// The curves of a run's plot: legend entry, record kind and value name in `log.jsonl`.
const RUN_CURVES: [(&str, &str, &str); 4] = [
    ("train: motion", "train", "motion/loss"),
    ("valid: motion (EMA)", "valid", "motion/total"),
    ("train: trajectory", "train", "trajectory/loss"),
    ("valid: trajectory (EMA)", "valid", "trajectory/total"),
];

/// Redraws `<run_dir>/loss.png` from `<run_dir>/log.jsonl`: the training loss and the EMA
/// validation total of each trained model (a model the run does not train has no curve).
pub fn plot_run(run_dir: &Path, experiment: &str) -> Result<(), LogError> {
    let records = read_jsonl(&run_dir.join(JSONL_FILE))?;
    let series: Vec<Series> = RUN_CURVES
        .iter()
        .zip(PALETTE)
        .map(|(&(name, kind, key), color)| Series::from_records(name, color, &records, kind, key))
        .filter(|s| !s.points.is_empty())
        .collect();
    let title = format!("{experiment}: training and validation loss");
    plot_losses(&run_dir.join(PLOT_FILE), &series, &title)
}

/// Draws `series` under `title` and writes the PNG to `path` atomically.
pub fn plot_losses(path: &Path, series: &[Series], title: &str) -> Result<(), LogError> {
    let mut rgb = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
        draw(&root, series, title)
            .and_then(|()| root.present())
            .map_err(|e| plot_error(path, e))?;
    }
    let png = encode_png(&rgb).map_err(|source| LogError::Png {
        path: path.to_path_buf(),
        source,
    })?;
    write_atomic(path, &png, false)
}

/// The plot of [`plot_losses`] as an SVG document (the same drawing code, vector output).
pub fn render_svg(series: &[Series], title: &str) -> Result<String, LogError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        draw(&root, series, title)
            .and_then(|()| root.present())
            .map_err(|e| plot_error(Path::new("<svg>"), e))?;
    }
    Ok(svg)
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn plot_error<E>(path: &Path, source: DrawingAreaErrorKind<E>) -> LogError
where
    E: std::error::Error + Send + Sync + 'static,
{
    LogError::Plot {
        path: path.to_path_buf(),
        source: Box::new(source),
    }
}

/// The embedded font, registered with plotters once per process as its sans-serif face.
fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let registered = register_font("sans-serif", FontStyle::Normal, FONT);
        assert!(
            registered.is_ok(),
            "the embedded DejaVu Sans subset is a valid TrueType font"
        );
    });
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[Series],
    title: &str,
) -> DrawResult<DB> {
    register_fonts();
    root.fill(&WHITE)?;
    let cleaned: Vec<Vec<(u64, f64)>> = series.iter().map(|s| loggable(&s.points)).collect();
    let all = || cleaned.iter().flatten();
    let (Some(x_lo), Some(x_hi)) = (all().map(|p| p.0).min(), all().map(|p| p.0).max()) else {
        root.titled(&fit(title, 70), ("sans-serif", 26).into_font().color(&TEXT))?
            .draw_text(
                NO_DATA,
                &("sans-serif", 40)
                    .into_font()
                    .color(&MUTED)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
                (WIDTH as i32 / 2, HEIGHT as i32 / 2 - 30),
            )?;
        return Ok(());
    };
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

    let (labelled, minor) = log_ticks(y_lo, y_hi);
    let y_labels: Vec<(f64, String)> = labelled
        .iter()
        .map(|(p, label)| (10f64.powf(*p), label.clone()))
        .collect();
    let (x_ticks, spacing) = step_ticks(x_lo, x_hi);
    let thousands = x_ticks.last().is_some_and(|t| t.abs() >= 10_000.0) && spacing >= 1000.0;
    let y_axis = (10f64.powf(y_lo)..10f64.powf(y_hi))
        .log_scale()
        .with_key_points(y_labels.iter().map(|t| t.0).collect())
        .with_light_points(minor.iter().map(|p| 10f64.powf(*p)));
    // plotters' own linear ticks are 1-2-5 spaced like `step_ticks`; no more labels than steps.
    let x_labels = x_ticks.len().max(2);

    let mut chart = ChartBuilder::on(root)
        .caption(fit(title, 70), ("sans-serif", 26).into_font().color(&TEXT))
        .margin(16)
        .margin_right(28)
        .x_label_area_size(50)
        .y_label_area_size(76)
        .build_cartesian_2d(x_lo..x_hi, y_axis)?;
    let y_label = |v: &f64| {
        y_labels
            .iter()
            .find(|(tick, _)| ((tick / v).ln()).abs() < 1e-9)
            .map_or_else(String::new, |t| t.1.clone())
    };
    let x_label = |v: &f64| format_step(*v, thousands);
    chart
        .configure_mesh()
        .bold_line_style(GRID)
        .light_line_style(MINOR_GRID)
        // No minor grid between the step ticks (the y axis has its own minor ticks).
        .x_max_light_lines(1)
        .axis_style(TEXT)
        .label_style(("sans-serif", 16).into_font().color(&TEXT))
        .axis_desc_style(("sans-serif", 18).into_font().color(&TEXT))
        .x_desc(X_NAME)
        .y_desc(Y_NAME)
        .x_labels(x_labels)
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .draw()?;

    for (s, points) in series.iter().zip(&cleaned) {
        let color = RGBColor(s.color[0], s.color[1], s.color[2]);
        let line = thin(points, x_lo, x_hi);
        if let [only] = line[..] {
            chart.draw_series(std::iter::once(Circle::new(only, 4, color.filled())))?;
        }
        chart
            .draw_series(LineSeries::new(line, color.stroke_width(2)))?
            .label(fit(&s.name, 32))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 28, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .margin(12)
        .legend_area_size(36)
        .background_style(WHITE)
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", 16).into_font().color(&TEXT))
        .draw()?;
    Ok(())
}

/// `(step, log10 loss)` points decimated per pixel column, as `(step, loss)` for plotters.
fn thin(points: &[(u64, f64)], x_lo: f64, x_hi: f64) -> Vec<(f64, f64)> {
    let scale = PLOT_WIDTH / (x_hi - x_lo);
    let columns: Vec<(f64, f64)> = points
        .iter()
        .map(|&(s, v)| ((s as f64 - x_lo) * scale, v))
        .collect();
    decimate(&columns)
        .into_iter()
        .map(|(x, v)| (x_lo + x / scale, 10f64.powf(v)))
        .collect()
}

/// `text` cut to `chars` characters, ending in an ellipsis when cut.
fn fit(text: &str, chars: usize) -> String {
    if text.chars().count() <= chars {
        text.to_string()
    } else {
        text.chars().take(chars - 1).chain(['…']).collect()
    }
}

fn encode_png(rgb: &[u8]) -> Result<Vec<u8>, png::EncodingError> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, WIDTH, HEIGHT);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logging::series::PALETTE;

    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut rgb).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        (info.width, info.height, rgb)
    }

    /// Rows of the middle column of the image where `color` is.
    fn rows_of(rgb: &[u8], color: [u8; 3]) -> Vec<usize> {
        let x = WIDTH as usize / 2;
        (0..HEIGHT as usize)
            .filter(|y| rgb[(y * WIDTH as usize + x) * 3..][..3] == color)
            .collect()
    }

    fn constant(name: &str, color: [u8; 3], value: f64) -> Series {
        Series {
            name: name.into(),
            color,
            points: (0..=1000).map(|s| (s, value)).collect(),
        }
    }

    /// The texts of an SVG document's `<text>` elements.
    fn svg_texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                Some(
                    t.split_once('>')?
                        .1
                        .split_once("</text>")?
                        .0
                        .trim()
                        .to_owned(),
                )
            })
            .collect()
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
        assert_eq!((width, height), (WIDTH, HEIGHT));
        assert_eq!(rgb[..3], [255, 255, 255], "white background");
        let rows: Vec<f64> = series
            .iter()
            .map(|s| {
                let rows = rows_of(&rgb, s.color);
                assert!(
                    (2..=3).contains(&rows.len()),
                    "{} is a 2 px line in the middle column: {rows:?}",
                    s.name
                );
                rows.iter().sum::<usize>() as f64 / rows.len() as f64
            })
            .collect();
        assert!(
            rows[0] < rows[1] && rows[1] < rows[2],
            "larger losses are higher up: {rows:?}"
        );
        assert!(
            ((rows[1] - rows[0]) - (rows[2] - rows[1])).abs() <= 1.5,
            "equal decades, equal spacing: {rows:?}"
        );
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary file is left"
        );
    }

    #[test]
    fn the_plot_has_a_legend_entry_per_term_and_numeric_ticks_on_both_axes() {
        let series = [
            constant("train: motion", PALETTE[0], 2.0),
            constant("valid: motion (EMA)", PALETTE[1], 0.05),
        ];
        let svg = render_svg(&series, "tiny: training and validation loss").unwrap();
        let texts = svg_texts(&svg);
        for name in [
            "train: motion",
            "valid: motion (EMA)",
            "tiny: training and validation loss",
            X_NAME,
            Y_NAME,
        ] {
            assert!(texts.iter().any(|t| t == name), "{name:?} in {texts:?}");
        }
        // Log scale: the y labels are the decades and 1-2-5 steps between 0.05 and 2.
        for label in ["0.1", "0.2", "0.5", "1", "2"] {
            assert!(
                texts.iter().any(|t| t == label),
                "y tick {label} in {texts:?}"
            );
        }
        for label in ["0", "200", "400", "600", "800", "1000"] {
            assert!(
                texts.iter().any(|t| t == label),
                "x tick {label} in {texts:?}"
            );
        }
    }

    #[test]
    fn empty_or_unloggable_data_still_makes_a_plot_that_says_no_data() {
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
            assert_eq!((width, height), (WIDTH, HEIGHT));
            assert!(
                rows_of(&rgb, PALETTE[3]).is_empty(),
                "nothing drawn for unloggable points"
            );
            let texts = svg_texts(&render_svg(&series, "nothing yet").unwrap());
            assert!(texts.contains(&NO_DATA.to_string()), "{texts:?}");
            let muted = rgb.chunks(3).filter(|p| *p == [110, 110, 110]).count();
            assert!(muted > 100, "'no data' is drawn in the PNG: {muted} pixels");
        }
    }
}
