//! The page in a real browser (headless Chromium, driven by `tools/view_browser.mjs` over the
//! DevTools protocol): after seeking to a frame, the joint positions the page drew equal
//! dyad-data's FK of that frame within 1 mm, every audio element stands at the frame's time,
//! and in a screenshot each person's colour appears inside that person's projected box and
//! nowhere else.
//!
//! Needs `chromium` (Debian package) and `node`; without them the tests print why and pass,
//! unless `DYAD_REQUIRE_BROWSER=1` (set by `tools/view_browser_test.sh`), which makes a
//! missing browser a failure. `DYAD_VIEW_SHOTS=<dir>` keeps the pages and screenshots.
//! The measurements (10-minute page size and open time, p95 frame time of a 1-minute pair)
//! are `#[ignore]`d: `tools/view_browser_test.sh --bench` runs them.

mod common;

use common::synth_pair;
use dyad_view::page::padded_positions;
use dyad_view::{COLORS, ViewInput, write_view};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn chromium() -> Option<PathBuf> {
    let exe = std::env::var_os("DYAD_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    let node = Command::new("node").arg("--version").output();
    if exe.is_file() && node.is_ok_and(|o| o.status.success()) {
        return Some(exe);
    }
    let why = format!(
        "no headless browser: needs {} and node (apt-get install chromium nodejs)",
        exe.display()
    );
    if std::env::var_os("DYAD_REQUIRE_BROWSER").is_some() {
        panic!("{why}");
    }
    eprintln!("skipping the browser test: {why}");
    None
}

fn out_dir(name: &str) -> (PathBuf, Option<tempfile::TempDir>) {
    match std::env::var_os("DYAD_VIEW_SHOTS") {
        Some(d) => {
            let p = PathBuf::from(d).join(name);
            std::fs::create_dir_all(&p).unwrap();
            (p, None)
        }
        None => {
            let t = tempfile::tempdir().unwrap();
            (t.path().to_path_buf(), Some(t))
        }
    }
}

/// Runs the driver; returns its result.json.
fn drive(exe: &Path, mode: &str, page: &Path, out: &Path, arg: &str) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/view_browser.mjs");
    let res = Command::new("node")
        .arg(script)
        .args([mode, page.to_str().unwrap(), out.to_str().unwrap(), arg])
        .env("DYAD_CHROMIUM", exe)
        .output()
        .expect("node runs");
    assert!(
        res.status.success(),
        "driver failed: {}",
        String::from_utf8_lossy(&res.stderr)
    );
    serde_json::from_slice(&std::fs::read(out.join("result.json")).unwrap()).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

#[test]
fn seeked_frame_matches_fk_audio_time_and_screenshot_colours() {
    let Some(exe) = chromium() else { return };
    let (dir, _keep) = out_dir("check");
    let input = ViewInput {
        title: "browser test".into(),
        pairs: vec![
            synth_pair(16.0, 0, "generated"),
            synth_pair(16.0, 1, "other"),
        ],
    };
    let page = dir.join("view.html");
    let report = write_view(&input, &page).unwrap();
    let frame = 200;
    let r = drive(&exe, "check", &page, &dir, &frame.to_string());
    eprintln!(
        "first frame at {:.0} ms, audio ready at {:.0} ms",
        f(&r["ready"]["shown"]),
        f(&r["ready"]["ready"])
    );

    // Seek and audio clock.
    assert_eq!(r["seek"]["frame"].as_u64(), Some(frame as u64));
    let t = frame as f64 / report.fps;
    assert!((f(&r["seek"]["time"]) - t).abs() < 1e-9);
    let audio = r["audio"].as_array().unwrap();
    assert_eq!(audio.len(), 4, "4 distinct speech tracks: {audio:?}");
    for a in audio {
        assert!(
            (f(&a["time"]) - t).abs() < 1e-3,
            "audio at {a} for frame time {t}"
        );
        assert!((f(&a["duration"]) - report.frames as f64 / report.fps).abs() < 0.01);
    }

    // Keyboard: arrows step, 1/2 mute, space plays (the frame moves on) and pauses.
    let k = &r["keys"];
    assert_eq!(k["right"]["frame"].as_u64(), Some(frame as u64 + 1), "{k}");
    assert_eq!(k["left2"]["frame"].as_u64(), Some(frame as u64 - 1), "{k}");
    assert_eq!(k["one"]["muted"], serde_json::json!([true, false]), "{k}");
    assert_eq!(k["two"]["muted"], serde_json::json!([true, true]), "{k}");
    assert_eq!(k["space"]["playing"], Value::Bool(true), "{k}");
    let after = &k["afterHalfSecond"];
    assert_eq!(after["playing"], Value::Bool(false), "{k}");
    assert!(after["frame"].as_u64().unwrap() > frame as u64 + 5, "{k}");

    // Speed 2x: the clock runs at about twice the wall clock (the audio-led correction may
    // bend it a little on a busy machine); playing audio stays within 0.3 s of the motion.
    let sp = &r["speed"];
    assert!((f(&sp["rate"]) - 2.0).abs() < 0.4, "{sp}");
    for a in sp["audio"].as_array().unwrap() {
        assert!((f(&a["time"]) - f(&sp["time"])).abs() < 0.3, "{sp}");
    }

    // Rendered joints against the FK.
    check_joints(&input, &r, frame, report.frames);

    // Screenshot: each colour inside its own box, nowhere else.
    let shot = std::fs::File::open(dir.join("shot.png")).unwrap();
    let mut decoder = png::Decoder::new(std::io::BufReader::new(shot));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    for p in 0..2 {
        for i in 0..2 {
            let colour = COLORS[p][i];
            let bb: Vec<f64> = r["pairs"][p][i]["bbox"]
                .as_array()
                .unwrap()
                .iter()
                .map(f)
                .collect();
            let (mut inside, mut outside) = (0usize, 0usize);
            for y in 0..h {
                for x in 0..w {
                    let px = &buf[(y * w + x) * channels..][..3];
                    let same = px.iter().zip(colour).all(|(a, b)| a.abs_diff(b) <= 2);
                    if !same {
                        continue;
                    }
                    let (xf, yf) = (x as f64 + 0.5, y as f64 + 0.5);
                    let m = 2.0;
                    if xf >= bb[0] - m && xf <= bb[2] + m && yf >= bb[1] - m && yf <= bb[3] + m {
                        inside += 1;
                    } else {
                        outside += 1;
                    }
                }
            }
            eprintln!("pair {p} person {i}: {inside} pixels inside {bb:?}, {outside} outside");
            assert!(
                inside >= 200,
                "pair {p} person {i}: colour {colour:?} drawn on {inside} px"
            );
            assert_eq!(
                outside, 0,
                "pair {p} person {i}: colour {colour:?} outside its box"
            );
        }
    }
}

/// The joints page `r` drew at `frame` equal dyad-data's FK within 1 mm.
fn check_joints(input: &ViewInput, r: &Value, frame: usize, frames: usize) {
    for (p, pair) in input.pairs.iter().enumerate() {
        for (i, person) in pair.persons.iter().enumerate() {
            let want = &padded_positions(&person.motion, frames)[frame];
            let got = r["pairs"][p][i]["joints"].as_array().unwrap();
            assert_eq!(got.len(), want.len());
            let mut worst = 0f64;
            for (g, w) in got.iter().zip(want) {
                let g = [f(&g[0]), f(&g[1]), f(&g[2])];
                let d = ((g[0] - w.x).powi(2) + (g[1] - w.y).powi(2) + (g[2] - w.z).powi(2)).sqrt();
                worst = worst.max(d);
            }
            assert!(
                worst <= 1e-3,
                "pair {p} person {i}: worst joint error {worst} m"
            );
        }
    }
}

/// The same page in headless Firefox (WebDriver BiDi, `tools/view_firefox.mjs`) when
/// `firefox-esr` is installed; otherwise it says so and passes (Firefox is optional).
#[test]
fn firefox_draws_the_same_fk_and_audio_time() {
    let exe = std::env::var_os("DYAD_FIREFOX")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/firefox-esr"));
    if !exe.is_file() || chromium().is_none() {
        eprintln!(
            "skipping the Firefox test: no {} (apt-get install firefox-esr)",
            exe.display()
        );
        return;
    }
    let (dir, _keep) = out_dir("firefox");
    let input = ViewInput {
        title: "firefox test".into(),
        pairs: vec![synth_pair(16.0, 0, "generated")],
    };
    let page = dir.join("view.html");
    let report = write_view(&input, &page).unwrap();
    let frame = 123;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/view_firefox.mjs");
    let res = Command::new("node")
        .arg("--experimental-websocket")
        .arg(script)
        .args([
            page.to_str().unwrap(),
            dir.to_str().unwrap(),
            &frame.to_string(),
        ])
        .env("DYAD_FIREFOX", &exe)
        .output()
        .expect("node runs");
    assert!(
        res.status.success(),
        "firefox driver failed: {}",
        String::from_utf8_lossy(&res.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&res.stdout).trim());
    let r: Value =
        serde_json::from_slice(&std::fs::read(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(r["seek"]["frame"].as_u64(), Some(frame as u64));
    let t = frame as f64 / report.fps;
    for a in r["audio"].as_array().unwrap() {
        assert!(
            (f(&a["time"]) - t).abs() < 1e-3,
            "audio at {a} for frame time {t}"
        );
    }
    check_joints(&input, &r, frame, report.frames);
}

/// Measurements for the report: `cargo test --workspace --test view_browser -- --ignored
/// --nocapture` (via `tools/view_browser_test.sh --bench`).
#[test]
#[ignore = "a measurement: 10-minute synthesis and several browser runs (tools/view_browser_test.sh --bench)"]
fn measure_ten_minute_page_and_one_minute_frame_time() {
    let Some(exe) = chromium() else { return };
    let (dir, _keep) = out_dir("bench");
    let t0 = std::time::Instant::now();
    let long = ViewInput {
        title: "10 minutes".into(),
        pairs: vec![synth_pair(600.0, 0, "synth")],
    };
    let page = dir.join("ten_minutes.html");
    let report = write_view(&long, &page).unwrap();
    eprintln!(
        "10-minute pair: page {:.2} MB (motion {:.2} MB, audio {:.2} MB before base64), built in {:.1} s",
        report.bytes as f64 / 1e6,
        report.motion_bytes as f64 / 1e6,
        report.audio_bytes as f64 / 1e6,
        t0.elapsed().as_secs_f64()
    );
    assert!(report.bytes < 30_000_000);
    let r = drive(&exe, "open", &page, &dir, "3");
    let runs = r["runs"].as_array().unwrap();
    let shown: Vec<f64> = runs.iter().map(|x| f(&x["shown"])).collect();
    let ready: Vec<f64> = runs.iter().map(|x| f(&x["ready"])).collect();
    eprintln!(
        "10-minute page, ms from navigation: script starts {:?}, first frame drawn {shown:?}, audio decoded {ready:?}",
        runs.iter()
            .map(|x| f(&x["scriptStart"]))
            .collect::<Vec<_>>()
    );
    assert!(shown.iter().all(|&ms| ms < 2000.0), "{shown:?}");

    let minute = ViewInput {
        title: "1 minute".into(),
        pairs: vec![synth_pair(60.0, 0, "synth")],
    };
    let page = dir.join("one_minute.html");
    write_view(&minute, &page).unwrap();
    let r = drive(&exe, "play", &page, &dir, "6");
    let p95 = |v: &Value| {
        let mut x: Vec<f64> = v.as_array().unwrap().iter().map(f).collect();
        x.sort_by(f64::total_cmp);
        (x[((x.len() - 1) as f64 * 0.95).round() as usize], x.len())
    };
    let (render, n) = p95(&r["result"]["render"]);
    let (interval, m) = p95(&r["result"]["interval"]);
    eprintln!(
        "1-minute pair, 6 s of playback: p95 render {render:.2} ms over {n} frames, p95 frame interval {interval:.2} ms over {m}"
    );
    assert!(render < 16.0);
}
