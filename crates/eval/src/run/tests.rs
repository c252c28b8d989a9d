use super::*;

use crate::positions::{JointPositions, PersonSample};
use dyad_data::fk::forward_kinematics_rest;
use dyad_data::rotation::Vec3;

/// 4 s of the rest pose with every third joint swaying along x (amplitude `amp`, phase
/// `phase`): a pose change, not only a translation.
fn person(rig: &Skeleton, amp: f64, phase: f64) -> PersonSample {
    let rest = forward_kinematics_rest(rig).positions;
    let frames: Vec<Vec<Vec3>> = (0..120)
        .map(|f| {
            let dx = amp * (f as f64 * 0.2 + phase).sin();
            rest.iter()
                .enumerate()
                .map(|(j, p)| match j % 3 {
                    0 => *p + Vec3::new(dx, 0.0, 0.0),
                    _ => *p,
                })
                .collect()
        })
        .collect();
    PersonSample {
        positions: JointPositions::from_frames(rig.len(), 30.0, &frames),
        audio_beats: vec![10, 40, 70],
        voice: vec![false; 120],
    }
}

#[test]
fn interaction_quality_metrics_read_only_the_generated_person() {
    let rig = Skeleton::mixamo();
    let clip = |name: &str, a: PersonSample, b: PersonSample| ClipSample {
        name: name.into(),
        persons: vec![a, b],
    };
    // A is generated and equals the reference A; B (the partner) differs.
    let reference = [clip(
        "c-gen-a",
        person(&rig, 0.05, 0.0),
        person(&rig, 0.05, 1.0),
    )];
    let generated = [clip(
        "c-gen-a",
        person(&rig, 0.05, 0.0),
        person(&rig, 0.30, 2.0),
    )];
    let inter = score_task(&rig, &reference, &generated, EvalTask::Interaction);
    let both = score_task(&rig, &reference, &generated, EvalTask::TwoPerson);
    let fpd = |s: &Scores| s.value(Metric::Fpd).unwrap();
    assert!(fpd(&inter).abs() < 1e-6, "{}", fpd(&inter));
    assert!(fpd(&both) > 1e-3, "{}", fpd(&both));
    // The interaction metrics still read the pair.
    assert_eq!(inter.value(Metric::Fdd), both.value(Metric::Fdd));
    assert_eq!(inter.clips[0].persons, 2);
}

#[test]
fn interaction_units_name_the_generated_person() {
    assert_eq!(generated_person("c01-gen-a"), Some(0));
    assert_eq!(generated_person("c01-gen-b"), Some(1));
    assert_eq!(generated_person("c01"), None);
}
