//! The PNG contact sheet: a legend strip, then one column per snapshot time with its time
//! label, the top view and the side view below it. Every column shares the two views'
//! fitted scale, so sizes and distances compare across times.

use super::PreviewOptions;
use super::canvas::{BACKGROUND, Canvas, HALO, PALETTE, Rect, TEXT, person_ink};
use super::font::{draw_text, text_height, text_width};
use super::scene::{Scene, View, Viewport, snapshot_frames};

const MARGIN: i32 = 12;
const GAP: i32 = 8;
const MIN_PANEL: i32 = 48;
const FONT: i32 = 2;

/// The narrowest sheet that leaves each of `columns` panels [`MIN_PANEL`] pixels.
pub(crate) fn min_width(columns: u32) -> u32 {
    let c = columns.max(1) as i32;
    (2 * MARGIN + c * MIN_PANEL + (c - 1) * GAP) as u32
}

/// A drawn sheet and where its panels are (for tests that look at pixels).
pub(crate) struct Sheet {
    pub canvas: Canvas,
    /// Motion frame of each column, and the columns' viewports (read by the pixel tests).
    #[cfg_attr(not(test), allow(dead_code))]
    pub frames: Vec<usize>,
    #[cfg_attr(not(test), allow(dead_code))]
    pub top: Vec<Viewport>,
    #[cfg_attr(not(test), allow(dead_code))]
    pub side: Vec<Viewport>,
}

/// Panel height for a view whose fitted box is `w` x `h` metres in a panel `pw` pixels wide,
/// the aspect clamped so that one odd clip cannot make a strip or a tower.
pub(crate) fn panel_height(pw: i32, w: f64, h: f64, lo: f64, hi: f64) -> i32 {
    (pw as f64 * (h / w).clamp(lo, hi)).round() as i32
}

/// Colour keys: a swatch and the label of every person, then the halo's swatch and
/// "SPEAKING". Returns the height used.
pub(crate) fn draw_legend(canvas: &mut Canvas, x: i32, y: i32, scene: &Scene, scale: i32) -> i32 {
    let h = text_height(scale);
    let mut cx = x;
    let mut key = |canvas: &mut Canvas, ink: u8, label: &str| {
        canvas.fill_rect(Rect::new(cx, y, h, h), ink);
        draw_text(canvas, cx + h + 2 * scale, y, label, scale, TEXT);
        cx += h + 2 * scale + text_width(label, scale) + 6 * scale;
    };
    for (i, p) in scene.persons.iter().enumerate() {
        key(canvas, person_ink(i), p.label);
    }
    key(canvas, HALO, "speaking");
    h
}

pub(crate) fn render_sheet(scene: &Scene, options: &PreviewOptions) -> Sheet {
    let frames = snapshot_frames(scene.frames, options.snapshots);
    let n = frames.len() as i32;
    let width = options.width as i32;
    let pw = (width - 2 * MARGIN - (n - 1) * GAP) / n;
    let (top_view, side_view) = (View::Top, scene.side());
    let (tb, sb) = (scene.bounds(top_view), scene.bounds(side_view));
    let top_h = panel_height(pw, tb.width(), tb.height(), 0.4, 1.2);
    let side_h = panel_height(pw, sb.width(), sb.height(), 0.5, 1.6);
    let legend_h = text_height(FONT);
    let label_h = text_height(FONT);
    let y_label = MARGIN + legend_h + GAP + 4;
    let y_top = y_label + label_h + GAP / 2;
    let y_side = y_top + top_h + GAP;
    let height = y_side + side_h + MARGIN;

    let mut canvas = Canvas::new(options.width, height as u32, BACKGROUND);
    draw_legend(&mut canvas, MARGIN, MARGIN, scene, FONT);
    let mut top = Vec::with_capacity(frames.len());
    let mut side = Vec::with_capacity(frames.len());
    for (c, &frame) in frames.iter().enumerate() {
        let x = MARGIN + c as i32 * (pw + GAP);
        let label = format!("{:.1} s", frame as f64 / options.fps);
        let lx = x + (pw - text_width(&label, FONT)) / 2;
        draw_text(&mut canvas, lx, y_label, &label, FONT, TEXT);
        let vt = Viewport::fit(top_view, tb, Rect::new(x, y_top, pw, top_h));
        let vs = Viewport::fit(side_view, sb, Rect::new(x, y_side, pw, side_h));
        scene.draw_panel(&mut canvas, &vt, frame);
        scene.draw_panel(&mut canvas, &vs, frame);
        if c == 0 {
            draw_text(&mut canvas, x + 4, y_top + 4, "top", 1, TEXT);
            draw_text(&mut canvas, x + 4, y_side + 4, "side", 1, TEXT);
        }
        top.push(vt);
        side.push(vs);
    }
    Sheet {
        canvas,
        frames,
        top,
        side,
    }
}

/// An 8-bit indexed PNG of the canvas with the shared palette.
pub(crate) fn encode_png(canvas: &Canvas) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, canvas.width(), canvas.height());
        enc.set_color(png::ColorType::Indexed);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_palette(PALETTE.concat());
        let mut w = enc.write_header()?;
        w.write_image_data(canvas.indices())?;
        w.finish()?;
    }
    Ok(out)
}
