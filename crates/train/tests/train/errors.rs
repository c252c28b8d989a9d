//! Bad input stops with one clear line: a missing dataset, a NaN in the data (the step and
//! the term named, the last good checkpoint kept).

use dyad_train::checkpoint;
use dyad_train::{Silent, TrainError, TrainOptions, train};

use crate::common::{cache, tiny};

#[test]
fn a_missing_dataset_names_the_source_and_what_to_do() {
    let (cfg, source) = tiny(&["data.sources.1.path=\"/nonexistent/cache\""]);
    let dir = tempfile::tempdir().unwrap();
    let err = train(
        &cfg,
        &source,
        &TrainOptions::new(dir.path().join("r")),
        &mut Silent,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("`singles`")
            && err.contains("/nonexistent/cache")
            && err.contains("dyad prepare"),
        "{err}"
    );
    assert!(!err.contains('\n'));
    assert!(
        !dir.path().join("r").exists(),
        "nothing is written for a run that cannot start"
    );
}

#[test]
fn a_nan_in_the_data_stops_with_the_step_and_term_and_keeps_the_checkpoint() {
    // A copy of the cache where one two-person training clip has NaN motion in 10 frames in
    // the middle for person A: only the few windows that reach them carry the NaN, so training runs
    // (and checkpoints) a while before one is drawn.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("cache");
    copy_dir(cache(), &copy);
    let header: serde_json::Value =
        serde_json::from_slice(&std::fs::read(copy.join("cache.json")).unwrap()).unwrap();
    let clip = header["clips"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["persons"] == 2 && c["split"] == "train")
        .expect("a two-person training clip");
    let path = copy.join(clip["file"].as_str().unwrap());
    let mut bytes = std::fs::read(&path).unwrap();
    let frames = clip["frames"].as_u64().unwrap() as usize;
    let row = dyad_data::layout::MOTION_DIM * 4;
    let header_len = bytes.len()
        - 2 * frames
            * (dyad_data::layout::MOTION_DIM
                + dyad_data::layout::SPEECH_DIM
                + dyad_data::layout::TRAJ_DIM)
            * 4;
    for chunk in bytes[header_len + (frames / 2) * row..header_len + (frames / 2 + 10) * row]
        .chunks_exact_mut(4)
    {
        chunk.copy_from_slice(&f32::NAN.to_le_bytes());
    }
    std::fs::write(&path, bytes).unwrap();
    let p = format!("{:?}", copy.display().to_string());
    let (cfg, source) = tiny(&[
        &format!("data.sources.0.path={p}"),
        "train.batch_size=2",
        "train.max_steps=300",
        "train.checkpoint_every=2",
        "train.validate_every=1000",
    ]);
    let run = dir.path().join("run");
    let err = train(&cfg, &source, &TrainOptions::new(&run), &mut Silent).unwrap_err();
    let TrainError::NonFinite {
        step,
        ref what,
        ref last_good,
        ..
    } = err
    else {
        panic!("expected a NaN error, got {err}")
    };
    let text = err.to_string();
    assert!(what.contains("motion loss term"), "{text}");
    assert!(text.contains(&format!("step {step}")), "{text}");
    assert!(
        step > 1,
        "the seeded data order reaches the NaN after a few clean steps ({text})"
    );
    let ck = checkpoint::latest(&run)
        .0
        .expect("the last good checkpoint stays");
    assert_eq!(ck.state.step, step - 1);
    assert!(
        last_good.contains(&checkpoint::step_name(step - 1)),
        "{text}"
    );
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}
