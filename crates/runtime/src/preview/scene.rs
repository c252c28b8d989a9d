//! The drawn world: orthographic views of the persons' joint positions, the bounding box that
//! fits every frame of the clip, and the drawing of one panel (floor grid, root trails,
//! stick figures, the speaking highlight).
//!
//! Two views: **top** looks down the Y axis (screen right = +x, screen down = +z, the view from
//! above of a right-handed Y-up world); **side** looks horizontally, screen right along the
//! line from person 0 to person 1 (averaged over the clip), so the two stand side by side
//! instead of hiding each other, screen up = +y.

use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Skeleton;

use super::PreviewPerson;
use super::canvas::{Canvas, FLOOR, GRID, HALO, PANEL, Rect, person_ink, trail_ink};

/// Bone half-width in metres (converted to pixels with the panel's scale).
const BONE_RADIUS_M: f64 = 0.028;
/// World margin around the clip's bounding box, metres; more above the heads, where the
/// speaking marker goes.
const MARGIN_M: f64 = 0.2;
const MARGIN_TOP_M: f64 = 0.3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum View {
    Top,
    /// `axis`: the unit (x, z) direction drawn as screen right.
    Side {
        axis: [f64; 2],
    },
}

impl View {
    /// Plane coordinates in metres: (horizontal, vertical-in-the-plane).
    pub fn plane(&self, p: Vec3) -> (f64, f64) {
        match *self {
            View::Top => (p.x, p.z),
            View::Side { axis } => (p.x * axis[0] + p.z * axis[1], p.y),
        }
    }

    /// Distance toward the camera (larger = nearer), for the draw order.
    fn nearness(&self, p: Vec3) -> f64 {
        match *self {
            View::Top => p.y,
            // The camera sits on the side of right x up = (-axis_z, 0, axis_x).
            View::Side { axis } => -p.x * axis[1] + p.z * axis[0],
        }
    }
}

/// A plane-coordinate box `[h0, h1] x [v0, v1]`, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bounds {
    pub h0: f64,
    pub h1: f64,
    pub v0: f64,
    pub v1: f64,
}

impl Bounds {
    pub fn width(&self) -> f64 {
        self.h1 - self.h0
    }

    pub fn height(&self) -> f64 {
        self.v1 - self.v0
    }
}

/// A view fitted into a pixel rectangle with one scale for both axes, centred.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Viewport {
    pub view: View,
    pub rect: Rect,
    bounds: Bounds,
    /// Pixels per metre.
    scale: f64,
    off_x: f64,
    off_y: f64,
}

impl Viewport {
    pub fn fit(view: View, bounds: Bounds, rect: Rect) -> Self {
        let scale =
            (rect.width() as f64 / bounds.width()).min(rect.height() as f64 / bounds.height());
        let off_x = rect.x0 as f64 + 0.5 * (rect.width() as f64 - scale * bounds.width());
        let off_y = rect.y0 as f64 + 0.5 * (rect.height() as f64 - scale * bounds.height());
        Self {
            view,
            rect,
            bounds,
            scale,
            off_x,
            off_y,
        }
    }

    #[cfg(test)]
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Screen position (pixels, y down) of plane coordinates.
    pub fn plane_to_screen(&self, h: f64, v: f64) -> (f64, f64) {
        let x = self.off_x + (h - self.bounds.h0) * self.scale;
        let y = match self.view {
            View::Top => self.off_y + (v - self.bounds.v0) * self.scale,
            View::Side { .. } => self.off_y + (self.bounds.v1 - v) * self.scale,
        };
        (x, y)
    }

    pub fn project(&self, p: Vec3) -> (f64, f64) {
        let (h, v) = self.view.plane(p);
        self.plane_to_screen(h, v)
    }

    /// Bone half-width in pixels.
    pub fn bone_radius(&self) -> f64 {
        (BONE_RADIUS_M * self.scale).clamp(1.2, 7.0)
    }

    /// How far (pixels) the speaking halo and marker reach beyond a figure's joints.
    #[cfg(test)]
    pub fn highlight_reach(&self) -> f64 {
        let r = self.bone_radius();
        let head = 0.12 * self.scale;
        (r * 1.6 + halo_width(r)).max(head + halo_width(r)) + marker_size(self.scale) * 2.0 + 4.0
    }
}

fn halo_width(r: f64) -> f64 {
    (1.1 * r).max(2.5)
}

fn marker_size(scale: f64) -> f64 {
    (0.07 * scale).max(4.0)
}

/// Persons plus what the drawing derives from the skeleton once.
pub(crate) struct Scene<'a> {
    pub persons: &'a [PreviewPerson<'a>],
    pub frames: usize,
    /// (parent, child, thin): thin bones are the fingers.
    bones: Vec<(usize, usize, bool)>,
    /// (Head, HeadTop_End): drawn as a disk instead of a bone.
    head: Option<(usize, usize)>,
    pub side_axis: [f64; 2],
}

impl<'a> Scene<'a> {
    /// `persons` must be validated (same frame count, one position per joint, finite).
    pub fn new(persons: &'a [PreviewPerson<'a>], skeleton: &Skeleton) -> Self {
        let frames = persons[0].positions.len();
        let hands = skeleton.hands();
        let head = skeleton.index_of("Head").and_then(|h| {
            let kids = skeleton.children(h);
            (kids.len() == 1).then(|| (h, kids[0]))
        });
        let bones = (1..skeleton.len())
            .filter_map(|j| {
                let p = skeleton
                    .parent(j)
                    .expect("validated skeleton: only joint 0 is a root");
                if head == Some((p, j)) {
                    return None;
                }
                let thin = hands.iter().any(|&h| skeleton.is_ancestor(h, p));
                Some((p, j, thin))
            })
            .collect();
        let side_axis = side_axis(persons);
        Self {
            persons,
            frames,
            bones,
            head,
            side_axis,
        }
    }

    pub fn side(&self) -> View {
        View::Side {
            axis: self.side_axis,
        }
    }

    /// Plane bounding box of every joint of every person over the whole clip, with a margin;
    /// the side view always includes the floor.
    pub fn bounds(&self, view: View) -> Bounds {
        let mut b = Bounds {
            h0: f64::INFINITY,
            h1: f64::NEG_INFINITY,
            v0: f64::INFINITY,
            v1: f64::NEG_INFINITY,
        };
        for person in self.persons {
            for frame in person.positions {
                for &p in frame {
                    let (h, v) = view.plane(p);
                    b.h0 = b.h0.min(h);
                    b.h1 = b.h1.max(h);
                    b.v0 = b.v0.min(v);
                    b.v1 = b.v1.max(v);
                }
            }
        }
        let top = match view {
            View::Top => {
                b.v0 -= MARGIN_M;
                MARGIN_M
            }
            View::Side { .. } => {
                b.v0 = b.v0.min(0.0) - MARGIN_M;
                MARGIN_TOP_M
            }
        };
        b.h0 -= MARGIN_M;
        b.h1 += MARGIN_M;
        b.v1 += top;
        // Never thinner than 1 m, so a still or degenerate clip keeps a sane scale.
        for (lo, hi) in [(&mut b.h0, &mut b.h1), (&mut b.v0, &mut b.v1)] {
            let short = 1.0 - (*hi - *lo);
            if short > 0.0 {
                *lo -= 0.5 * short;
                *hi += 0.5 * short;
            }
        }
        b
    }

    /// Pixel box of person `i`'s joints at `frame` (without bone width).
    #[cfg(test)]
    pub fn screen_box(&self, vp: &Viewport, i: usize, frame: usize) -> [f64; 4] {
        let mut bx = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for &p in &self.persons[i].positions[frame] {
            let (x, y) = vp.project(p);
            bx = [bx[0].min(x), bx[1].min(y), bx[2].max(x), bx[3].max(y)];
        }
        bx
    }

    /// One panel: background, floor grid, (top view) root trails, then the figures at `frame`,
    /// farther person first.
    pub fn draw_panel(&self, canvas: &mut Canvas, vp: &Viewport, frame: usize) {
        canvas.clip_to(vp.rect);
        canvas.fill_rect(vp.rect, PANEL);
        self.draw_grid(canvas, vp);
        if vp.view == View::Top {
            for (i, person) in self.persons.iter().enumerate() {
                let path: Vec<(f64, f64)> =
                    person.positions.iter().map(|f| vp.project(f[0])).collect();
                for w in path.windows(2) {
                    canvas.capsule(w[0], w[1], 0.8, trail_ink(i));
                }
                for w in path[..=frame].windows(2) {
                    canvas.capsule(w[0], w[1], 1.6, trail_ink(i));
                }
            }
        }
        let mut order: Vec<(f64, usize)> = (0..self.persons.len())
            .map(|i| (vp.view.nearness(self.persons[i].positions[frame][0]), i))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, i) in order {
            self.draw_figure(canvas, vp, i, frame);
        }
        canvas.frame_rect(vp.rect, FLOOR);
        canvas.unclip();
    }

    fn draw_grid(&self, canvas: &mut Canvas, vp: &Viewport) {
        let (w, h) = (
            vp.rect.width() as f64 / vp.scale,
            vp.rect.height() as f64 / vp.scale,
        );
        let step = [0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
            .into_iter()
            .find(|s| w.max(h) / s <= 8.0)
            .unwrap_or(100.0);
        // Plane coordinates of the rectangle's corners.
        let inv = |x: f64, y: f64| {
            let hh = vp.bounds.h0 + (x - vp.off_x) / vp.scale;
            let vv = match vp.view {
                View::Top => vp.bounds.v0 + (y - vp.off_y) / vp.scale,
                View::Side { .. } => vp.bounds.v1 - (y - vp.off_y) / vp.scale,
            };
            (hh, vv)
        };
        let (ha, va) = inv(vp.rect.x0 as f64, vp.rect.y0 as f64);
        let (hb, vb) = inv(vp.rect.x1 as f64, vp.rect.y1 as f64);
        let (y_top, y_bot) = (vp.rect.y0 as f64, vp.rect.y1 as f64);
        let (x_l, x_r) = (vp.rect.x0 as f64, vp.rect.x1 as f64);
        let mut k = (ha.min(hb) / step).ceil();
        while k * step <= ha.max(hb) {
            let (x, _) = vp.plane_to_screen(k * step, 0.0);
            canvas.capsule((x, y_top), (x, y_bot), 0.5, GRID);
            k += 1.0;
        }
        match vp.view {
            View::Top => {
                let mut k = (va.min(vb) / step).ceil();
                while k * step <= va.max(vb) {
                    let (_, y) = vp.plane_to_screen(0.0, k * step);
                    canvas.capsule((x_l, y), (x_r, y), 0.5, GRID);
                    k += 1.0;
                }
            }
            View::Side { .. } => {
                let (_, y) = vp.plane_to_screen(0.0, 0.0);
                canvas.capsule((x_l, y), (x_r, y), 1.0, FLOOR);
            }
        }
    }

    fn draw_figure(&self, canvas: &mut Canvas, vp: &Viewport, i: usize, frame: usize) {
        let person = &self.persons[i];
        let pos = &person.positions[frame];
        let r = vp.bone_radius();
        let thin = (0.45 * r).max(0.6);
        let head = self.head.map(|(h, top)| {
            let a = vp.project(pos[h]);
            let b = vp.project(pos[top]);
            let c = ((a.0 + b.0) * 0.5, (a.1 + b.1) * 0.5);
            let hr = (0.5 * (pos[top] - pos[h]).norm() * vp.scale).max(1.6 * r);
            (c, hr, top)
        });
        let pass = |canvas: &mut Canvas, grow: f64, ink: u8| {
            for &(p, j, is_thin) in &self.bones {
                let w = if is_thin { thin } else { r };
                canvas.capsule(vp.project(pos[p]), vp.project(pos[j]), w + grow, ink);
            }
            if let Some((c, hr, _)) = head {
                canvas.disk(c.0, c.1, hr + grow, ink);
            }
        };
        if person.speaking[frame] {
            pass(canvas, halo_width(r), HALO);
            if let (View::Side { .. }, Some((_, _, top))) = (vp.view, head) {
                // A yellow arrowhead above the head, pointing down at the speaker.
                let (x, y) = vp.project(pos[top]);
                let s = marker_size(vp.scale);
                let y = y - halo_width(r) - 0.5 * s - 2.0;
                canvas.triangle([(x - s, y - 1.6 * s), (x + s, y - 1.6 * s), (x, y)], HALO);
            }
        }
        pass(canvas, 0.0, person_ink(i));
    }
}

/// Unit (x, z) direction from person 0's mean root to person 1's; +x when there is no second
/// person or the two share one spot.
fn side_axis(persons: &[PreviewPerson]) -> [f64; 2] {
    let mean = |p: &PreviewPerson| {
        let n = p.positions.len() as f64;
        let s = p.positions.iter().fold(Vec3::ZERO, |acc, f| acc + f[0]);
        s / n
    };
    if persons.len() < 2 {
        return [1.0, 0.0];
    }
    let d = mean(&persons[1]) - mean(&persons[0]);
    let len = d.x.hypot(d.z);
    if len < 1e-3 {
        [1.0, 0.0]
    } else {
        [d.x / len, d.z / len]
    }
}

/// `n` frame indices evenly spaced over `frames` (first and last included), at most one per
/// frame; one snapshot shows the middle frame.
pub(crate) fn snapshot_frames(frames: usize, n: usize) -> Vec<usize> {
    let n = n.min(frames);
    match n {
        0 => vec![],
        1 => vec![frames / 2],
        _ => (0..n)
            .map(|k| ((k * (frames - 1)) as f64 / (n - 1) as f64).round() as usize)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshots_span_the_clip() {
        assert_eq!(snapshot_frames(61, 3), vec![0, 30, 60]);
        assert_eq!(snapshot_frames(2, 6), vec![0, 1]);
        assert_eq!(snapshot_frames(9, 1), vec![4]);
        assert!(snapshot_frames(0, 6).is_empty());
    }

    #[test]
    fn the_side_view_is_upright_and_the_top_view_puts_plus_z_down() {
        let b = Bounds {
            h0: -1.0,
            h1: 1.0,
            v0: 0.0,
            v1: 2.0,
        };
        let rect = Rect::new(10, 10, 100, 100);
        let side = Viewport::fit(View::Side { axis: [1.0, 0.0] }, b, rect);
        let (_, y_head) = side.project(Vec3::new(0.0, 1.8, 0.0));
        let (_, y_foot) = side.project(Vec3::new(0.0, 0.0, 0.0));
        assert!(y_head < y_foot, "head above feet on screen");
        let top = Viewport::fit(View::Top, b, rect);
        let (x0, y0) = top.project(Vec3::new(-1.0, 0.0, 0.0));
        let (x1, y1) = top.project(Vec3::new(1.0, 0.0, 2.0));
        assert!((x0 - 10.0).abs() < 1e-9 && (x1 - 110.0).abs() < 1e-9);
        assert!((y0 - 10.0).abs() < 1e-9 && (y1 - 110.0).abs() < 1e-9);
    }

    #[test]
    fn a_fit_keeps_the_aspect_and_centres() {
        let b = Bounds {
            h0: 0.0,
            h1: 4.0,
            v0: 0.0,
            v1: 1.0,
        };
        let vp = Viewport::fit(View::Top, b, Rect::new(0, 0, 200, 200));
        assert!((vp.scale() - 50.0).abs() < 1e-12);
        let (_, y) = vp.project(Vec3::new(0.0, 0.0, 0.5));
        assert!((y - 100.0).abs() < 1e-9);
    }
}
