//! Writes a generated set to disk in the two real layouts (SPEC 3.3) plus the sidecar.
//!
//! In: a validated [`SynthConfig`] and an output directory. Out, under `<dir>`:
//!
//! ```text
//! interact/bvhs/<date>_<actor>_<scenario>.bvh   30 fps, 65-joint Mixamo rig, plain names, cm,
//! interact/wav/<date>_<actor>_<scenario>.wav    XYZ rotations; roots in one world frame
//!                                               per conversation; 16 kHz mono 16-bit PCM
//! beat/<speaker_id>/<id>_<name>_0_<r>_<r>.bvh   120 fps, BEAT/ZEGGS 75-joint rig (A-pose, cm),
//! beat/<speaker_id>/<id>_<name>_0_<r>_<r>.wav   root Xposition Yposition Zposition Zrotation
//!                                               Yrotation Xrotation, joints ZYX
//! beat/train_test_split.csv                     `id,type` (BEAT's format), if enabled
//! truth/<clip>.bvh                              BEAT clips before retargeting: Mixamo rig,
//!                                               120 fps, cm, XYZ (the ground truth)
//! synth_truth.json                              the sidecar (`truth.rs`)
//! ```
//!
//! The BEAT clips are generated on the Mixamo rig at 120 fps and retargeted onto
//! [`rigs::beat_like`] with the inverted BEAT joint map, so loading them exercises the real
//! retargeting path back. An existing output directory is only reused when it holds a
//! previous synthetic set (`synth_truth.json`): its `interact/`, `beat/`, `truth/` and
//! sidecar are removed first, so no stale clip survives a smaller re-run.

use super::SynthError;
use super::body::BodyRig;
use super::clip::{self, PersonClip, SAMPLE_RATE};
use super::config::SynthConfig;
use super::truth::{self, BeatTruth, ConversationTruth, PersonTruth, SynthTruth, TRUTH_FORMAT};
use crate::rigs;
use dyad_data::bvh;
use dyad_data::retarget::{JointMap, retarget};
use dyad_data::rotation::EulerOrder;
use std::path::{Path, PathBuf};

/// InterAct frame rate.
pub const INTERACT_FPS: f64 = 30.0;
/// BEAT frame rate.
pub const BEAT_FPS: f64 = 120.0;
/// The date all synthetic conversations share.
pub const DATE: &str = "20240101";
/// BEAT's English speakers, in speaker-id order.
const BEAT_NAMES: [&str; 30] = [
    "wayne",
    "scott",
    "solomon",
    "lawrence",
    "stewart",
    "carla",
    "sophie",
    "catherine",
    "miranda",
    "kieks",
    "nidal",
    "zhao",
    "lu",
    "zhang",
    "carlos",
    "jorge",
    "itoi",
    "daiki",
    "jaime",
    "li",
    "ayana",
    "luqi",
    "hailing",
    "kexin",
    "goto",
    "reamey",
    "yingqing",
    "tiffnay",
    "hanieh",
    "katya",
];
pub const SIDECAR: &str = dyad_data::dataset::SYNTH_SIDECAR;

fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> SynthError {
    let path = path.to_path_buf();
    move |source| SynthError::Io {
        action,
        path,
        source,
    }
}

/// Creates `dir`, or clears a previous synthetic set in it.
fn prepare_dir(dir: &Path) -> Result<(), SynthError> {
    if dir.exists() {
        let mut entries = std::fs::read_dir(dir).map_err(io("read", dir))?;
        if entries.next().is_some() {
            if !dir.join(SIDECAR).is_file() {
                return Err(SynthError::NotEmpty {
                    path: dir.to_path_buf(),
                });
            }
            for sub in ["interact", "beat", "truth"] {
                let p = dir.join(sub);
                if p.exists() {
                    std::fs::remove_dir_all(&p).map_err(io("remove", &p))?;
                }
            }
            let p = dir.join(SIDECAR);
            std::fs::remove_file(&p).map_err(io("remove", &p))?;
        }
    }
    for sub in ["interact/bvhs", "interact/wav", "beat", "truth"] {
        let p = dir.join(sub);
        std::fs::create_dir_all(&p).map_err(io("create", &p))?;
    }
    Ok(())
}

fn write_wav(path: &Path, samples: &[f32]) -> Result<(), SynthError> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: SAMPLE_RATE,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let wav = |e: hound::Error| SynthError::Wav {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut w = hound::WavWriter::create(path, spec).map_err(wav)?;
    for &s in samples {
        w.write_sample((s.clamp(-1.0, 1.0) * 32767.0).round() as i16)
            .map_err(wav)?;
    }
    w.finalize().map_err(wav)
}

/// Relative path with `/` separators.
fn rel(parts: &[&str]) -> String {
    parts.join("/")
}

fn write_person(
    dir: &Path,
    bvh_rel: &str,
    wav_rel: &str,
    person: &PersonClip,
    order: EulerOrder,
) -> Result<(), SynthError> {
    bvh::write(&dir.join(bvh_rel), &person.motion.to_bvh(order, 100.0))?;
    write_wav(&dir.join(wav_rel), &person.audio)
}

/// BEAT clip `k`: (speaker id, name, recording index).
fn beat_id(cfg: &SynthConfig, k: usize) -> (usize, &'static str, usize) {
    let speakers = cfg.beat_speakers.min(cfg.beat_clips).max(1);
    let speaker = k % speakers;
    (speaker + 1, BEAT_NAMES[speaker], k / speakers + 1)
}

/// The last 20 % of the BEAT clips (at least one when there are two or more) are `test`.
fn beat_split(cfg: &SynthConfig, k: usize) -> &'static str {
    let n = cfg.beat_clips;
    let test = if n >= 2 {
        ((n as f64) * 0.2).round().max(1.0) as usize
    } else {
        0
    };
    if k >= n - test { "test" } else { "train" }
}

/// Generates the whole set described by `cfg` into `dir`; `progress` gets one line per clip.
/// Returns the sidecar that was written.
pub fn generate(
    cfg: &SynthConfig,
    dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<SynthTruth, SynthError> {
    cfg.validate()?;
    prepare_dir(dir)?;
    let body = BodyRig::mixamo();
    let mut conversations = Vec::with_capacity(cfg.pairs);
    for i in 0..cfg.pairs {
        let c = clip::conversation(cfg, &body, i, INTERACT_FPS)?;
        let scenario = format!("s{:03}", i + 1);
        // Two distinct actors, drawn deterministically from the pool.
        let mut pick = super::stream(cfg.seed, 7, i as u64, 0);
        let a = rand::RngExt::random_range(&mut pick, 0..cfg.actors);
        let b = (a + rand::RngExt::random_range(&mut pick, 1..cfg.actors)) % cfg.actors;
        let mut persons = Vec::with_capacity(2);
        for (p, actor) in [(0, a), (1, b)] {
            let actor = format!("A{:02}", actor + 1);
            let stem = format!("{DATE}_{actor}_{scenario}");
            let (bvh_rel, wav_rel) = (
                rel(&["interact", "bvhs", &format!("{stem}.bvh")]),
                rel(&["interact", "wav", &format!("{stem}.wav")]),
            );
            write_person(dir, &bvh_rel, &wav_rel, &c.persons[p], EulerOrder::XYZ)?;
            persons.push(PersonTruth::new(
                &actor,
                bvh_rel,
                wav_rel,
                &c.persons[p].script,
            ));
        }
        let events = c
            .interactions
            .events
            .iter()
            .map(|(e, m)| truth::event(e.kind, e.span, e.contact, *m))
            .collect();
        let name = format!("{DATE}_{scenario}");
        progress(&format!(
            "interact {name}: {} + {}, {:.1} s",
            persons[0].actor, persons[1].actor, cfg.seconds
        ));
        conversations.push(ConversationTruth {
            name,
            date: DATE.to_string(),
            scenario,
            fps: INTERACT_FPS,
            frames: c.persons[0].motion.num_frames(),
            seconds: c.persons[0].motion.duration(),
            persons,
            phases: truth::phases(&c.scene),
            events,
        });
    }

    let beat_rig = rigs::beat_like().scaled(0.01);
    let map = JointMap::beat().inverted();
    let mut beat = Vec::with_capacity(cfg.beat_clips);
    for k in 0..cfg.beat_clips {
        let m = clip::monologue(cfg, &body, k, BEAT_FPS)?;
        let (speaker_id, name, r) = beat_id(cfg, k);
        let stem = format!("{speaker_id}_{name}_0_{r}_{r}");
        let folder = speaker_id.to_string();
        std::fs::create_dir_all(dir.join("beat").join(&folder))
            .map_err(io("create", &dir.join("beat").join(&folder)))?;
        let truth_rel = rel(&["truth", &format!("{stem}.bvh")]);
        bvh::write(
            &dir.join(&truth_rel),
            &m.person.motion.to_bvh(EulerOrder::XYZ, 100.0),
        )?;
        let on_beat = retarget(&m.person.motion, &map, &beat_rig)?.motion;
        let retargeted = PersonClip {
            motion: on_beat,
            audio: m.person.audio,
            script: m.person.script,
        };
        let (bvh_rel, wav_rel) = (
            rel(&["beat", &folder, &format!("{stem}.bvh")]),
            rel(&["beat", &folder, &format!("{stem}.wav")]),
        );
        write_person(dir, &bvh_rel, &wav_rel, &retargeted, EulerOrder::ZYX)?;
        progress(&format!("beat {stem}: {:.1} s", cfg.beat_seconds));
        beat.push(BeatTruth {
            clip: stem,
            speaker_id,
            name: name.to_string(),
            split: beat_split(cfg, k).to_string(),
            fps: BEAT_FPS,
            frames: retargeted.motion.num_frames(),
            seconds: retargeted.motion.duration(),
            person: PersonTruth::new(name, bvh_rel, wav_rel, &retargeted.script),
            truth_bvh: truth_rel,
        });
    }
    if cfg.beat_split_csv && !beat.is_empty() {
        let mut csv = String::from("id,type\n");
        for b in &beat {
            csv.push_str(&format!("{},{}\n", b.clip, b.split));
        }
        let p = dir.join("beat").join("train_test_split.csv");
        std::fs::write(&p, csv).map_err(io("write", &p))?;
    }
    let truth = SynthTruth {
        format: TRUTH_FORMAT,
        generator: crate::GENERATOR_VERSION,
        config: cfg.clone(),
        conversations,
        beat,
    };
    let p: PathBuf = dir.join(SIDECAR);
    std::fs::write(&p, truth.to_json()).map_err(io("write", &p))?;
    Ok(truth)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beat_names_and_split_follow_the_layout() {
        let cfg = SynthConfig {
            beat_clips: 5,
            beat_speakers: 2,
            ..Default::default()
        };
        assert_eq!(beat_id(&cfg, 0), (1, "wayne", 1));
        assert_eq!(beat_id(&cfg, 1), (2, "scott", 1));
        assert_eq!(beat_id(&cfg, 4), (1, "wayne", 3));
        let splits: Vec<&str> = (0..5).map(|k| beat_split(&cfg, k)).collect();
        assert_eq!(splits, ["train", "train", "train", "train", "test"]);
    }

    #[test]
    fn a_foreign_non_empty_directory_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("notes.txt"), "mine").unwrap();
        let err = prepare_dir(dir.path()).unwrap_err();
        assert!(matches!(err, SynthError::NotEmpty { .. }), "{err}");
        assert!(dir.path().join("notes.txt").exists());
    }
}
