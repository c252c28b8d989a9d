//! Fixtures shared by the page tests: synthetic pairs from `dyad_synth` and a reader
//! that takes a page apart again (header JSON, blobs).

#![allow(dead_code)]

use dyad_synth::SynthConfig;
use dyad_synth::body::BodyRig;
use dyad_synth::clip::{SAMPLE_RATE, conversation};
use dyad_view::encode::unbase64;
use dyad_view::{Audio, PairInput, PersonInput};

/// Synthetic conversation `index` of `seconds` (at least 16) at 30 fps, with its speech.
pub fn synth_pair(seconds: f64, index: usize, label: &str) -> PairInput {
    let cfg = SynthConfig {
        seconds,
        ..SynthConfig::default()
    };
    let conv = conversation(&cfg, &BodyRig::mixamo(), index, 30.0).expect("synth conversation");
    let [a, b] = conv.persons;
    let person = |name: &str, c: dyad_synth::clip::PersonClip| PersonInput {
        name: name.into(),
        motion: c.motion,
        audio: Some(Audio {
            samples: c.audio,
            sample_rate: SAMPLE_RATE,
        }),
    };
    PairInput {
        label: label.into(),
        persons: [person("A", a), person("B", b)],
    }
}

/// A page taken apart: the JSON header and every blob's bytes.
pub struct Page {
    pub meta: serde_json::Value,
    pub blobs: Vec<Vec<u8>>,
}

fn between<'a>(s: &'a str, open: &str, close: &str) -> Option<(&'a str, &'a str)> {
    let start = s.find(open)? + open.len();
    let end = start + s[start..].find(close)?;
    Some((&s[start..end], &s[end + close.len()..]))
}

pub fn parse_page(html: &str) -> Page {
    let (json, _) = between(
        html,
        "<script type=\"application/json\" id=\"dyad-meta\">",
        "</script>",
    )
    .expect("the page has a header");
    let meta: serde_json::Value = serde_json::from_str(&json.replace("<\\/", "</")).unwrap();
    let mut blobs = Vec::new();
    let mut rest = html;
    while let Some((b, r)) = between(
        rest,
        &format!(
            "<script type=\"application/octet-stream\" id=\"dyad-blob-{}\">",
            blobs.len()
        ),
        "</script>",
    ) {
        blobs.push(unbase64(b).expect("blobs are base64"));
        rest = r;
    }
    Page { meta, blobs }
}
