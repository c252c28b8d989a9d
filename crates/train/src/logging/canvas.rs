//! A small RGB canvas for the loss plot: filled rectangles, 1 px axis lines, 2 px data lines,
//! bitmap text (upright and turned), and PNG encoding.
//!
//! In: drawing calls in pixel coordinates (`x` right, `y` down; anything outside the image or
//! the given clip rectangle is dropped). Out: the pixels ([`Canvas::pixel`]) or PNG bytes.

use super::font::{text_pixels, text_width};

/// An inclusive pixel rectangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rect {
    pub(crate) left: i32,
    pub(crate) top: i32,
    pub(crate) right: i32,
    pub(crate) bottom: i32,
}

/// An RGB image with the few drawing operations the plot needs; everything is clipped.
pub(crate) struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    /// A `width` x `height` canvas filled with `background`.
    pub(crate) fn new(width: usize, height: usize, background: [u8; 3]) -> Self {
        Self {
            width,
            height,
            rgb: background.repeat(width * height),
        }
    }

    /// The colour at `(x, y)`.
    #[cfg(test)]
    pub(crate) fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    pub(crate) fn put(&mut self, x: i32, y: i32, color: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = (y as usize * self.width + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&color);
        }
    }

    /// Fills `rect` where it lies inside `clip`.
    pub(crate) fn fill(&mut self, rect: Rect, clip: Rect, color: [u8; 3]) {
        for y in rect.top.max(clip.top)..=rect.bottom.min(clip.bottom) {
            for x in rect.left.max(clip.left)..=rect.right.min(clip.right) {
                self.put(x, y, color);
            }
        }
    }

    pub(crate) fn hline(&mut self, x0: i32, x1: i32, y: i32, color: [u8; 3]) {
        (x0..=x1).for_each(|x| self.put(x, y, color));
    }

    pub(crate) fn vline(&mut self, x: i32, y0: i32, y1: i32, color: [u8; 3]) {
        (y0..=y1).for_each(|y| self.put(x, y, color));
    }

    pub(crate) fn frame(&mut self, r: Rect, color: [u8; 3]) {
        self.hline(r.left, r.right, r.top, color);
        self.hline(r.left, r.right, r.bottom, color);
        self.vline(r.left, r.top, r.bottom, color);
        self.vline(r.right, r.top, r.bottom, color);
    }

    /// A 2 px wide line from `a` to `b` (Bresenham's algorithm with a 2x2 pen), clipped.
    pub(crate) fn line(&mut self, a: (i32, i32), b: (i32, i32), clip: Rect, color: [u8; 3]) {
        let (mut x, mut y) = a;
        let (dx, dy) = ((b.0 - x).abs(), -(b.1 - y).abs());
        let (sx, sy) = ((b.0 - x).signum(), (b.1 - y).signum());
        let mut err = dx + dy;
        loop {
            self.fill(
                Rect {
                    left: x,
                    top: y,
                    right: x + 1,
                    bottom: y + 1,
                },
                clip,
                color,
            );
            if (x, y) == b {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }

    /// `text` with its top left corner at `(x, y)`.
    pub(crate) fn text(&mut self, x: i32, y: i32, text: &str, scale: usize, color: [u8; 3]) {
        text_pixels(text, scale, |dx, dy| {
            self.put(x + dx as i32, y + dy as i32, color)
        });
    }

    /// `text` turned 90° counter-clockwise (read bottom to top), its box's top left at `(x, y)`.
    pub(crate) fn text_up(&mut self, x: i32, y: i32, text: &str, scale: usize, color: [u8; 3]) {
        let length = text_width(text, scale) as i32;
        text_pixels(text, scale, |dx, dy| {
            self.put(x + dy as i32, y + length - 1 - dx as i32, color)
        });
    }

    pub(crate) fn encode_png(&self) -> Result<Vec<u8>, png::EncodingError> {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Fast);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&self.rgb)?;
        writer.finish()?;
        Ok(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const INK: [u8; 3] = [200, 0, 0];
    const ALL: Rect = Rect {
        left: 0,
        top: 0,
        right: 39,
        bottom: 29,
    };

    fn inked(canvas: &Canvas) -> Vec<(usize, usize)> {
        let mut found = Vec::new();
        for y in 0..30 {
            for x in 0..40 {
                if canvas.pixel(x, y) == INK {
                    found.push((x, y));
                }
            }
        }
        found
    }

    #[test]
    fn lines_are_two_pixels_wide_and_reach_both_ends() {
        for (a, b) in [
            ((2, 3), (30, 11)),
            ((30, 25), (5, 2)),
            ((10, 4), (10, 20)),
            ((3, 7), (33, 7)),
        ] {
            let mut canvas = Canvas::new(40, 30, [255; 3]);
            canvas.line(a, b, ALL, INK);
            let ink = inked(&canvas);
            for (x, y) in [a, b] {
                assert!(
                    ink.contains(&(x as usize, y as usize)),
                    "{a:?}->{b:?} misses {x},{y}"
                );
            }
            // Every column between the ends holds at least two pixels of the line, and every
            // pixel is within a pixel of the ideal segment.
            let (lo, hi) = (a.0.min(b.0), a.0.max(b.0));
            for x in lo..=hi {
                assert!(
                    ink.iter().filter(|p| p.0 == x as usize).count() >= 2,
                    "{a:?}->{b:?} column {x}"
                );
            }
            let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
            for &(x, y) in &ink {
                let (px, py) = (x as f64 - f64::from(a.0), y as f64 - f64::from(a.1));
                let distance = (px * dy - py * dx).abs() / dx.hypot(dy);
                assert!(
                    distance <= 1.5,
                    "{a:?}->{b:?}: ({x}, {y}) is {distance:.2} px off"
                );
            }
        }
    }

    #[test]
    fn drawing_is_clipped() {
        let mut canvas = Canvas::new(40, 30, [255; 3]);
        let clip = Rect {
            left: 10,
            top: 10,
            right: 19,
            bottom: 19,
        };
        canvas.line((-50, -40), (80, 60), clip, INK);
        canvas.fill(
            Rect {
                left: -5,
                top: 25,
                right: 100,
                bottom: 100,
            },
            ALL,
            INK,
        );
        canvas.text(-100, -100, "clipped away", 3, INK);
        for (x, y) in inked(&canvas) {
            let in_clip = (10..=19).contains(&x) && (10..=19).contains(&y);
            assert!(in_clip || y >= 25, "({x}, {y})");
        }
    }

    #[test]
    fn turned_text_is_upright_text_rotated_counter_clockwise() {
        let (mut upright, mut turned) =
            (Canvas::new(40, 30, [255; 3]), Canvas::new(40, 30, [255; 3]));
        upright.text(0, 0, "Lg", 1, INK);
        turned.text_up(0, 0, "Lg", 1, INK);
        let width = text_width("Lg", 1);
        let mut rotated: Vec<_> = inked(&upright)
            .iter()
            .map(|&(x, y)| (y, width - 1 - x))
            .collect();
        rotated.sort_by_key(|&(x, y)| (y, x));
        assert_eq!(inked(&turned), rotated);
        assert!(!rotated.is_empty());
    }

    #[test]
    fn png_round_trips() {
        let mut canvas = Canvas::new(40, 30, [255; 3]);
        canvas.fill(
            Rect {
                left: 3,
                top: 4,
                right: 5,
                bottom: 6,
            },
            ALL,
            INK,
        );
        let bytes = canvas.encode_png().unwrap();
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buffer).unwrap();
        assert_eq!(
            (info.width, info.height, info.color_type),
            (40, 30, png::ColorType::Rgb)
        );
        assert_eq!(&buffer[..info.buffer_size()], &canvas.rgb[..]);
    }
}
