//! `dyad view` end to end on a `dyad synth` conversation: a generate-style folder and two BVH
//! files with `--audio` become one page; `--compare` adds a second pair; a BVH that cannot be
//! read, a missing audio file and a folder without pairs give one clear line each; audio
//! shorter than the motion and a missing WAV in a folder are one warning line each.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{dyad_output, fixtures, wavs};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `dyad synth` one 16 s conversation and one 2 s BEAT clip; returns the conversation's two
/// (bvh, wav) pairs and the BEAT wav.
fn synth(dir: &Path) -> ([(PathBuf, PathBuf); 2], PathBuf) {
    let set = dir.join("set");
    fixtures::synth(
        &set,
        &[
            "--pairs",
            "1",
            "--seconds",
            "16",
            "--beat-clips",
            "1",
            "--beat-seconds",
            "2",
        ],
    );
    let mut bvhs: Vec<PathBuf> = std::fs::read_dir(set.join("interact/bvhs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    bvhs.sort();
    assert_eq!(bvhs.len(), 2);
    let wav = |b: &Path| {
        set.join("interact/wav")
            .join(b.file_name().unwrap())
            .with_extension("wav")
    };
    let beat_wav = wavs(&set.join("beat")).remove(0);
    (
        [
            (bvhs[0].clone(), wav(&bvhs[0])),
            (bvhs[1].clone(), wav(&bvhs[1])),
        ],
        beat_wav,
    )
}

/// The layout `dyad generate` writes: `<name>.a.bvh`, `<name>.b.bvh`, `<name>.a.wav`, ...
fn generate_folder(dir: &Path, persons: &[(PathBuf, PathBuf); 2], with_b_wav: bool) {
    std::fs::create_dir_all(dir).unwrap();
    for ((bvh, wav), side) in persons.iter().zip(["a", "b"]) {
        std::fs::copy(bvh, dir.join(format!("talk.{side}.bvh"))).unwrap();
        if side == "a" || with_b_wav {
            std::fs::copy(wav, dir.join(format!("talk.{side}.wav"))).unwrap();
        }
    }
    std::fs::write(dir.join("timing.json"), "{}").unwrap();
}

fn lines(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn view_writes_one_offline_page_from_folders_and_files_and_reports_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let (persons, beat_wav) = synth(tmp.path());

    // A generate-style folder, compared with a second one that lacks B's audio.
    let (gen_dir, gt_dir) = (tmp.path().join("gen"), tmp.path().join("gt"));
    generate_folder(&gen_dir, &persons, true);
    generate_folder(&gt_dir, &persons, false);
    let page = tmp.path().join("out/view.html");
    let res = dyad_output(&["view", s(&gen_dir), "--compare", s(&gt_dir), "-o", s(&page)]);
    let err = lines(&res);
    assert!(res.status.success(), "{err:?}");
    let warnings: Vec<&String> = err.iter().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(warnings.len(), 1, "{err:?}");
    assert!(
        warnings[0].contains("talk.b.wav: no audio file; person B is silent"),
        "{err:?}"
    );
    assert!(err.last().unwrap().contains("480 frames"), "{err:?}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("\"label\":\"gt\""));
    assert!(!html.contains("https://"));

    // Two BVH files of the InterAct layout with their audio; A's audio is too short.
    let page2 = tmp.path().join("two.html");
    let (a, b) = (&persons[0], &persons[1]);
    let res = dyad_output(&[
        "view",
        s(&a.0),
        s(&b.0),
        "--audio",
        s(&beat_wav),
        s(&b.1),
        "-o",
        s(&page2),
    ]);
    let err = lines(&res);
    assert!(res.status.success(), "{err:?}");
    let w: Vec<&String> = err.iter().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(w.len(), 1, "{err:?}");
    assert!(
        w[0].contains("motion is 480 frames (16.00 s) but its audio 2.00 s; padding the shorter"),
        "{err:?}"
    );
    assert!(page2.is_file());

    // Bad input: one line each, naming the file, and nothing written.
    let bad = tmp.path().join("broken.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n").unwrap();
    let page3 = tmp.path().join("never.html");
    let res = dyad_output(&["view", s(&bad), s(&b.0), "-o", s(&page3)]);
    let err = lines(&res);
    assert!(!res.status.success());
    assert_eq!(err.len(), 1, "{err:?}");
    assert!(
        err[0].starts_with("error:") && err[0].contains("broken.bvh"),
        "{err:?}"
    );

    let missing = tmp.path().join("nope.wav");
    let res = dyad_output(&[
        "view",
        s(&a.0),
        s(&b.0),
        "--audio",
        s(&a.1),
        s(&missing),
        "-o",
        s(&page3),
    ]);
    let err = lines(&res);
    assert!(!res.status.success());
    assert_eq!(err.len(), 1, "{err:?}");
    assert!(err[0].contains("nope.wav does not exist"), "{err:?}");

    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let res = dyad_output(&["view", s(&empty), "-o", s(&page3)]);
    let err = lines(&res);
    assert_eq!(err.len(), 1, "{err:?}");
    assert!(
        err[0].contains("no pair of <name>.a.bvh and <name>.b.bvh"),
        "{err:?}"
    );
    assert!(!page3.exists());
}
