//! Head and torso attention: nods and turning towards the partner.
//!
//! In: a person's script (and the partner's), the scene, the frame rate. Out: per frame a
//! nod pitch (radians, positive bows the head forward: a rotation about +X takes the facing
//! +Z towards -Y) and a look yaw relative to the hips (radians, positive turns left).
//!
//! * Speaker beats: the head and torso bob with the hands' strokes: over each stroke loop
//!   ([`GesturePlan::stroke_phase`] `u`) a dip of `10 deg (1 - cos(2 pi smoothstep(u))) / 2`,
//!   zero and still exactly on each stroke onset, so the upper body's speed minima fall on
//!   the beats (and nowhere in between). [`super::body`] gives the spine a share of it too.
//! * Listener nods: the scripted nods in the partner's pauses, two dips of 9 degrees over
//!   0.6 s (`sin^2(2 pi u)`).
//! * Look: towards the partner's root (clamped to +-57 degrees), fully while the partner
//!   speaks, 10 % while speaking oneself, and between turns as for whoever spoke last;
//!   followed with a first-order lag (time constant 0.35 s) so turns are smooth. So when the
//!   partner takes the turn, the new listener turns towards it within about a second.
//!   Without a partner (BEAT clips) the gaze drifts slowly (+-10 degrees, 7 s period).

use super::gesture::GesturePlan;
use super::scene::Scene;
use super::script::PersonScript;
use std::f64::consts::{PI, TAU};

const SPEAKER_BOB: f64 = 10.0 * PI / 180.0;
const LISTENER_NOD: f64 = 9.0 * PI / 180.0;
const MAX_LOOK: f64 = 1.0;
const LOOK_TAU: f64 = 0.35;

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Per-frame head and torso pitch: the speaker's beat bob on the strokes of `gestures` and
/// the listener's nods.
pub fn nods(own: &PersonScript, gestures: &GesturePlan, fps: f64, frames: usize) -> Vec<f64> {
    (0..frames)
        .map(|f| {
            let t = f as f64 / fps;
            let mut pitch = gestures.stroke_phase(t).map_or(0.0, |u| {
                SPEAKER_BOB * 0.5 * (1.0 - (TAU * smoothstep(u)).cos())
            });
            for n in &own.listener_nods {
                if n.contains(t) {
                    let u = (t - n.start) / n.len();
                    pitch += LISTENER_NOD * (TAU * u).sin().powi(2);
                }
            }
            pitch
        })
        .collect()
}

fn speaking(p: &PersonScript, t: f64) -> bool {
    p.turns.iter().any(|s| s.contains(t))
}

/// Wraps an angle to `(-pi, pi]`.
fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// Per-frame look yaw of `person` relative to its hips. `partner` is `None` for a monologue.
pub fn look(
    scene: &Scene,
    person: usize,
    own: &PersonScript,
    partner: Option<(usize, &PersonScript)>,
    fps: f64,
    frames: usize,
    drift_phase: f64,
) -> Vec<f64> {
    let alpha = 1.0 - (-1.0 / (fps * LOOK_TAU)).exp();
    let mut y = 0.0;
    // Who spoke last: the look holds between turns and turns when the other one starts.
    let mut last_partner = false;
    (0..frames)
        .map(|f| {
            let t = f as f64 / fps;
            let target = match partner {
                None => (10.0 * PI / 180.0) * (TAU * t / 7.0 + drift_phase).sin(),
                Some((other, script)) => {
                    let (x, z, yaw) = scene.pose_at(person, t);
                    let (ox, oz, _) = scene.pose_at(other, t);
                    // Bearing of the partner: 0 straight ahead (sin yaw, cos yaw), positive to the left.
                    let towards = wrap((ox - x).atan2(oz - z) - yaw).clamp(-MAX_LOOK, MAX_LOOK);
                    if speaking(script, t) {
                        last_partner = true;
                    } else if speaking(own, t) {
                        last_partner = false;
                    }
                    let weight = if last_partner { 1.0 } else { 0.1 };
                    towards * weight
                }
            };
            if f == 0 {
                y = target;
            } else {
                y += alpha * (target - y);
            }
            y
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SynthConfig;
    use crate::script::Span;
    use dyad_data::rotation::Vec3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn listener_turns_towards_the_partner_and_nods_in_the_pause() {
        let scene = Scene::conversation(
            &mut ChaCha8Rng::seed_from_u64(2),
            20.0,
            &SynthConfig::default(),
        );
        let walk = scene.phases[4].span;
        let t = walk.start + 0.5 * walk.len();
        // Side by side: the partner is 90 degrees to one side; the listener looks towards it.
        let speaker = PersonScript {
            turns: vec![Span::new(0.0, 20.0)],
            ..Default::default()
        };
        let listener = PersonScript {
            listener_nods: vec![Span::new(3.0, 3.6)],
            ..Default::default()
        };
        let fps = 30.0;
        let yaw = look(&scene, 0, &listener, Some((1, &speaker)), fps, 600, 0.0);
        let (x, z, y0) = scene.pose_at(0, t);
        let (ox, oz, _) = scene.pose_at(1, t);
        let bearing = wrap((ox - x).atan2(oz - z) - y0);
        assert!((bearing.abs() - PI / 2.0).abs() < 0.05, "{bearing}");
        let got = yaw[(t * fps) as usize];
        assert!(
            got.signum() == bearing.signum() && got.abs() > 0.9 * MAX_LOOK,
            "{got}"
        );
        let plan = GesturePlan::new(
            &[],
            [Vec3::ZERO; 2],
            [Vec3::ZERO; 2],
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        let pitch = nods(&listener, &plan, fps, 600);
        assert!(pitch[(3.15 * fps) as usize] > 0.8 * LISTENER_NOD);
        assert_eq!(pitch[(2.0 * fps) as usize], 0.0);
    }
}
