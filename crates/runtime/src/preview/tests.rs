//! Pixel-level tests of the preview on synthetic scenes: the rest pose of the Mixamo rig,
//! turned, moved and with swinging arms.

use super::canvas::{PALETTE, person_ink};
use super::scene::{Scene, View, Viewport};
use super::sheet::render_sheet;
use super::*;
use dyad_data::fk::forward_kinematics;
use dyad_data::rotation::Quat;

/// One frame: the rig at floor point `(x, z)`, turned by `yaw` about +Y, arms lowered by `arm`
/// radians from the T-pose.
fn pose(rig: &Skeleton, x: f64, z: f64, yaw: f64, arm: f64) -> Vec<Vec3> {
    let mut local = vec![Quat::IDENTITY; rig.len()];
    local[0] = Quat::from_axis_angle(Vec3::Y, yaw);
    let left = rig
        .index_of("LeftArm")
        .expect("the Mixamo rig has a LeftArm");
    let right = rig
        .index_of("RightArm")
        .expect("the Mixamo rig has a RightArm");
    local[left] = Quat::from_axis_angle(Vec3::Z, -arm);
    local[right] = Quat::from_axis_angle(Vec3::Z, arm);
    forward_kinematics(rig, &local, Vec3::new(x, rig.offset(0).y, z)).positions
}

/// A faces +x from `x = -gap/2`, B faces -x from `x = +gap/2`; A walks along +z, both swing
/// their arms.
fn scene(rig: &Skeleton, frames: usize, gap: f64) -> [Vec<Vec<Vec3>>; 2] {
    let a = (0..frames)
        .map(|f| {
            let t = f as f64 / 30.0;
            pose(
                rig,
                -0.5 * gap,
                0.1 * t,
                std::f64::consts::FRAC_PI_2,
                1.0 + 0.4 * (2.0 * t).sin(),
            )
        })
        .collect();
    let b = (0..frames)
        .map(|f| {
            let t = f as f64 / 30.0;
            pose(
                rig,
                0.5 * gap,
                0.0,
                -std::f64::consts::FRAC_PI_2,
                1.2 + 0.3 * (3.0 * t).cos(),
            )
        })
        .collect();
    [a, b]
}

fn persons<'a>(m: &'a [Vec<Vec<Vec3>>; 2], speaking: &'a [Vec<bool>; 2]) -> [PreviewPerson<'a>; 2] {
    [
        PreviewPerson {
            positions: &m[0],
            speaking: &speaking[0],
            label: "A",
        },
        PreviewPerson {
            positions: &m[1],
            speaking: &speaking[1],
            label: "B",
        },
    ]
}

fn rgba_at(rgba: &[u8], width: u32, x: i32, y: i32) -> [u8; 3] {
    let i = 4 * (y as usize * width as usize + x as usize);
    [rgba[i], rgba[i + 1], rgba[i + 2]]
}

/// Pixels of `colour` inside the box `bx` grown by `grow`.
fn count_in(rgba: &[u8], width: u32, bx: [f64; 4], grow: f64, colour: [u8; 3]) -> usize {
    let (x0, y0) = ((bx[0] - grow).floor() as i32, (bx[1] - grow).floor() as i32);
    let (x1, y1) = ((bx[2] + grow).ceil() as i32, (bx[3] + grow).ceil() as i32);
    let mut n = 0;
    for y in y0.max(0)..=y1 {
        for x in x0.max(0)..=x1.min(width as i32 - 1) {
            if 4 * (y as usize * width as usize + x as usize) < rgba.len()
                && rgba_at(rgba, width, x, y) == colour
            {
                n += 1;
            }
        }
    }
    n
}

fn inside(bx: [f64; 4], grow: f64, x: i32, y: i32) -> bool {
    let (x, y) = (x as f64 + 0.5, y as f64 + 0.5);
    x >= bx[0] - grow && x <= bx[2] + grow && y >= bx[1] - grow && y <= bx[3] + grow
}

#[test]
fn each_person_is_drawn_in_its_own_box_of_the_top_view() {
    let rig = Skeleton::mixamo();
    let m = scene(&rig, 60, 2.0);
    let speaking = [vec![false; 60], vec![false; 60]];
    let ps = persons(&m, &speaking);
    let scene = Scene::new(&ps, &rig);
    let sheet = render_sheet(&scene, &PreviewOptions::default());
    let rgba = sheet.canvas.to_rgba();
    let w = sheet.canvas.width();
    for snapshot in [0, 1] {
        let vp = &sheet.top[snapshot];
        let frame = sheet.frames[snapshot];
        let boxes = [0, 1].map(|i| scene.screen_box(vp, i, frame));
        for i in [0, 1] {
            let own = PALETTE[person_ink(i) as usize];
            let r = vp.bone_radius() + 1.0;
            assert!(
                count_in(&rgba, w, boxes[i], 0.0, own) > 20,
                "person {i} drawn in its box, snapshot {snapshot}"
            );
            assert_eq!(
                count_in(&rgba, w, boxes[1 - i], r, own),
                0,
                "person {i}'s colour inside the other's box, snapshot {snapshot}"
            );
        }
    }
    // The same holds in the side view, where the two stand side by side.
    let vp = &sheet.side[1];
    let boxes = [0, 1].map(|i| scene.screen_box(vp, i, sheet.frames[1]));
    let a = PALETTE[person_ink(0) as usize];
    assert!(count_in(&rgba, w, boxes[0], 0.0, a) > 20);
    assert_eq!(count_in(&rgba, w, boxes[1], vp.bone_radius() + 1.0, a), 0);
}

#[test]
fn figures_stand_upright_in_the_side_view_and_fit_every_panel() {
    let rig = Skeleton::mixamo();
    let m = scene(&rig, 90, 1.5);
    let speaking = [vec![true; 90], vec![false; 90]];
    let ps = persons(&m, &speaking);
    let scene = Scene::new(&ps, &rig);
    let sheet = render_sheet(&scene, &PreviewOptions::default());
    let head = rig.index_of("HeadTop_End").unwrap();
    for (c, &frame) in sheet.frames.iter().enumerate() {
        let vp = &sheet.side[c];
        let (_, y_head) = vp.project(m[0][frame][head]);
        let (_, y_root) = vp.project(m[0][frame][0]);
        assert!(y_head < y_root, "head above the hips");
        for vp in [&sheet.top[c], &sheet.side[c]] {
            for i in [0, 1] {
                let bx = scene.screen_box(vp, i, frame);
                // The head disk and halo reach ~0.12 m past the joints, the marker ~0.22 m
                // above the head in the side view.
                let side = 0.15 * vp.scale();
                let above = if vp.view == View::Top {
                    side
                } else {
                    0.25 * vp.scale()
                };
                let r = &vp.rect;
                assert!(
                    bx[0] - side >= r.x0 as f64
                        && bx[2] + side <= r.x1 as f64
                        && bx[1] - above >= r.y0 as f64
                        && bx[3] + side <= r.y1 as f64,
                    "person {i} (with highlight) inside panel {c}: {bx:?} in {r:?}"
                );
            }
        }
    }
}

/// Checks that every pixel that differs between two renders lies in the speaker's grown
/// boxes and none in the listener's, over all panels.
fn highlight_changes_only(speaker: usize) {
    let rig = Skeleton::mixamo();
    let m = scene(&rig, 60, 2.0);
    let quiet = [vec![false; 60], vec![false; 60]];
    let mut talk = quiet.clone();
    talk[speaker] = vec![true; 60];
    let opts = PreviewOptions::default();
    let (q, t) = (persons(&m, &quiet), persons(&m, &talk));
    let (sq, st) = (Scene::new(&q, &rig), Scene::new(&t, &rig));
    let (a, b) = (render_sheet(&sq, &opts), render_sheet(&st, &opts));
    let panels: Vec<(Viewport, usize)> = a
        .top
        .iter()
        .chain(&a.side)
        .zip(a.frames.iter().chain(&a.frames))
        .map(|(v, &f)| (*v, f))
        .collect();
    let (w, h) = (a.canvas.width(), a.canvas.height());
    let listener = 1 - speaker;
    let mut changed = 0;
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            if a.canvas.get(x, y) == b.canvas.get(x, y) {
                continue;
            }
            changed += 1;
            for (vp, f) in &panels {
                let other = sq.screen_box(vp, listener, *f);
                assert!(
                    !inside(other, vp.bone_radius() + 1.0, x, y),
                    "pixel ({x}, {y}) of the listener changed"
                );
            }
            assert!(
                panels.iter().any(|(vp, f)| {
                    inside(sq.screen_box(vp, speaker, *f), vp.highlight_reach(), x, y)
                }),
                "pixel ({x}, {y}) changed outside the speaker"
            );
        }
    }
    assert!(changed > 100, "the highlight is visible: {changed} pixels");
}

#[test]
fn the_speaking_highlight_changes_only_the_speakers_pixels() {
    highlight_changes_only(0);
    highlight_changes_only(1);
}

fn decode_gif(path: &Path) -> (u16, u16, Vec<gif::Frame<'static>>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut d = opts
        .read_info(std::io::BufReader::new(std::fs::File::open(path).unwrap()))
        .unwrap();
    let (w, h) = (d.width(), d.height());
    let mut frames = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        frames.push(f.clone());
    }
    (w, h, frames)
}

#[test]
fn the_gif_decodes_with_the_expected_frames_and_size() {
    let rig = Skeleton::mixamo();
    let m = scene(&rig, 60, 1.5);
    let speaking = [
        (0..60).map(|f| f < 30).collect(),
        (0..60).map(|f| f >= 30).collect(),
    ];
    let ps = persons(&m, &speaking);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("preview.gif");
    let opts = PreviewOptions::default();
    render_gif(&ps, &rig, &opts, &path).unwrap();
    let (w, h, frames) = decode_gif(&path);
    // 60 frames at 30 fps = 2 s, at 10 fps.
    assert_eq!(frames.len(), 20);
    assert_eq!(gif_frame_count(60, &opts), 20);
    let scene = Scene::new(&ps, &rig);
    let layout = anim::layout(&scene, &opts);
    assert_eq!((w as u32, h as u32), (opts.gif_width, layout.height));
    assert_eq!(frames.iter().map(|f| f.delay as u32).sum::<u32>(), 200);
    // Compositing the changed rectangles gives back every rendered frame.
    let mut screen = vec![0u8; w as usize * h as usize];
    for (k, f) in frames.iter().enumerate() {
        for y in 0..f.height as usize {
            for x in 0..f.width as usize {
                let (sx, sy) = (f.left as usize + x, f.top as usize + y);
                screen[sy * w as usize + sx] = f.buffer[y * f.width as usize + x];
            }
        }
        let want = anim::render_frame(&scene, &opts, &layout, k);
        assert!(
            screen == want.indices(),
            "frame {k} composites to its render"
        );
    }
    // The cap: a 10 s clip limited to 1 s.
    let long = scene_of(&rig, 300);
    let speaking = [vec![false; 300], vec![true; 300]];
    let capped = PreviewOptions {
        max_gif_seconds: 1.0,
        ..PreviewOptions::default()
    };
    render_gif(&persons(&long, &speaking), &rig, &capped, &path).unwrap();
    assert_eq!(decode_gif(&path).2.len(), 10);
}

fn scene_of(rig: &Skeleton, frames: usize) -> [Vec<Vec<Vec3>>; 2] {
    scene(rig, frames, 1.5)
}

#[test]
fn the_png_decodes_to_the_rendered_sheet() {
    let rig = Skeleton::mixamo();
    let m = scene(&rig, 45, 1.5);
    let speaking = [vec![true; 45], vec![false; 45]];
    let ps = persons(&m, &speaking);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out/preview.png");
    let opts = PreviewOptions::default();
    render_png(&ps, &rig, &opts, &path).unwrap();
    let mut d = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    d.set_transformations(png::Transformations::IDENTITY);
    let mut r = d.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    let sheet = render_sheet(&Scene::new(&ps, &rig), &opts);
    assert_eq!((info.width, info.height), (1200, sheet.canvas.height()));
    assert_eq!(&buf[..info.buffer_size()], sheet.canvas.indices());
    // Only the PNG is left: the temporary file was renamed.
    assert_eq!(
        std::fs::read_dir(path.parent().unwrap()).unwrap().count(),
        1
    );
}

#[test]
fn bad_input_is_a_typed_error_and_writes_nothing() {
    let rig = Skeleton::mixamo();
    let dir = tempfile::tempdir().unwrap();
    let png_path = dir.path().join("preview.png");
    let gif_path = dir.path().join("preview.gif");
    let opts = PreviewOptions::default();
    let empty: Vec<Vec<Vec3>> = Vec::new();
    let p = PreviewPerson {
        positions: &empty,
        speaking: &[],
        label: "A",
    };
    let e = render_png(&[p, p], &rig, &opts, &png_path).unwrap_err();
    assert!(
        matches!(&e, PreviewError::NoFrames { label } if label == "A"),
        "{e}"
    );
    let e = render_gif(&[p], &rig, &opts, &gif_path).unwrap_err();
    assert!(matches!(e, PreviewError::NoFrames { .. }), "{e}");
    assert!(matches!(
        render_png(&[], &rig, &opts, &png_path),
        Err(PreviewError::NoPersons)
    ));

    let m = scene(&rig, 10, 1.5);
    let speaking = [vec![false; 10], vec![false; 9]];
    let e = render_png(&persons(&m, &speaking), &rig, &opts, &png_path).unwrap_err();
    assert!(
        matches!(e, PreviewError::SpeakingLength { got: 9, .. }),
        "{e}"
    );
    let speaking = [vec![false; 10], vec![false; 10]];
    let mut bad = m.clone();
    bad[1].pop();
    let e = render_png(&persons(&bad, &speaking), &rig, &opts, &png_path).unwrap_err();
    assert!(
        matches!(e, PreviewError::FrameCountMismatch { got: 9, .. }),
        "{e}"
    );
    let mut bad = m.clone();
    bad[0][3].pop();
    let e = render_png(&persons(&bad, &speaking), &rig, &opts, &png_path).unwrap_err();
    assert!(
        matches!(
            e,
            PreviewError::JointCount {
                frame: 3,
                got: 64,
                ..
            }
        ),
        "{e}"
    );
    let mut bad = m.clone();
    bad[1][2][5].y = f64::NAN;
    let e = render_gif(&persons(&bad, &speaking), &rig, &opts, &gif_path).unwrap_err();
    assert!(e.to_string().contains("joint Head"), "{e}");
    for o in [
        PreviewOptions {
            fps: 0.0,
            ..opts.clone()
        },
        PreviewOptions {
            gif_fps: 100.0,
            ..opts.clone()
        },
        PreviewOptions {
            width: 100,
            ..opts.clone()
        },
    ] {
        let e = render_png(&persons(&m, &speaking), &rig, &o, &png_path).unwrap_err();
        assert!(matches!(e, PreviewError::InvalidOption { .. }), "{e}");
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing written"
    );

    // A write that fails names the path.
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"").unwrap();
    let target = blocker.join("preview.png");
    let e = render_png(&persons(&m, &speaking), &rig, &opts, &target).unwrap_err();
    assert!(matches!(e, PreviewError::Write { .. }), "{e}");
    assert!(e.to_string().contains("file/preview.png"), "{e}");
}

#[test]
fn a_twenty_second_gif_stays_small() {
    let rig = Skeleton::mixamo();
    let frames = 20 * 30;
    let m = scene(&rig, frames, 1.5);
    let speaking = [
        (0..frames).map(|f| f % 90 < 45).collect(),
        (0..frames).map(|f| f % 90 >= 45).collect(),
    ];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("preview.gif");
    let opts = PreviewOptions::default();
    render_gif(&persons(&m, &speaking), &rig, &opts, &path).unwrap();
    let bytes = std::fs::metadata(&path).unwrap().len();
    assert!(bytes < 5_000_000, "{bytes} bytes");
    if let Ok(dir) = std::env::var("DYAD_PREVIEW_DEMO_DIR") {
        // Keep a sample to look at: the GIF and the matching PNG.
        let dir = Path::new(&dir);
        std::fs::copy(&path, dir.join("preview.gif")).unwrap();
        render_png(
            &persons(&m, &speaking),
            &rig,
            &opts,
            &dir.join("preview.png"),
        )
        .unwrap();
        // And one GIF frame as a PNG (image viewers show PNGs more readily).
        let ps = persons(&m, &speaking);
        let scene = Scene::new(&ps, &rig);
        let layout = anim::layout(&scene, &opts);
        let frame = anim::render_frame(&scene, &opts, &layout, 5);
        let png = super::sheet::encode_png(&frame).unwrap();
        std::fs::write(dir.join("gif_frame_5.png"), png).unwrap();
        eprintln!("20 s GIF: {bytes} bytes");
    }
}

#[test]
fn one_person_of_one_frame_still_renders() {
    let rig = Skeleton::mixamo();
    let frames = vec![pose(&rig, 3.0, -2.0, 0.4, 1.3)];
    let p = PreviewPerson {
        positions: &frames,
        speaking: &[true],
        label: "solo",
    };
    let dir = tempfile::tempdir().unwrap();
    let opts = PreviewOptions::default();
    render_png(&[p], &rig, &opts, &dir.path().join("p.png")).unwrap();
    render_gif(&[p], &rig, &opts, &dir.path().join("p.gif")).unwrap();
    assert_eq!(decode_gif(&dir.path().join("p.gif")).2.len(), 1);
    let ps = [p];
    let scene = Scene::new(&ps, &rig);
    let sheet = render_sheet(&scene, &opts);
    assert_eq!(sheet.frames, vec![0], "one column for a one-frame clip");
    let rgba = sheet.canvas.to_rgba();
    let own = PALETTE[person_ink(0) as usize];
    let bx = scene.screen_box(&sheet.side[0], 0, 0);
    assert!(count_in(&rgba, sheet.canvas.width(), bx, 0.0, own) > 20);
}
