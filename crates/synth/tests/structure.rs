//! The synthetic conversations carry the structure SPEC 3.3 promises, measured from the
//! written files (BVH reader + FK, WAV reader) against the sidecar's script:
//! beat strokes on the speaker's own syllable onsets, hands meeting in every handshake and
//! high-five, feet planted on the floor while standing, audio onsets where the script says.

use dyad_data::bvh;
use dyad_data::motion::Motion;
use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Side;
use dyad_synth::scene::PhaseKind;
use dyad_synth::truth::PhaseTruth;
use dyad_synth::{ConversationTruth, InteractionKind, SynthConfig, SynthTruth, generate};
use std::path::Path;
use std::sync::OnceLock;

struct Set {
    dir: tempfile::TempDir,
    truth: SynthTruth,
}

/// Four 24 s conversations, generated once for all tests of this file.
fn set() -> &'static Set {
    static SET: OnceLock<Set> = OnceLock::new();
    SET.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg = SynthConfig {
            seed: 21,
            pairs: 4,
            seconds: 24.0,
            beat_clips: 0,
            ..SynthConfig::default()
        };
        let truth = generate(&cfg, dir.path(), &mut |_| {}).unwrap();
        Set { dir, truth }
    })
}

fn load(dir: &Path, rel: &str) -> Motion {
    Motion::from_bvh(&bvh::read(&dir.join(rel)).unwrap(), 0.01).unwrap()
}

/// World positions `[frame][joint]` of both persons of a conversation.
fn positions(c: &ConversationTruth) -> [Vec<Vec<Vec3>>; 2] {
    let d = set().dir.path();
    [
        load(d, &c.persons[0].bvh).world_positions(),
        load(d, &c.persons[1].bvh).world_positions(),
    ]
}

fn phase_at(phases: &[PhaseTruth], t: f64) -> PhaseKind {
    phases
        .iter()
        .find(|p| p.start <= t && t < p.end)
        .map_or(phases.last().unwrap().kind, |p| p.kind)
}

/// Whether `t` lies inside a standing phase, at least `margin` seconds from a moving one.
fn settled(phases: &[PhaseTruth], t: f64, margin: f64) -> bool {
    [t - margin, t, t + margin].iter().all(|&x| {
        matches!(
            phase_at(phases, x.clamp(0.0, 1e9)),
            PhaseKind::Stand | PhaseKind::Face
        )
    })
}

fn nearest(times: &[f64], t: f64) -> f64 {
    times
        .iter()
        .map(|x| (x - t).abs())
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn speaker_wrist_speed_minima_fall_on_own_syllable_onsets() {
    let fps = 30.0;
    let (mut minima, mut near_own, mut near_partner) = (0usize, 0usize, 0usize);
    for c in &set().truth.conversations {
        let rig = load(set().dir.path(), &c.persons[0].bvh).skeleton().clone();
        let pos = positions(c);
        for (p, pos) in pos.iter().enumerate() {
            let own = &c.persons[p].syllable_onsets;
            let partner = &c.persons[1 - p].syllable_onsets;
            for &wrist in &rig.hands() {
                // Hands an interaction drives (a wave: the right hand) are not gesturing then.
                let driven = |e: &&dyad_synth::EventTruth| {
                    let name = rig.name(wrist);
                    if e.kind == InteractionKind::Wave {
                        name == "RightHand"
                    } else {
                        e.hands[p].iter().any(|h| h == name)
                    }
                };
                let n = pos.len();
                let speed: Vec<f64> = (0..n)
                    .map(|f| {
                        if f == 0 || f + 1 == n {
                            0.0
                        } else {
                            (pos[f + 1][wrist] - pos[f - 1][wrist]).norm() * fps / 2.0
                        }
                    })
                    .collect();
                for f in 4..n - 4 {
                    let t = f as f64 / fps;
                    let in_event = c
                        .events
                        .iter()
                        .filter(driven)
                        .any(|e| e.start - 0.2 <= t && t <= e.end + 0.2);
                    let moving = speed[f - 4..=f + 4].iter().cloned().fold(0.0, f64::max) > 0.15;
                    if in_event || !moving || !settled(&c.phases, t, 0.5) {
                        continue;
                    }
                    // A beat as BA sees it: the lowest speed within +-7 frames.
                    let (lo, hi) = (f.saturating_sub(7), (f + 7).min(n - 1));
                    if (lo..=hi).all(|g| g == f || speed[f] < speed[g]) {
                        minima += 1;
                        near_own += (nearest(own, t) <= 2.0 / fps + 1e-9) as usize;
                        near_partner += (nearest(partner, t) <= 2.0 / fps + 1e-9) as usize;
                    }
                }
            }
        }
    }
    let (own, partner) = (
        near_own as f64 / minima as f64,
        near_partner as f64 / minima as f64,
    );
    eprintln!(
        "{minima} wrist-speed minima: {:.0}% within 2 frames of an own onset, {:.0}% of a partner onset",
        own * 100.0,
        partner * 100.0
    );
    assert!(minima > 100, "{minima}");
    assert!(own > 0.6, "own {own}");
    assert!(own > 4.0 * partner, "own {own} vs partner {partner}");
}

#[test]
fn hands_meet_within_10_cm_during_every_handshake_and_high_five() {
    let mut checked = 0;
    for c in &set().truth.conversations {
        let rig = load(set().dir.path(), &c.persons[0].bvh).skeleton().clone();
        let right = rig.index_of("RightHand").unwrap();
        let pos = positions(c);
        for e in c.events.iter().filter(|e| {
            matches!(
                e.kind,
                InteractionKind::Handshake | InteractionKind::HighFive
            )
        }) {
            let m = Vec3::from_array(e.meeting_point.unwrap());
            let frames =
                (e.contact_start * 30.0).ceil() as usize..=(e.contact_end * 30.0).floor() as usize;
            for f in frames {
                let (a, b) = (pos[0][f][right], pos[1][f][right]);
                assert!(
                    (a - b).norm() < 0.10,
                    "{} {:?} at {f}: hands {:.3} m apart",
                    c.name,
                    e.kind,
                    (a - b).norm()
                );
                // And they meet at the scripted point between the two persons.
                assert!(
                    ((a + b) * 0.5 - m).norm() < 0.06,
                    "{} {:?}: meeting point off",
                    c.name,
                    e.kind
                );
                checked += 1;
            }
        }
        // Outside events the persons stand further apart than arm's length at some point.
        let hips = rig.index_of("Hips").unwrap();
        let far = (0..pos[0].len()).any(|f| (pos[0][f][hips] - pos[1][f][hips]).norm() > 2.0);
        assert!(far, "{}: the persons start apart", c.name);
    }
    assert!(checked > 30, "{checked} contact frames checked");
    let kinds: Vec<_> = set()
        .truth
        .conversations
        .iter()
        .flat_map(|c| c.events.iter().map(|e| e.kind))
        .collect();
    assert!(
        kinds.contains(&InteractionKind::Handshake) || kinds.contains(&InteractionKind::HighFive),
        "{kinds:?}"
    );
}

#[test]
fn feet_stay_planted_on_the_floor_while_standing_and_step_while_walking() {
    for c in &set().truth.conversations {
        let rig = load(set().dir.path(), &c.persons[0].bvh).skeleton().clone();
        let pos = positions(c);
        for person in &pos {
            let mut lifted_while_walking = 0;
            for side in [Side::Left, Side::Right] {
                let toes = rig.toes(side);
                for f in 1..person.len() {
                    let t = f as f64 / 30.0;
                    // SPEC 2 contact: toe speed <= 1 cm/frame and height < 5 cm.
                    let contact = toes.iter().all(|&j| {
                        person[f][j].y < 0.05 && (person[f][j] - person[f - 1][j]).norm() <= 0.01
                    });
                    if settled(&c.phases, t, 0.7) {
                        assert!(
                            contact,
                            "{}: {side:?} toes off the floor at {t:.2} s while standing",
                            c.name
                        );
                    }
                    if phase_at(&c.phases, t) == PhaseKind::WalkSideBySide && !contact {
                        lifted_while_walking += 1;
                    }
                    assert!(
                        toes.iter().all(|&j| person[f][j].y > -0.01),
                        "{}: toes below the floor",
                        c.name
                    );
                }
            }
            assert!(
                lifted_while_walking > 10,
                "{}: the feet step while walking",
                c.name
            );
        }
    }
}

#[test]
fn audio_onsets_follow_the_script_and_the_listener_is_quiet() {
    for c in &set().truth.conversations {
        let audio: Vec<Vec<f64>> = c
            .persons
            .iter()
            .map(|p| {
                let mut r = hound::WavReader::open(set().dir.path().join(&p.wav)).unwrap();
                assert_eq!(r.spec().sample_rate, 16000);
                r.samples::<i16>()
                    .map(|s| s.unwrap() as f64 / 32768.0)
                    .collect()
            })
            .collect();
        assert_eq!(audio[0].len(), c.frames * 16000 / 30);
        let rms = |x: &[f64], a: f64, b: f64| {
            let (a, b) = (
                ((a * 16000.0) as usize).min(x.len()),
                ((b * 16000.0) as usize).min(x.len()),
            );
            (x[a..b].iter().map(|v| v * v).sum::<f64>() / (b - a).max(1) as f64).sqrt()
        };
        for (p, person) in c.persons.iter().enumerate() {
            let mut rises = 0;
            for &t in &person.syllable_onsets {
                rises += (rms(&audio[p], t + 0.025, 0.055 + t)
                    > 8.0 * rms(&audio[p], t - 0.045, t - 0.02)) as usize;
            }
            assert!(
                rises as f64 > 0.95 * person.syllable_onsets.len() as f64,
                "{} person {p}: {rises}",
                c.name
            );
            // While one person speaks a phrase, the other (without a backchannel then) is at the noise floor.
            let other = &c.persons[1 - p];
            for ph in &person.phrases {
                if other
                    .backchannels
                    .iter()
                    .all(|b| b.end < ph.start || b.start > ph.end)
                {
                    assert!(
                        rms(&audio[1 - p], ph.start, ph.end) < 0.01,
                        "{}: listener not quiet",
                        c.name
                    );
                }
            }
        }
    }
}

#[test]
fn the_listener_turns_its_head_towards_the_speaker_while_walking_side_by_side() {
    let (mut towards, mut total) = (0, 0);
    for c in &set().truth.conversations {
        let d = set().dir.path();
        let m = [load(d, &c.persons[0].bvh), load(d, &c.persons[1].bvh)];
        let (hips, head) = (
            m[0].skeleton().index_of("Hips").unwrap(),
            m[0].skeleton().index_of("Head").unwrap(),
        );
        let walk = c
            .phases
            .iter()
            .find(|p| p.kind == PhaseKind::WalkSideBySide)
            .unwrap();
        for (p, motion) in m.iter().enumerate() {
            let partner_speaks = |t: f64| {
                c.persons[1 - p]
                    .turns
                    .iter()
                    .any(|s| s.start <= t && t < s.end)
            };
            let own_speaks = |t: f64| c.persons[p].turns.iter().any(|s| s.start <= t && t < s.end);
            for f in ((walk.start + 0.6) * 30.0) as usize..(walk.end * 30.0) as usize {
                let t = f as f64 / 30.0;
                // Listening for at least 0.6 s (the head follows with a 0.35 s lag).
                if own_speaks(t) || !(partner_speaks(t) && partner_speaks(t - 0.6)) {
                    continue;
                }
                let pose = motion.pose(f);
                let other = m[1 - p].pose(f).positions[hips];
                let (fwd, gaze) = (
                    pose.rotations[hips].rotate(Vec3::Z),
                    pose.rotations[head].rotate(Vec3::Z),
                );
                let to_partner = other - pose.positions[hips];
                // Signed yaw (positive to the left) of the gaze and of the partner, relative to the hips.
                let yaw = |v: Vec3| (fwd.z * v.x - fwd.x * v.z).atan2(fwd.x * v.x + fwd.z * v.z);
                let (g, b) = (yaw(gaze), yaw(to_partner));
                total += 1;
                towards += (g.signum() == b.signum() && g.abs() > 0.5) as usize;
            }
        }
    }
    eprintln!("{towards} of {total} listening frames look towards the speaker");
    assert!(total > 20, "{total}");
    assert!(towards as f64 > 0.9 * total as f64, "{towards} of {total}");
}

#[test]
fn listeners_nod_in_the_speakers_pauses() {
    let mut nods = 0;
    for c in &set().truth.conversations {
        let d = set().dir.path();
        for p in 0..2 {
            let motion = load(d, &c.persons[p].bvh);
            let (neck, head) = (
                motion.skeleton().index_of("Neck").unwrap(),
                motion.skeleton().index_of("Head").unwrap(),
            );
            // How far the face points down relative to the neck's facing.
            let bow = |f: usize| {
                let pose = motion.pose(f);
                let (n, h) = (
                    pose.rotations[neck].rotate(Vec3::Z),
                    pose.rotations[head].rotate(Vec3::Z),
                );
                (n.y - h.y).asin()
            };
            for nod in &c.persons[p].listener_nods {
                // Scripted in a pause: the partner is between two phrases then.
                let partner = &c.persons[1 - p];
                assert!(
                    partner
                        .phrases
                        .iter()
                        .all(|s| nod.start < s.start || nod.start > s.end),
                    "{}: nod during speech",
                    c.name
                );
                let (before, peak) = (
                    ((nod.start - 0.1) * 30.0).round() as usize,
                    ((nod.start + 0.15) * 30.0).round() as usize,
                );
                if peak < motion.num_frames() {
                    assert!(
                        bow(peak) - bow(before) > 3f64.to_radians(),
                        "{}: no nod at {:.2} s",
                        c.name,
                        nod.start
                    );
                    nods += 1;
                }
            }
        }
    }
    assert!(nods > 5, "{nods} nods checked");
}
