//! The scene script: where each person stands and faces over time, which phase of the
//! conversation it is, and when the scripted interactions happen.
//!
//! In: a seeded RNG, the clip length and the config. Out: a [`Scene`] — labelled phases,
//! interaction events and per-person planar root keys (x, z, yaw) in one shared world frame,
//! interpolated with smoothstep between keys (zero velocity at every key).
//!
//! A conversation runs through seven phases (fractions of the clip, jittered +-10 %):
//! stand apart at 2.4-3 m, each person angled 20-40 degrees away (0.16, a mutual wave may
//! happen here); approach to the first interaction's distance (0.10); face each other with a
//! handshake or high-five (0.24); turn to stand side by side 0.8 m apart facing the same way
//! (0.05); walk side by side at `walk_speed` (0.14); turn to face each other at the second
//! interaction's distance (0.05); face each other with the second interaction (0.26). The
//! whole layout is then rotated by a random yaw and shifted by a random offset, so the world
//! frame is shared by both persons but differs per conversation.

use super::config::{InteractionKind, SynthConfig};
use super::script::Span;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, TAU};

/// What the persons' roots are doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseKind {
    /// Standing apart (the BEAT clips are one long `stand`).
    Stand,
    /// Walking towards each other.
    Approach,
    /// Standing face to face, close enough to touch.
    Face,
    /// Turning (and stepping) from face to face into side by side.
    Turn,
    /// Walking side by side, facing the same way.
    WalkSideBySide,
    /// Turning from side by side into face to face.
    TurnToFace,
}

impl PhaseKind {
    /// Phases in which the roots stay put and the speaker gestures.
    pub fn is_standing(self) -> bool {
        matches!(self, PhaseKind::Stand | PhaseKind::Face)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    pub kind: PhaseKind,
    pub span: Span,
}

/// A scripted interaction: hands move in over `[span.start, contact.start]`, stay over
/// `contact`, and go back over `[contact.end, span.end]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    pub kind: InteractionKind,
    pub span: Span,
    pub contact: Span,
}

impl Event {
    fn new(kind: InteractionKind, start: f64) -> Event {
        let (reach, hold, release) = timing(kind);
        Event {
            kind,
            span: Span::new(start, start + reach + hold + release),
            contact: Span::new(start + reach, start + reach + hold),
        }
    }
}

/// Reach, hold and release times of an interaction in seconds.
fn timing(kind: InteractionKind) -> (f64, f64, f64) {
    match kind {
        InteractionKind::Handshake => (0.6, 1.2, 0.6),
        InteractionKind::Wave => (0.5, 1.2, 0.5),
        InteractionKind::HighFive => (0.5, 0.25, 0.5),
        InteractionKind::Hug => (0.7, 1.4, 0.7),
    }
}

/// Root-to-root distance the persons stand at for an interaction (arm reach is 0.55 m).
pub fn distance(kind: InteractionKind) -> f64 {
    match kind {
        InteractionKind::Handshake => 0.65,
        InteractionKind::HighFive => 0.75,
        InteractionKind::Hug => 0.42,
        InteractionKind::Wave => 2.4,
    }
}

/// A planar root pose at time `t`: position on the floor and yaw (0 faces +Z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Key {
    pub t: f64,
    pub x: f64,
    pub z: f64,
    pub yaw: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub seconds: f64,
    pub phases: Vec<Phase>,
    pub events: Vec<Event>,
    /// Per person, keys in time order, the first at 0 and the last at `seconds`.
    pub keys: Vec<Vec<Key>>,
}

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

impl Scene {
    /// One person standing still for the whole clip at a random place and facing.
    pub fn monologue(rng: &mut ChaCha8Rng, seconds: f64) -> Scene {
        let (x, z, yaw) = (
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(0.0..TAU),
        );
        let keys = vec![vec![
            Key { t: 0.0, x, z, yaw },
            Key {
                t: seconds,
                x,
                z,
                yaw,
            },
        ]];
        Scene {
            seconds,
            phases: vec![Phase {
                kind: PhaseKind::Stand,
                span: Span::new(0.0, seconds),
            }],
            events: vec![],
            keys,
        }
    }

    /// The seven-phase conversation of the module docs.
    pub fn conversation(rng: &mut ChaCha8Rng, seconds: f64, cfg: &SynthConfig) -> Scene {
        use PhaseKind::*;
        let kinds = [
            Stand,
            Approach,
            Face,
            Turn,
            WalkSideBySide,
            TurnToFace,
            Face,
        ];
        let base = [0.16, 0.10, 0.24, 0.05, 0.14, 0.05, 0.26];
        let jittered: Vec<f64> = base
            .iter()
            .map(|f| f * rng.random_range(0.9..1.1))
            .collect();
        let total: f64 = jittered.iter().sum();
        let mut bounds = vec![0.0];
        for f in &jittered {
            bounds.push(bounds.last().expect("starts with 0") + f / total * seconds);
        }
        bounds[7] = seconds;
        let phases: Vec<Phase> = (0..7)
            .map(|i| Phase {
                kind: kinds[i],
                span: Span::new(bounds[i], bounds[i + 1]),
            })
            .collect();

        let contact = cfg.contact_kinds();
        let close: Vec<InteractionKind> = contact
            .iter()
            .copied()
            .filter(|&k| k != InteractionKind::Hug)
            .collect();
        let first = if close.is_empty() {
            contact[0]
        } else {
            close[rng.random_range(0..close.len())]
        };
        let second = contact[rng.random_range(0..contact.len())];
        let mut events = Vec::new();
        let place = |rng: &mut ChaCha8Rng, kind: InteractionKind, span: Span| {
            let len = Event::new(kind, 0.0).span.len();
            let slack = (span.len() - len - 0.4).max(0.0);
            Event::new(kind, span.start + 0.3 + rng.random_range(0.0..=0.5 * slack))
        };
        if cfg.interactions.contains(&InteractionKind::Wave) && phases[0].span.len() > 2.6 {
            events.push(place(rng, InteractionKind::Wave, phases[0].span));
        }
        events.push(place(rng, first, phases[2].span));
        events.push(place(rng, second, phases[6].span));

        let start_gap = rng.random_range(2.4..3.0);
        let side_gap = 0.8;
        let walk = cfg.walk_speed * phases[4].span.len();
        // Each person angled 20-40 degrees to a random side: the partner is off to one side,
        // so a listener turns its upper body towards the speaker.
        let mut angle = || {
            let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            side * rng.random_range(0.35..0.7)
        };
        let angled = [angle(), angle()];
        let (d1, d2) = (distance(first), distance(second));
        // Scene-local layout for person A (index 0); B mirrors it in x with the opposite yaw.
        let layout = |p: usize| -> Vec<Key> {
            let s = if p == 0 { -1.0 } else { 1.0 };
            let face = -s * FRAC_PI_2;
            let at = |t: f64, x: f64, z: f64, yaw: f64| Key { t, x, z, yaw };
            vec![
                at(bounds[0], s * start_gap / 2.0, 0.0, face + angled[p]),
                at(bounds[1], s * start_gap / 2.0, 0.0, face + angled[p]),
                at(bounds[2], s * d1 / 2.0, 0.0, face),
                at(bounds[3], s * d1 / 2.0, 0.0, face),
                at(bounds[4], s * side_gap / 2.0, 0.0, 0.0),
                at(bounds[5], s * side_gap / 2.0, walk, 0.0),
                at(bounds[6], s * d2 / 2.0, walk, face),
                at(bounds[7], s * d2 / 2.0, walk, face),
            ]
        };
        let (psi, ox, oz) = (
            rng.random_range(0.0..TAU),
            rng.random_range(-1.5..1.5),
            rng.random_range(-1.5..1.5),
        );
        let (sp, cp) = psi.sin_cos();
        // Rotating by psi about +Y: (x, z) -> (x cos + z sin, -x sin + z cos); yaw + psi.
        let world = |k: Key| Key {
            t: k.t,
            x: ox + k.x * cp + k.z * sp,
            z: oz - k.x * sp + k.z * cp,
            yaw: k.yaw + psi,
        };
        let keys = (0..2)
            .map(|p| layout(p).into_iter().map(world).collect())
            .collect();
        Scene {
            seconds,
            phases,
            events,
            keys,
        }
    }

    /// Root position on the floor (y = 0) and yaw of `person` at time `t`.
    pub fn pose_at(&self, person: usize, t: f64) -> (f64, f64, f64) {
        let keys = &self.keys[person];
        let i = keys.partition_point(|k| k.t <= t).clamp(1, keys.len() - 1);
        let (a, b) = (keys[i - 1], keys[i]);
        let u = if b.t > a.t {
            smoothstep((t - a.t) / (b.t - a.t))
        } else {
            1.0
        };
        (
            a.x + (b.x - a.x) * u,
            a.z + (b.z - a.z) * u,
            a.yaw + (b.yaw - a.yaw) * u,
        )
    }

    /// 1 while the roots stand still (stand / face phases), 0 while moving, with 0.4 s
    /// linear ramps inside the standing phases next to a moving one.
    pub fn standing_weight(&self, t: f64) -> f64 {
        const RAMP: f64 = 0.4;
        let Some(p) = self
            .phases
            .iter()
            .find(|p| p.span.contains(t))
            .or(self.phases.last())
        else {
            return 1.0;
        };
        if !p.kind.is_standing() {
            return 0.0;
        }
        let i = self
            .phases
            .iter()
            .position(|q| q == p)
            .expect("p comes from phases");
        let before = i > 0 && !self.phases[i - 1].kind.is_standing();
        let after = i + 1 < self.phases.len() && !self.phases[i + 1].kind.is_standing();
        let mut w: f64 = 1.0;
        if before {
            w = w.min((t - p.span.start) / RAMP);
        }
        if after {
            w = w.min((p.span.end - t) / RAMP);
        }
        w.clamp(0.0, 1.0)
    }

    pub fn phase_at(&self, t: f64) -> Option<PhaseKind> {
        self.phases
            .iter()
            .find(|p| p.span.contains(t))
            .map(|p| p.kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn conversation_phases_tile_the_clip_and_events_sit_in_still_phases() {
        let cfg = SynthConfig::default();
        for seed in 0..20 {
            let s = Scene::conversation(&mut ChaCha8Rng::seed_from_u64(seed), 16.0, &cfg);
            assert_eq!(s.phases.first().unwrap().span.start, 0.0);
            assert_eq!(s.phases.last().unwrap().span.end, 16.0);
            assert!(
                s.phases
                    .windows(2)
                    .all(|w| w[0].span.end == w[1].span.start)
            );
            assert!(s.events.iter().filter(|e| e.kind.has_contact()).count() == 2);
            for e in &s.events {
                let p = s
                    .phases
                    .iter()
                    .find(|p| p.span.start <= e.span.start && e.span.end <= p.span.end);
                assert!(
                    p.is_some_and(|p| p.kind.is_standing()),
                    "seed {seed}: {e:?}"
                );
                // Roots do not move during an interaction; both face each other at its distance.
                let (ax, az, _) = s.pose_at(0, e.contact.start);
                let (bx, bz, _) = s.pose_at(1, e.contact.start);
                let d = ((ax - bx).powi(2) + (az - bz).powi(2)).sqrt();
                if e.kind != InteractionKind::Wave {
                    assert!((d - distance(e.kind)).abs() < 1e-9, "{d}");
                }
                assert_eq!(s.pose_at(0, e.span.start), s.pose_at(0, e.span.end));
            }
        }
    }

    #[test]
    fn walking_side_by_side_covers_the_walk_speed() {
        let cfg = SynthConfig::default();
        let s = Scene::conversation(&mut ChaCha8Rng::seed_from_u64(3), 20.0, &cfg);
        let walk = s
            .phases
            .iter()
            .find(|p| p.kind == PhaseKind::WalkSideBySide)
            .unwrap()
            .span;
        let (x0, z0, y0) = s.pose_at(0, walk.start);
        let (x1, z1, y1) = s.pose_at(0, walk.end);
        let dist = ((x1 - x0).powi(2) + (z1 - z0).powi(2)).sqrt();
        assert!((dist / walk.len() - cfg.walk_speed).abs() < 1e-9);
        assert_eq!(y0, y1);
        // Walking along the facing direction (sin yaw, cos yaw).
        assert!(
            ((x1 - x0) / dist - y0.sin()).abs() < 1e-9
                && ((z1 - z0) / dist - y0.cos()).abs() < 1e-9
        );
        assert_eq!(s.standing_weight(walk.start + 0.1), 0.0);
        assert_eq!(s.standing_weight(s.phases[2].span.start + 1.0), 1.0);
    }
}
