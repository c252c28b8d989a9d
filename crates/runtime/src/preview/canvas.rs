//! An indexed-colour raster: every pixel is an index into one fixed 16-colour [`PALETTE`], so
//! the PNG writer and the GIF encoder share one buffer format and the GIF needs no colour
//! quantisation. Primitives (filled rectangles, disks, capsules for thick lines, triangles)
//! sample pixel centres, clipped to the canvas and to an optional clip rectangle (a panel).

/// Page background.
pub(crate) const BACKGROUND: u8 = 0;
/// Panel fill (a shade off the page).
pub(crate) const PANEL: u8 = 1;
/// Floor grid lines.
pub(crate) const GRID: u8 = 2;
/// Panel frames and the floor line of the side view.
pub(crate) const FLOOR: u8 = 3;
/// Labels.
pub(crate) const TEXT: u8 = 4;
/// The halo and marker of a speaking person.
pub(crate) const HALO: u8 = 5;
/// Person `i`'s body is `PERSON0 + 2 i`, its root trail `PERSON0 + 2 i + 1` (i < [`MAX_PERSONS`]).
pub(crate) const PERSON0: u8 = 6;
/// Persons with their own colours; further persons reuse them cyclically.
pub(crate) const MAX_PERSONS: usize = 4;

/// RGB of every palette index (16 entries: a power of two, as a GIF colour table needs).
/// Person colours follow Okabe-Ito (blue, vermillion, green, purple), distinct under the
/// common colour-vision deficiencies; the halo is yellow.
pub(crate) const PALETTE: [[u8; 3]; 16] = [
    [255, 255, 255], // background
    [246, 246, 242], // panel
    [222, 222, 216], // grid
    [150, 150, 145], // floor / frame
    [40, 40, 40],    // text
    [245, 190, 0],   // halo
    [0, 100, 178],   // person 0 (blue)
    [150, 195, 228], // person 0 trail
    [213, 84, 0],    // person 1 (vermillion)
    [240, 180, 140], // person 1 trail
    [0, 140, 100],   // person 2 (green)
    [150, 215, 190], // person 2 trail
    [170, 80, 140],  // person 3 (purple)
    [225, 185, 210], // person 3 trail
    [0, 0, 0],
    [0, 0, 0],
];

/// Body colour of person `i`.
pub(crate) fn person_ink(i: usize) -> u8 {
    PERSON0 + 2 * (i % MAX_PERSONS) as u8
}

/// Trail colour of person `i`.
pub(crate) fn trail_ink(i: usize) -> u8 {
    person_ink(i) + 1
}

/// A pixel rectangle `[x0, x1) x [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    pub fn new(x: i32, y: i32, w: i32, h: i32) -> Self {
        Self {
            x0: x,
            y0: y,
            x1: x + w,
            y1: y + h,
        }
    }

    pub fn width(&self) -> i32 {
        self.x1 - self.x0
    }

    pub fn height(&self) -> i32 {
        self.y1 - self.y0
    }

    pub fn contains(&self, x: i32, y: i32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    fn intersect(&self, o: &Rect) -> Rect {
        Rect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        }
    }
}

/// Row-major palette indices, `width * height` of them.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Canvas {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
    clip: Rect,
}

impl Canvas {
    pub fn new(width: u32, height: u32, ink: u8) -> Self {
        Self {
            width,
            height,
            pixels: vec![ink; width as usize * height as usize],
            clip: Self::full(width, height),
        }
    }

    fn full(width: u32, height: u32) -> Rect {
        Rect::new(0, 0, width as i32, height as i32)
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// The palette indices, row-major.
    pub fn indices(&self) -> &[u8] {
        &self.pixels
    }

    /// Restricts drawing to `rect` (within the canvas) until [`Canvas::unclip`].
    pub fn clip_to(&mut self, rect: Rect) {
        self.clip = rect.intersect(&Self::full(self.width, self.height));
    }

    pub fn unclip(&mut self) {
        self.clip = Self::full(self.width, self.height);
    }

    #[cfg(test)]
    pub fn get(&self, x: i32, y: i32) -> u8 {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    fn put(&mut self, x: i32, y: i32, ink: u8) {
        if self.clip.contains(x, y) {
            self.pixels[y as usize * self.width as usize + x as usize] = ink;
        }
    }

    /// Pixels whose centre satisfies `inside`, searched within the float box
    /// `[x0, x1] x [y0, y1]` (clipped).
    fn fill_where(&mut self, bx: [f64; 4], ink: u8, inside: impl Fn(f64, f64) -> bool) {
        let [x0, y0, x1, y1] = bx;
        if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
            return;
        }
        let xa = (x0.floor() as i32).max(self.clip.x0);
        let xb = (x1.ceil() as i32).min(self.clip.x1 - 1);
        let ya = (y0.floor() as i32).max(self.clip.y0);
        let yb = (y1.ceil() as i32).min(self.clip.y1 - 1);
        for y in ya..=yb {
            for x in xa..=xb {
                if inside(x as f64 + 0.5, y as f64 + 0.5) {
                    self.put(x, y, ink);
                }
            }
        }
    }

    pub fn fill_rect(&mut self, r: Rect, ink: u8) {
        let r = r.intersect(&self.clip);
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                self.put(x, y, ink);
            }
        }
    }

    /// A one-pixel frame just inside `r`.
    pub fn frame_rect(&mut self, r: Rect, ink: u8) {
        self.fill_rect(Rect::new(r.x0, r.y0, r.width(), 1), ink);
        self.fill_rect(Rect::new(r.x0, r.y1 - 1, r.width(), 1), ink);
        self.fill_rect(Rect::new(r.x0, r.y0, 1, r.height()), ink);
        self.fill_rect(Rect::new(r.x1 - 1, r.y0, 1, r.height()), ink);
    }

    pub fn disk(&mut self, cx: f64, cy: f64, r: f64, ink: u8) {
        let r2 = r * r;
        self.fill_where([cx - r, cy - r, cx + r, cy + r], ink, |x, y| {
            (x - cx).powi(2) + (y - cy).powi(2) <= r2
        });
    }

    /// A thick line: every pixel within `r` of the segment `a`-`b` (round caps).
    pub fn capsule(&mut self, a: (f64, f64), b: (f64, f64), r: f64, ink: u8) {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = dx * dx + dy * dy;
        let r2 = r * r;
        let bx = [
            a.0.min(b.0) - r,
            a.1.min(b.1) - r,
            a.0.max(b.0) + r,
            a.1.max(b.1) + r,
        ];
        self.fill_where(bx, ink, |x, y| {
            let t = if len2 > 0.0 {
                (((x - a.0) * dx + (y - a.1) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (x - a.0 - t * dx).powi(2) + (y - a.1 - t * dy).powi(2) <= r2
        });
    }

    /// A filled triangle (either winding).
    pub fn triangle(&mut self, p: [(f64, f64); 3], ink: u8) {
        let edge = |a: (f64, f64), b: (f64, f64), x: f64, y: f64| {
            (b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0)
        };
        let bx = [
            p[0].0.min(p[1].0).min(p[2].0),
            p[0].1.min(p[1].1).min(p[2].1),
            p[0].0.max(p[1].0).max(p[2].0),
            p[0].1.max(p[1].1).max(p[2].1),
        ];
        self.fill_where(bx, ink, |x, y| {
            let e = [
                edge(p[0], p[1], x, y),
                edge(p[1], p[2], x, y),
                edge(p[2], p[0], x, y),
            ];
            e.iter().all(|&v| v >= 0.0) || e.iter().all(|&v| v <= 0.0)
        });
    }

    /// RGBA bytes (alpha 255), row-major.
    #[cfg(test)]
    pub fn to_rgba(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|&i| {
                let [r, g, b] = PALETTE[i as usize];
                [r, g, b, 255]
            })
            .collect()
    }

    /// The smallest rectangle holding every pixel that differs from `other` (same size), or
    /// `None` when the two are equal.
    pub fn diff_bounds(&self, other: &Canvas) -> Option<Rect> {
        assert_eq!(
            (self.width, self.height),
            (other.width, other.height),
            "diff_bounds compares canvases of one size"
        );
        let w = self.width as usize;
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for (i, (a, b)) in self.pixels.iter().zip(&other.pixels).enumerate() {
            if a != b {
                let (x, y) = (i % w, i / w);
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x + 1);
                y1 = y1.max(y + 1);
            }
        }
        (x0 != usize::MAX).then_some(Rect {
            x0: x0 as i32,
            y0: y0 as i32,
            x1: x1 as i32,
            y1: y1 as i32,
        })
    }

    /// The pixels of `r` (inside the canvas), row-major.
    pub fn crop(&self, r: Rect) -> Vec<u8> {
        let mut out = Vec::with_capacity((r.width() * r.height()).max(0) as usize);
        for y in r.y0..r.y1 {
            let row = y as usize * self.width as usize;
            out.extend_from_slice(&self.pixels[row + r.x0 as usize..row + r.x1 as usize]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(c: &Canvas, ink: u8) -> usize {
        c.indices().iter().filter(|&&p| p == ink).count()
    }

    #[test]
    fn a_disk_covers_about_its_area_and_stays_in_its_box() {
        let mut c = Canvas::new(64, 64, BACKGROUND);
        c.disk(32.0, 32.0, 10.0, HALO);
        let n = count(&c, HALO) as f64;
        assert!((n - std::f64::consts::PI * 100.0).abs() < 20.0, "{n}");
        assert_eq!(c.get(32, 32), HALO);
        assert_eq!(c.get(32, 20), BACKGROUND);
    }

    #[test]
    fn a_capsule_is_a_thick_segment_and_respects_the_clip() {
        let mut c = Canvas::new(40, 20, BACKGROUND);
        c.clip_to(Rect::new(0, 0, 20, 20));
        c.capsule((5.0, 10.0), (35.0, 10.0), 2.0, TEXT);
        assert_eq!(c.get(10, 10), TEXT);
        assert_eq!(c.get(10, 11), TEXT);
        assert_eq!(c.get(10, 13), BACKGROUND);
        assert_eq!(c.get(25, 10), BACKGROUND, "clipped away");
        c.unclip();
        c.capsule((5.0, 10.0), (35.0, 10.0), 2.0, TEXT);
        assert_eq!(c.get(25, 10), TEXT);
    }

    #[test]
    fn triangles_fill_in_either_winding() {
        for tri in [
            [(2.0, 2.0), (18.0, 2.0), (10.0, 18.0)],
            [(2.0, 2.0), (10.0, 18.0), (18.0, 2.0)],
        ] {
            let mut c = Canvas::new(20, 20, BACKGROUND);
            c.triangle(tri, HALO);
            assert_eq!(c.get(10, 6), HALO);
            assert_eq!(c.get(2, 17), BACKGROUND);
        }
    }

    #[test]
    fn diff_bounds_finds_the_changed_rectangle() {
        let a = Canvas::new(30, 20, BACKGROUND);
        let mut b = a.clone();
        assert_eq!(a.diff_bounds(&b), None);
        b.fill_rect(Rect::new(3, 4, 5, 6), TEXT);
        assert_eq!(a.diff_bounds(&b), Some(Rect::new(3, 4, 5, 6)));
        assert_eq!(b.crop(Rect::new(3, 4, 5, 6)), vec![TEXT; 30]);
    }

    #[test]
    fn rgba_follows_the_palette() {
        let mut c = Canvas::new(2, 1, BACKGROUND);
        c.fill_rect(Rect::new(1, 0, 1, 1), person_ink(1));
        let rgba = c.to_rgba();
        assert_eq!(&rgba[..4], &[255, 255, 255, 255]);
        let [r, g, b] = PALETTE[person_ink(1) as usize];
        assert_eq!(&rgba[4..], &[r, g, b, 255]);
        assert_ne!(person_ink(0), person_ink(1));
        assert_eq!(trail_ink(0), person_ink(0) + 1);
    }
}
