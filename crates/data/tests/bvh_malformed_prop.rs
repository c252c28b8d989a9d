//! Mutated, truncated and garbage BVH input never panics; what is rejected is rejected with a
//! line number inside the text, and damage that cannot be valid BVH is always rejected.

mod common;

use common::SAMPLE;
use dyad_data::bvh;
use proptest::prelude::*;

/// Parses `text`; on error, checks the line number points into the text. Returns whether it
/// parsed.
fn parse_checked(text: &str) -> Result<bool, TestCaseError> {
    match bvh::parse(text) {
        Ok(b) => {
            // Whatever the reader accepts obeys the invariants and can be written back.
            prop_assert!(
                b.validate().is_ok(),
                "accepted but invalid: {:?}",
                b.validate()
            );
            prop_assert!(bvh::parse(&bvh::to_string(&b)).is_ok());
            Ok(true)
        }
        Err(e) => {
            let lines = text.split('\n').count().max(1);
            let line = e.line();
            prop_assert!(
                line.is_some_and(|l| (1..=lines).contains(&l)),
                "error without a line in 1..={}: {}",
                lines,
                e
            );
            Ok(false)
        }
    }
}

/// Texts to mutate: the sample and, when present, the Mixamo reference file.
fn bases() -> Vec<String> {
    let mut texts = vec![SAMPLE.to_string()];
    if let Some(path) = common::mixamo_reference() {
        texts.push(std::fs::read_to_string(path).unwrap());
    }
    texts
}

/// Every line of a BVH file carries meaning except blank lines and `CHANNELS 0` (a missing
/// CHANNELS line also means no channels), so deleting any other line must be an error.
#[test]
fn deleting_any_meaningful_line_is_an_error_with_its_line() {
    for base in bases() {
        let lines: Vec<&str> = base.split('\n').collect();
        for (k, line) in lines.iter().enumerate() {
            let t = line.trim();
            if t.is_empty() || t == "CHANNELS 0" {
                continue;
            }
            let mut kept = lines.clone();
            kept.remove(k);
            let text = kept.join("\n");
            let err = bvh::parse(&text)
                .expect_err(&format!("deleting line {} ({t:?}) was accepted", k + 1));
            let at = err.line().expect("parse errors carry a line");
            assert!(
                at >= 1 && at <= kept.len(),
                "line {at} out of range for {err}"
            );
        }
    }
}

/// Cutting the file anywhere before the start of its last frame line loses at least a
/// frame, so it must be an error.
#[test]
fn truncating_before_the_last_frame_is_always_an_error() {
    let last_frame = SAMPLE.trim_end().rfind('\n').unwrap() + 1;
    for cut in 0..last_frame {
        if let Some(text) = SAMPLE.get(..cut) {
            let err = bvh::parse(text).expect_err(&format!("cut at byte {cut} was accepted"));
            assert!(err.line().is_some(), "{err}");
        }
    }
}

const VOCABULARY: &[&str] = &[
    "{",
    "}",
    "ROOT",
    "JOINT",
    "OFFSET",
    "CHANNELS",
    "End",
    "Site",
    "MOTION",
    "Frames:",
    "Frame",
    "Time:",
    "0",
    "1",
    "3",
    "6",
    "-2.5E+01",
    "1e-5",
    "nan",
    "inf",
    "Xposition",
    "Zrotation",
    "Yrotation",
    "mixamorig:Hips",
    "\n",
    "\n",
    "\r\n",
    "\t",
    ":",
    "999999999999",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn truncated_files_never_panic(cut in any::<prop::sample::Index>()) {
        let text = SAMPLE.get(..cut.index(SAMPLE.len() + 1)).unwrap_or(SAMPLE);
        parse_checked(text)?;
    }

    #[test]
    fn replaced_tokens_never_panic(
        which in any::<prop::sample::Index>(),
        word in prop_oneof![prop::sample::select(VOCABULARY).prop_map(String::from), "\\PC{0,6}"],
    ) {
        let tokens: Vec<(usize, &str)> = SAMPLE.match_indices(|c: char| !c.is_whitespace()).collect();
        // Token starts are characters preceded by whitespace (or the start).
        let starts: Vec<usize> = tokens.iter().map(|&(i, _)| i)
            .filter(|&i| i == 0 || SAMPLE[..i].ends_with(char::is_whitespace)).collect();
        let start = starts[which.index(starts.len())];
        let end = SAMPLE[start..].find(char::is_whitespace).map_or(SAMPLE.len(), |n| start + n);
        let text = format!("{}{}{}", &SAMPLE[..start], word, &SAMPLE[end..]);
        parse_checked(&text)?;
    }

    #[test]
    fn inserted_bytes_never_panic(at in any::<prop::sample::Index>(), junk in prop::collection::vec(any::<u8>(), 1..16)) {
        let mut bytes = SAMPLE.as_bytes().to_vec();
        let i = at.index(bytes.len() + 1);
        bytes.splice(i..i, junk);
        parse_checked(&String::from_utf8_lossy(&bytes))?;
    }

    #[test]
    fn token_soup_never_panics(words in prop::collection::vec(prop::sample::select(VOCABULARY), 0..80)) {
        let text = format!("HIERARCHY\nROOT r\n{{\nOFFSET 0 0 0\n{}", words.join(" "));
        parse_checked(&text)?;
    }

    #[test]
    fn arbitrary_text_is_rejected(text in "\\PC{0,200}") {
        prop_assume!(!text.trim_start().to_ascii_uppercase().starts_with("HIERARCHY"));
        prop_assert!(!parse_checked(&text)?);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Raw bytes through `read`: invalid UTF-8 is an error with a line and the path.
    #[test]
    fn garbage_files_are_errors_naming_the_file(at in any::<prop::sample::Index>(), junk in prop::collection::vec(128u8..=255, 1..8)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("garbage.bvh");
        let mut bytes = SAMPLE.as_bytes().to_vec();
        let i = at.index(bytes.len() + 1);
        bytes.splice(i..i, junk);
        std::fs::write(&path, &bytes).unwrap();
        match bvh::read(&path) {
            Ok(_) => prop_assert!(std::str::from_utf8(&bytes).is_ok(), "invalid UTF-8 accepted"),
            Err(e) => {
                prop_assert!(e.to_string().contains("garbage.bvh"), "{}", e);
                prop_assert!(e.line().is_some(), "{}", e);
            }
        }
    }
}
