//! The GIF: the side view animated. Frame `k` shows the clip at `k / gif_fps` seconds (the
//! nearest motion frame), at most `max_gif_seconds` of it. All frames share the 16-colour
//! global palette; after the first, each frame stores only the rectangle that changed
//! (disposal "keep"), which keeps a 20 s, 480 px GIF in the hundreds of kilobytes.

use super::PreviewOptions;
use super::canvas::{BACKGROUND, Canvas, PALETTE, Rect, TEXT};
use super::font::{draw_text, text_height, text_width};
use super::scene::{Scene, Viewport};
use super::sheet::{draw_legend, panel_height};

/// The narrowest GIF allowed (the legend and time label need the room).
pub(crate) const MIN_WIDTH: u32 = 160;
const MARGIN: i32 = 8;

/// GIF frames for a clip of `frames` motion frames: one per `1 / gif_fps` seconds of the
/// clip, capped at `max_gif_seconds`, at least one.
pub fn gif_frame_count(frames: usize, options: &PreviewOptions) -> usize {
    let seconds = frames as f64 / options.fps;
    let all = (seconds * options.gif_fps - 1e-9).ceil().max(1.0) as usize;
    let cap = (options.max_gif_seconds * options.gif_fps + 1e-9)
        .floor()
        .max(1.0) as usize;
    all.min(cap)
}

/// Motion frame shown by GIF frame `k`.
fn source_frame(k: usize, frames: usize, options: &PreviewOptions) -> usize {
    ((k as f64 * options.fps / options.gif_fps).round() as usize).min(frames - 1)
}

/// The fixed layout of every GIF frame.
pub(crate) struct Layout {
    pub width: u32,
    pub height: u32,
    pub panel: Viewport,
    font: i32,
}

pub(crate) fn layout(scene: &Scene, options: &PreviewOptions) -> Layout {
    let font = if options.gif_width >= 320 { 2 } else { 1 };
    let w = options.gif_width as i32;
    let pw = w - 2 * MARGIN;
    let view = scene.side();
    let b = scene.bounds(view);
    let ph = panel_height(pw, b.width(), b.height(), 0.5, 1.2);
    let y_panel = MARGIN + text_height(font) + MARGIN;
    let height = y_panel + ph + MARGIN;
    Layout {
        width: options.gif_width,
        height: height as u32,
        panel: Viewport::fit(view, b, Rect::new(MARGIN, y_panel, pw, ph)),
        font,
    }
}

/// GIF frame `k`, whole.
pub(crate) fn render_frame(
    scene: &Scene,
    options: &PreviewOptions,
    layout: &Layout,
    k: usize,
) -> Canvas {
    let frame = source_frame(k, scene.frames, options);
    let mut c = Canvas::new(layout.width, layout.height, BACKGROUND);
    draw_legend(&mut c, MARGIN, MARGIN, scene, layout.font);
    let label = format!("{:.1} s", frame as f64 / options.fps);
    let x = layout.width as i32 - MARGIN - text_width(&label, layout.font);
    draw_text(&mut c, x, MARGIN, &label, layout.font, TEXT);
    scene.draw_panel(&mut c, &layout.panel, frame);
    c
}

/// The GIF's bytes: [`gif_frame_count`] frames, looping forever.
pub(crate) fn encode_gif(
    scene: &Scene,
    options: &PreviewOptions,
) -> Result<Vec<u8>, gif::EncodingError> {
    let layout = layout(scene, options);
    let (w, h) = (layout.width as u16, layout.height as u16);
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w, h, &PALETTE.concat())?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        let mut prev: Option<Canvas> = None;
        let centis = |k: usize| (k as f64 * 100.0 / options.gif_fps).round() as u64;
        for k in 0..gif_frame_count(scene.frames, options) {
            let cur = render_frame(scene, options, &layout, k);
            let rect = match &prev {
                None => Rect::new(0, 0, w as i32, h as i32),
                // An unchanged frame still takes its time: one pixel, rewritten as it was.
                Some(p) => cur.diff_bounds(p).unwrap_or(Rect::new(0, 0, 1, 1)),
            };
            let mut frame = gif::Frame::from_indexed_pixels(
                rect.width() as u16,
                rect.height() as u16,
                cur.crop(rect),
                None,
            );
            frame.left = rect.x0 as u16;
            frame.top = rect.y0 as u16;
            frame.delay = (centis(k + 1) - centis(k)) as u16;
            frame.dispose = gif::DisposalMethod::Keep;
            enc.write_frame(&frame)?;
            prev = Some(cur);
        }
    }
    Ok(out)
}
