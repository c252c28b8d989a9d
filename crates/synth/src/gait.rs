//! Foot placement: where each ankle is on every frame, given where the root goes.
//!
//! In: per-frame planar root poses (x, z, yaw), the rig and the frame rate. Out: [`Feet`] —
//! per frame and foot the ankle's world target and the foot's yaw, and the hip height.
//!
//! Method (a procedural stepping planner): each foot has a *home*, its rest-pose place
//! under the hips, carried along by the root pose. A planted foot stays exactly where it is
//! (zero speed, flat, toes on the floor). Whenever no foot is swinging and the home of the
//! foot looked up 0.56 s ahead (swing time plus a lead) is more than 3 cm (or ~7 degrees) away,
//! that foot steps there: 0.36 s of smoothstep travel with a 6 cm sine lift, then at least
//! 0.08 s of double support. Standing still, homes do not move, so no step happens and the
//! feet keep the rest stance. While walking the hips sink up to 5 cm (knees bend), so the
//! legs reach the planted feet; a target out of reach straightens the leg (heel lifts).

use super::ik::Limb;
use dyad_data::rotation::{Quat, Vec3};
use dyad_data::skeleton::Skeleton;

/// Per frame: ankle targets and foot yaws, `[left, right]`, and the hip height.
#[derive(Debug, Clone, PartialEq)]
pub struct Feet {
    pub ankle: [Vec<Vec3>; 2],
    pub yaw: [Vec<f64>; 2],
    pub hip_height: Vec<f64>,
}

const SWING_S: f64 = 0.36;
const LEAD_S: f64 = 0.2;
const DOUBLE_S: f64 = 0.08;
const LIFT: f64 = 0.06;
const STEP_THRESHOLD: f64 = 0.03;
const HIP_DROP: f64 = 0.05;

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The joints the planner needs, found by name.
pub struct LegRig {
    pub legs: [Limb; 2],
    pub toes: [usize; 2],
    /// Ankle rest position relative to the hips.
    ankle_rel: [Vec3; 2],
    hip_height: f64,
}

impl LegRig {
    pub fn new(rig: &Skeleton) -> Option<LegRig> {
        let leg = |s: &str| {
            Limb::new(
                rig,
                &format!("{s}UpLeg"),
                &format!("{s}Leg"),
                &format!("{s}Foot"),
                -Vec3::Z,
            )
        };
        let legs = [leg("Left")?, leg("Right")?];
        let toes = [rig.index_of("LeftToeBase")?, rig.index_of("RightToeBase")?];
        let rel = rig.rest_positions_from_root();
        Some(LegRig {
            ankle_rel: [rel[legs[0].end], rel[legs[1].end]],
            legs,
            toes,
            hip_height: rig.offset(0).y,
        })
    }

    /// Ankle height above the floor with the foot flat.
    pub fn ankle_height(&self, side: usize) -> f64 {
        self.hip_height + self.ankle_rel[side].y
    }

    pub fn hip_height(&self) -> f64 {
        self.hip_height
    }

    fn home(&self, side: usize, (x, z, yaw): (f64, f64, f64)) -> Vec3 {
        let r = Quat::from_axis_angle(Vec3::Y, yaw).rotate(Vec3::new(
            self.ankle_rel[side].x,
            0.0,
            self.ankle_rel[side].z,
        ));
        Vec3::new(x + r.x, self.ankle_height(side), z + r.z)
    }
}

struct Swing {
    side: usize,
    start: usize,
    from: (Vec3, f64),
    to: (Vec3, f64),
}

/// Plans the feet for root poses `roots[f] = (x, z, yaw)` sampled at `fps`.
pub fn plan(legs: &LegRig, roots: &[(f64, f64, f64)], fps: f64) -> Feet {
    let n = roots.len();
    let frames = |s: f64| ((s * fps).round() as usize).max(1);
    let (swing_len, lead, double) = (frames(SWING_S), frames(LEAD_S), frames(DOUBLE_S));
    let mut planted = [0, 1].map(|s| (legs.home(s, roots[0]), roots[0].2));
    let mut swing: Option<Swing> = None;
    let mut ready = 0;
    let mut last = 1;
    let mut feet = Feet {
        ankle: [Vec::with_capacity(n), Vec::with_capacity(n)],
        yaw: [Vec::with_capacity(n), Vec::with_capacity(n)],
        hip_height: Vec::with_capacity(n),
    };
    for f in 0..n {
        if swing.is_none() && f >= ready {
            let ahead = roots[(f + swing_len + lead).min(n - 1)];
            let err = |s: usize| {
                let (p, y) = planted[s];
                let h = legs.home(s, ahead);
                (h - p).norm() + 0.25 * (ahead.2 - y).abs()
            };
            // The foot that is further from home steps; on a tie, not the one that just did.
            let side = if (err(0) - err(1)).abs() < 1e-9 {
                1 - last
            } else if err(0) > err(1) {
                0
            } else {
                1
            };
            if err(side) > STEP_THRESHOLD {
                swing = Some(Swing {
                    side,
                    start: f,
                    from: planted[side],
                    to: (legs.home(side, ahead), ahead.2),
                });
            }
        }
        for (s, &(planted_at, planted_yaw)) in planted.iter().enumerate() {
            let (mut p, mut y) = (planted_at, planted_yaw);
            if let Some(sw) = swing.as_ref().filter(|sw| sw.side == s) {
                let u = (f - sw.start) as f64 / swing_len as f64;
                let e = smoothstep(u);
                p = sw.from.0.lerp(sw.to.0, e)
                    + Vec3::new(0.0, LIFT * (std::f64::consts::PI * u).sin(), 0.0);
                y = sw.from.1 + (sw.to.1 - sw.from.1) * e;
            }
            feet.ankle[s].push(p);
            feet.yaw[s].push(y);
        }
        if let Some(sw) = swing.as_ref().filter(|sw| f - sw.start >= swing_len) {
            planted[sw.side] = sw.to;
            last = sw.side;
            ready = f + double;
            swing = None;
        }
    }
    // Hips sink with the root speed averaged over +-0.25 s.
    let half = frames(0.25);
    let speed: Vec<f64> = (0..n)
        .map(|f| {
            let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
            if b == a {
                0.0
            } else {
                ((roots[b].0 - roots[a].0).hypot(roots[b].1 - roots[a].1)) * fps / (b - a) as f64
            }
        })
        .collect();
    for f in 0..n {
        let (a, b) = (f.saturating_sub(half), (f + half).min(n - 1));
        let mean = speed[a..=b].iter().sum::<f64>() / (b - a + 1) as f64;
        feet.hip_height
            .push(legs.hip_height - HIP_DROP * (mean / 0.5).min(1.0));
    }
    feet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standing_keeps_the_rest_stance_and_walking_steps_with_planted_feet() {
        let rig = Skeleton::mixamo();
        let legs = LegRig::new(&rig).unwrap();
        let fps = 30.0;
        // 1 s still, 3 s walking 2 m along +Z, 1 s still.
        let roots: Vec<(f64, f64, f64)> = (0..150)
            .map(|f| {
                let t = f as f64 / fps;
                let u = ((t - 1.0) / 3.0).clamp(0.0, 1.0);
                (0.0, 2.0 * u * u * (3.0 - 2.0 * u), 0.0)
            })
            .collect();
        let feet = plan(&legs, &roots, fps);
        for s in 0..2 {
            for f in 0..10 {
                assert_eq!(
                    feet.ankle[s][f],
                    legs.home(s, roots[0]),
                    "no step while standing"
                );
            }
            let end = feet.ankle[s][149];
            assert!(
                (end - legs.home(s, roots[149])).norm() < STEP_THRESHOLD + 1e-9,
                "feet end under the hips"
            );
            assert!((feet.ankle[s][120].z - 2.0).abs() < 0.2);
        }
        // At most one foot in the air at a time, and a foot on the ground does not slide.
        let mut steps = 0;
        for f in 1..150 {
            let lifted = |s: usize, f: usize| feet.ankle[s][f].y > legs.ankle_height(s) + 1e-6;
            assert!(!(lifted(0, f) && lifted(1, f)), "frame {f}");
            for s in 0..2 {
                if !lifted(s, f) && !lifted(s, f - 1) {
                    assert!(
                        (feet.ankle[s][f] - feet.ankle[s][f - 1]).norm() < 1e-12,
                        "foot {s} slides at {f}"
                    );
                }
                steps += (lifted(s, f) && !lifted(s, f - 1)) as usize;
            }
        }
        assert!(steps >= 4, "{steps} steps for 2 m");
        assert_eq!(feet.hip_height[0], legs.hip_height());
        assert!(feet.hip_height[75] < legs.hip_height() - 0.04);
    }
}
