//! The rotation probe (issue 23): which part of one runtime window's motion is fixed in the
//! world instead of turning with the scene.
//!
//! A window's inputs (both persons' start frames, the trajectory source's points and paths, a
//! given person) are turned about the world origin by each of `angles` evenly spaced yaws
//! (12: 0, 30, .., 330 degrees), one window is run per angle with the same seed, and each
//! person's *displacement* is taken at the window's end: the root of its last played frame
//! minus the root of its last start frame. If the step were `d(theta) = R(theta) g + b`, a
//! displacement `g` that turns with the inputs plus a displacement `b` fixed in the world:
//! - the world-fixed part `b` is the mean of the world displacements over the angles (the
//!   turning parts cancel over a full circle);
//! - the turning part `g` is the mean of the displacements turned back by `-theta`;
//! - the residual is the largest distance of a turned-back displacement from
//!   `g + R(-theta) b`, what neither part explains;
//! - the facing's world-fixed part is the mean over the angles of the unit vector of the
//!   person's world facing at the window's end (from its hips): a facing that turns with the
//!   inputs points all round the circle and averages to 0, a facing drawn to one world
//!   direction does not (its length is in [0, 1]).
//!
//! A world-fixed part is what the runtime adds up window after window: before issue 23 every
//! window kept the world's yaw ([`crate::step`]), so any part of a model's output that did not
//! follow its inputs was the same world displacement in every window and for both persons,
//! and the pair drifted in tandem. With each window turned to its person's facing the step is
//! equivariant for any weights and `b` vanishes up to float rounding (the test of this module
//! holds it under 0.1 mm on a random model).

use dyad_data::dataset::Normalisation;
use dyad_data::layout::TRAJ_DIM;

use crate::error::RuntimeError;
use crate::generator::Start;
use crate::rows::{root_path, root_xz};
use crate::session::{GenerationOptions, Runtime};
use crate::trajectory::{Key, KeyedPath, TrajectorySource};

/// What [`rotation_probe`] measured, per person (A, B); metres on the floor (x, z).
#[derive(Debug, Clone, PartialEq)]
pub struct RotationProbe {
    /// The world-fixed part `b` of the window's end displacement (module docs).
    pub world_fixed: [[f64; 2]; 2],
    /// The part `g` that turns with the inputs.
    pub turning: [[f64; 2]; 2],
    /// The largest distance of a turned-back displacement from `g + R(-theta) b`.
    pub residual: [f64; 2],
    /// The mean world facing vector (x, z) at the window's end over the angles (module docs).
    pub facing_world_fixed: [[f64; 2]; 2],
    /// Angles run.
    pub angles: usize,
}

impl RotationProbe {
    /// The length of a person's world-fixed part, metres.
    pub fn world_fixed_length(&self, person: usize) -> f64 {
        let [x, z] = self.world_fixed[person];
        x.hypot(z)
    }

    /// The length of a person's facing world-fixed part, in [0, 1].
    pub fn facing_world_fixed_length(&self, person: usize) -> f64 {
        let [x, z] = self.facing_world_fixed[person];
        x.hypot(z)
    }
}

/// The turn by `yaw` about the world origin (the map of [`Normalisation`] with origin 0).
fn turn(yaw: f64) -> Normalisation {
    Normalisation {
        origin_x: 0.0,
        origin_z: 0.0,
        yaw,
    }
}

fn turn_point(yaw: f64, (x, z): (f64, f64)) -> (f64, f64) {
    let (s, c) = yaw.sin_cos();
    (c * x + s * z, -s * x + c * z)
}

fn turn_rows(yaw: f64, rows: &[Vec<f32>]) -> Vec<Vec<f32>> {
    rows.iter()
        .map(|r| {
            let mut r = r.clone();
            turn(yaw).apply_motion(&mut r);
            r
        })
        .collect()
}

fn turn_source(yaw: f64, source: &TrajectorySource) -> TrajectorySource {
    let targets = |t: &[Option<(f64, f64)>; 2]| t.map(|p| p.map(|point| turn_point(yaw, point)));
    match source {
        TrajectorySource::Model { activity, target } => TrajectorySource::Model {
            activity: *activity,
            target: targets(target),
        },
        TrajectorySource::Target { target, speed } => TrajectorySource::Target {
            target: targets(target),
            speed: *speed,
        },
        TrajectorySource::Given(paths) => TrajectorySource::Given(paths.clone().map(|rows| {
            rows.into_iter()
                .map(|mut r: [f32; TRAJ_DIM]| {
                    turn(yaw).apply_trajectory(&mut r);
                    r
                })
                .collect()
        })),
        TrajectorySource::File(paths) => TrajectorySource::File(paths.clone().map(|path| {
            KeyedPath {
                keys: path
                    .keys
                    .iter()
                    .map(|k| {
                        let (x, z) = turn_point(yaw, (k.x, k.z));
                        Key {
                            time: k.time,
                            x,
                            z,
                            yaw: k.yaw + yaw,
                        }
                    })
                    .collect(),
            }
        })),
    }
}

/// Runs the probe (module docs) on one window: `start` holds both persons' world-space
/// frames before the window (at least one each; the last P are the past), `speech` both
/// persons' speech rows of the window (`[F * 29]` each). `options` give everything else (the
/// trajectory source, a given person, the seed); their `start` is replaced by `start`.
pub fn rotation_probe(
    runtime: &Runtime,
    options: &GenerationOptions,
    start: &[Vec<Vec<f32>>; 2],
    speech: [&[f32]; 2],
    angles: usize,
) -> Result<RotationProbe, RuntimeError> {
    if angles < 3 {
        return Err(RuntimeError::Input(format!(
            "the rotation probe needs at least 3 angles (got {angles}) for the turning parts to cancel"
        )));
    }
    if start.iter().any(Vec::is_empty) {
        return Err(RuntimeError::Input(
            "the rotation probe needs at least one start frame per person".into(),
        ));
    }
    let skeleton = dyad_data::skeleton::Skeleton::mixamo();
    let mut displacement = vec![[[0.0f64; 2]; 2]; angles];
    let mut facing = [[0.0f64; 2]; 2];
    for (k, d) in displacement.iter_mut().enumerate() {
        let yaw = std::f64::consts::TAU * k as f64 / angles as f64;
        let frames = start.each_ref().map(|rows| turn_rows(yaw, rows));
        let opts = GenerationOptions {
            start: Start::Frames(frames.clone()),
            trajectory: turn_source(yaw, &options.trajectory),
            given: options
                .given
                .each_ref()
                .map(|g| g.as_ref().map(|rows| turn_rows(yaw, rows))),
            ..options.clone()
        };
        let mut generator = runtime.generator(&opts)?;
        let played = generator.step(speech, opts.play)?;
        for person in 0..2 {
            let from = root_xz(frames[person].last().expect("checked: non-empty"));
            let end = played[person]
                .last()
                .ok_or_else(|| RuntimeError::Input("the probed window played no frames".into()))?;
            let to = root_xz(end);
            d[person] = [to.0 - from.0, to.1 - from.1];
            let yaw = dyad_data::dataset::trajectory::row_yaw(
                &root_path(&skeleton, std::slice::from_ref(end))[0],
            );
            facing[person][0] += yaw.sin() / angles as f64;
            facing[person][1] += yaw.cos() / angles as f64;
        }
    }
    let n = angles as f64;
    let mut probe = RotationProbe {
        world_fixed: [[0.0; 2]; 2],
        turning: [[0.0; 2]; 2],
        residual: [0.0; 2],
        facing_world_fixed: facing,
        angles,
    };
    let back = |k: usize, v: [f64; 2]| {
        let yaw = std::f64::consts::TAU * k as f64 / n;
        let (x, z) = turn_point(-yaw, (v[0], v[1]));
        [x, z]
    };
    for person in 0..2 {
        for (k, d) in displacement.iter().enumerate() {
            let e = back(k, d[person]);
            for c in 0..2 {
                probe.world_fixed[person][c] += d[person][c] / n;
                probe.turning[person][c] += e[c] / n;
            }
        }
        for (k, d) in displacement.iter().enumerate() {
            let (e, b) = (back(k, d[person]), back(k, probe.world_fixed[person]));
            let g = probe.turning[person];
            let miss = (e[0] - g[0] - b[0]).hypot(e[1] - g[1] - b[1]);
            probe.residual[person] = probe.residual[person].max(miss);
        }
    }
    Ok(probe)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_turn_as_the_normalisation_turns_rows() {
        let yaw = 0.7;
        let mut row = dyad_data::dataset::trajectory::trajectory_row(1.5, -0.5, 0.0);
        turn(yaw).apply_trajectory(&mut row);
        let (x, z) = turn_point(yaw, (1.5, -0.5));
        assert!((f64::from(row[0]) - x).abs() < 1e-6 && (f64::from(row[1]) - z).abs() < 1e-6);
        let back = turn_point(-yaw, (x, z));
        assert!((back.0 - 1.5).abs() < 1e-12 && (back.1 + 0.5).abs() < 1e-12);
    }
}
