//! A page's contents, read back in Rust: the embedded motion decodes to dyad-data's FK within
//! half a millimetre, the audio to the speech, the flags to the speech activity and foot
//! contacts; mismatched lengths are warned about and padded; the page names no network
//! resource.

mod common;

use common::{parse_page, synth_pair};
use dyad_data::audio::resample::PIPELINE_RATE;
use dyad_data::dataset::contacts::foot_contacts;
use dyad_data::motion::Motion;
use dyad_data::skeleton::Skeleton;
use dyad_view::encode::{decode_positions, gunzip};
use dyad_view::page::padded_positions;
use dyad_view::speech::speech_activity;
use dyad_view::{Audio, PairInput, PersonInput, ViewInput, adpcm, render};

fn person(meta: &serde_json::Value, pair: usize, i: usize) -> &serde_json::Value {
    &meta["pairs"][pair]["persons"][i]
}

#[test]
fn embedded_motion_is_the_fk_within_half_a_millimetre_and_flags_match_the_features() {
    let pair = synth_pair(16.0, 0, "synth");
    let input = ViewInput {
        title: "t".into(),
        pairs: vec![pair.clone()],
    };
    let (html, report) = render(&input).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    let page = parse_page(&html);
    let frames = page.meta["frames"].as_u64().unwrap() as usize;
    assert_eq!(frames, 480);
    assert_eq!(report.frames, 480);
    for (i, p) in pair.persons.iter().enumerate() {
        let pm = person(&page.meta, 0, i);
        let joints = pm["joints"].as_array().unwrap().len();
        assert_eq!(joints, 65);
        let blob = &page.blobs[pm["motion"].as_u64().unwrap() as usize];
        let got = decode_positions(blob, frames, joints).unwrap();
        let want = padded_positions(&p.motion, frames);
        let mut worst = 0f64;
        for (a, b) in got.iter().flatten().zip(want.iter().flatten()) {
            worst = worst.max((*a - *b).norm());
        }
        assert!(worst <= 0.5e-3 * 3f64.sqrt(), "worst error {worst} m");

        let flags = gunzip(&page.blobs[pm["flags"].as_u64().unwrap() as usize]).unwrap();
        assert_eq!(flags.len(), frames);
        let audio = p.audio.as_ref().unwrap();
        let activity = speech_activity(&audio.samples, audio.sample_rate, 30, frames).unwrap();
        let contacts = foot_contacts(p.motion.skeleton(), &want);
        for (f, (&flag, contact)) in flags.iter().zip(&contacts).enumerate() {
            assert_eq!(flag & 1 == 1, activity.speaking[f], "speaking at frame {f}");
            assert_eq!((flag >> 1) & 1 == 1, contact[0] > 0.5, "left contact {f}");
            assert_eq!((flag >> 2) & 1 == 1, contact[1] > 0.5, "right contact {f}");
        }
        // Speech of a synthetic conversation: each person speaks some of the time, not all.
        let speaking = activity.speaking.iter().filter(|&&s| s).count();
        assert!(
            speaking > frames / 10 && speaking < frames,
            "{speaking} of {frames}"
        );

        let samples = pm["audio_samples"].as_u64().unwrap() as usize;
        assert_eq!(samples, frames * PIPELINE_RATE as usize / 30);
        let pcm = adpcm::decode(&page.blobs[pm["audio"].as_u64().unwrap() as usize], samples);
        let want = adpcm::to_i16(&audio.samples);
        let (mut sig, mut err) = (0f64, 0f64);
        for (a, b) in want.iter().zip(&pcm) {
            sig += f64::from(*a).powi(2);
            err += (f64::from(*a) - f64::from(*b)).powi(2);
        }
        assert!(10.0 * (sig / err).log10() > 15.0, "speech survives ADPCM");
    }
    // Offline: the page names no network resource and loads no script from elsewhere.
    for needle in [
        "http://",
        "https://",
        "<script src",
        "<link",
        "@import",
        "//cdn",
    ] {
        assert!(!html.contains(needle), "page contains {needle}");
    }
    assert!(html.contains("DecompressionStream"));
}

#[test]
fn mismatched_audio_is_warned_and_the_shorter_padded() {
    let rig = Skeleton::mixamo();
    let long_audio = Audio {
        samples: vec![0.1; 3 * 16_000],
        sample_rate: 16_000,
    };
    let input = ViewInput {
        title: "t".into(),
        pairs: vec![PairInput {
            label: "p".into(),
            persons: [
                PersonInput {
                    name: "A".into(),
                    motion: Motion::rest(rig.clone(), 30.0, 30).unwrap(),
                    audio: Some(long_audio),
                },
                PersonInput {
                    name: "B".into(),
                    motion: Motion::rest(rig, 30.0, 60).unwrap(),
                    audio: None,
                },
            ],
        }],
    };
    let (html, report) = render(&input).unwrap();
    assert_eq!(
        report.frames, 90,
        "the longest track (3 s of audio) sets the timeline"
    );
    assert_eq!(report.warnings.len(), 2, "{:?}", report.warnings);
    assert!(
        report.warnings[0].contains("A: motion is 30 frames (1.00 s) but its audio 3.00 s"),
        "{}",
        report.warnings[0]
    );
    assert!(report.warnings[1].contains("B: motion is 60 frames, the page 90"));
    let page = parse_page(&html);
    let pm = person(&page.meta, 0, 1);
    assert!(pm["audio"].is_null());
    let got =
        decode_positions(&page.blobs[pm["motion"].as_u64().unwrap() as usize], 90, 65).unwrap();
    assert!((got[89][0] - got[59][0]).norm() < 1e-12, "held last pose");
}

#[test]
fn the_same_speech_in_both_pairs_is_stored_once_and_colours_differ() {
    let a = synth_pair(16.0, 0, "generated");
    let mut b = a.clone();
    b.label = "ground truth".into();
    let input = ViewInput {
        title: "t".into(),
        pairs: vec![a, b],
    };
    let (html, report) = render(&input).unwrap();
    let page = parse_page(&html);
    assert_eq!(
        person(&page.meta, 0, 0)["audio"],
        person(&page.meta, 1, 0)["audio"]
    );
    assert_ne!(
        person(&page.meta, 0, 0)["audio"],
        person(&page.meta, 0, 1)["audio"]
    );
    // 4 motion + 4 flag blobs + 2 distinct audio tracks.
    assert_eq!(page.blobs.len(), 10);
    let colours: std::collections::BTreeSet<String> = (0..2)
        .flat_map(|p| (0..2).map(move |i| (p, i)))
        .map(|(p, i)| person(&page.meta, p, i)["color"].to_string())
        .collect();
    assert_eq!(colours.len(), 4);
    assert!(report.audio_bytes <= 2 * 480 * 16_000 / 30 / 2 + 2);
}

#[test]
fn bad_pair_counts_and_empty_input_are_errors() {
    let input = ViewInput {
        title: "t".into(),
        pairs: vec![],
    };
    assert_eq!(
        render(&input).unwrap_err().to_string(),
        "a page shows 1 or 2 pairs, got 0"
    );
    let rig = Skeleton::mixamo();
    let p = |n: &str| PersonInput {
        name: n.into(),
        motion: Motion::rest(rig.clone(), 30.0, 0).unwrap(),
        audio: None,
    };
    let input = ViewInput {
        title: "t".into(),
        pairs: vec![PairInput {
            label: "p".into(),
            persons: [p("A"), p("B")],
        }],
    };
    assert!(
        render(&input)
            .unwrap_err()
            .to_string()
            .contains("nothing to show")
    );
}
