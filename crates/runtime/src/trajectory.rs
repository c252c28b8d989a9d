//! Where each window's input trajectory `p` comes from (SPEC 4.4, 6).
//!
//! - [`TrajectorySource::Model`]: the trajectory model G_traj, run once per window for both
//!   persons jointly (see [`crate::step::TrajectoryStep`]), with an activity level and
//!   optional target points through its masked-target input.
//! - [`TrajectorySource::File`]: a user file of timed keys per person ([`KeyedPath`]).
//! - [`TrajectorySource::Target`]: each person walks in a straight line to a target point at a
//!   given speed (no model), facing where it walks, then stands; a person without a target
//!   stands where it is.
//! - [`TrajectorySource::Given`]: fixed per-frame paths, e.g. the ground truth (evaluation
//!   only).
//!
//! ## The trajectory file format
//! CSV, one key per line: `time,person,x,z,facing` — time in seconds from the start, person
//! `a` or `b`, floor position in metres (x right, z forward, the rig's world frame), facing in
//! degrees about +Y (0 faces +Z, 90 faces +X). A header line starting with `time` and lines
//! starting with `#` are skipped. Between keys positions are interpolated linearly and facing
//! along the shorter arc; before the first key and after the last a person holds that key.
//! Each person needs at least one key.

use std::path::Path;

use dyad_data::dataset::trajectory::trajectory_row;
use dyad_data::layout::TRAJ_DIM;

use crate::error::RuntimeError;

/// One key of a [`KeyedPath`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Key {
    pub time: f64,
    pub x: f64,
    pub z: f64,
    /// Radians about +Y (0 faces +Z).
    pub yaw: f64,
}

/// Timed keys of one person's path, sorted by time.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyedPath {
    pub keys: Vec<Key>,
}

impl KeyedPath {
    /// The path row at `time` seconds.
    pub fn at(&self, time: f64) -> [f32; TRAJ_DIM] {
        let k = &self.keys;
        let i = k.partition_point(|key| key.time <= time);
        let (a, b) = match i {
            0 => (k[0], k[0]),
            i if i >= k.len() => (k[k.len() - 1], k[k.len() - 1]),
            i => (k[i - 1], k[i]),
        };
        let span = b.time - a.time;
        let w = if span > 0.0 {
            ((time - a.time) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let tau = std::f64::consts::TAU;
        let turn = (b.yaw - a.yaw) - ((b.yaw - a.yaw) / tau).round() * tau;
        trajectory_row(
            a.x + w * (b.x - a.x),
            a.z + w * (b.z - a.z),
            a.yaw + w * turn,
        )
    }
}

/// Why a trajectory file's text was refused: the 1-based line (none when the whole file is
/// at fault) and what is wrong there.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{reason}", line.map(|n| format!("line {n}: ")).unwrap_or_default())]
pub struct TrajectoryFileError {
    pub line: Option<usize>,
    pub reason: String,
}

/// Reads a trajectory file (see the module docs): both persons' keyed paths.
pub fn read_trajectory_file(path: &Path) -> Result<[KeyedPath; 2], RuntimeError> {
    let text = std::fs::read_to_string(path).map_err(|e| RuntimeError::File {
        path: path.to_path_buf(),
        reason: format!("cannot read the trajectory file: {e}"),
    })?;
    parse_trajectory(&text).map_err(|e| RuntimeError::File {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Parses the trajectory file format; errors name the line.
pub fn parse_trajectory(text: &str) -> Result<[KeyedPath; 2], TrajectoryFileError> {
    let mut persons: [Vec<Key>; 2] = [Vec::new(), Vec::new()];
    // Blank lines and `#` comments (indented ones too) are skipped, fields trimmed, a
    // `time,...` header line passed over; rows of any length reach the field count check.
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    for record in reader.records() {
        let record = record.map_err(|e| TrajectoryFileError {
            line: e.position().map(|p| p.line() as usize),
            reason: format!("not CSV: {e}"),
        })?;
        let line = record.position().map_or(0, |p| p.line() as usize);
        let blank = record.iter().all(str::is_empty);
        if blank
            || record
                .get(0)
                .is_some_and(|f| f.starts_with('#') || f.starts_with("time"))
        {
            continue;
        }
        let bad = |what: &str| TrajectoryFileError {
            line: Some(line),
            reason: format!(
                "{what}; expected `time,person,x,z,facing` (seconds, a|b, metres, metres, degrees)"
            ),
        };
        let fields: Vec<&str> = record.iter().collect();
        if fields.len() != 5 {
            return Err(bad(&format!("{} fields", fields.len())));
        }
        let num = |i: usize, name: &str| -> Result<f64, TrajectoryFileError> {
            fields[i]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("{name} `{}` is not a finite number", fields[i])))
        };
        let person = match fields[1].to_ascii_lowercase().as_str() {
            "a" => 0,
            "b" => 1,
            other => return Err(bad(&format!("person `{other}` is not a or b"))),
        };
        let time = num(0, "time")?;
        if time < 0.0 {
            return Err(bad("time is negative"));
        }
        persons[person].push(Key {
            time,
            x: num(2, "x")?,
            z: num(3, "z")?,
            yaw: num(4, "facing")?.to_radians(),
        });
    }
    for (i, keys) in persons.iter_mut().enumerate() {
        if keys.is_empty() {
            return Err(TrajectoryFileError {
                line: None,
                reason: format!("no key for person {}", ["a", "b"][i]),
            });
        }
        keys.sort_by(|a, b| a.time.total_cmp(&b.time));
    }
    let [a, b] = persons;
    Ok([KeyedPath { keys: a }, KeyedPath { keys: b }])
}

/// Where the input trajectory comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum TrajectorySource {
    /// The trajectory model; `activity` in [0, 10] (`None`: the training data's mean).
    Model {
        activity: Option<f32>,
        target: [Option<(f64, f64)>; 2],
    },
    /// Timed keys per person.
    File([KeyedPath; 2]),
    /// Straight walks to target points at `speed` m/s.
    Target {
        target: [Option<(f64, f64)>; 2],
        speed: f64,
    },
    /// Per-frame world paths per person (e.g. the ground truth); held at the last row.
    Given([Vec<[f32; TRAJ_DIM]>; 2]),
}

/// `frames` rows of a straight walk from `from` (x, z, yaw) to `target` at `step` metres per
/// frame, facing the walking direction, then standing at the target.
pub fn walk_to(
    from: (f64, f64, f64),
    target: Option<(f64, f64)>,
    step: f64,
    frames: usize,
) -> Vec<[f32; TRAJ_DIM]> {
    let (x0, z0, yaw0) = from;
    let Some((tx, tz)) = target else {
        return vec![trajectory_row(x0, z0, yaw0); frames];
    };
    let (dx, dz) = (tx - x0, tz - z0);
    let distance = dx.hypot(dz);
    let yaw = if distance > 1e-6 { dx.atan2(dz) } else { yaw0 };
    (1..=frames)
        .map(|i| {
            let travelled = (step * i as f64).min(distance);
            let w = if distance > 1e-6 {
                travelled / distance
            } else {
                1.0
            };
            trajectory_row(x0 + w * dx, z0 + w * dz, yaw)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use dyad_data::dataset::trajectory::row_yaw;

    #[test]
    fn files_parse_and_interpolate() {
        let text = "time,person,x,z,facing\n# comment\n0,a,0,0,0\n2,a,2,0,90\n0,b,1,1,180\n";
        let [a, b] = parse_trajectory(text).unwrap();
        let mid = a.at(1.0);
        assert!((mid[0] - 1.0).abs() < 1e-6 && mid[1].abs() < 1e-6);
        assert!((row_yaw(&mid) - 45f64.to_radians()).abs() < 1e-6);
        assert_eq!(a.at(5.0), a.at(2.0), "held after the last key");
        assert!((b.at(3.0)[0] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn facing_takes_the_short_way_round() {
        let [a, _] = parse_trajectory("0,a,0,0,170\n1,a,0,0,-170\n0,b,0,0,0\n").unwrap();
        let yaw = row_yaw(&a.at(0.5)).to_degrees();
        assert!((yaw.abs() - 180.0).abs() < 1e-4, "{yaw}");
    }

    #[test]
    fn bad_files_name_the_line() {
        let err = parse_trajectory("0,a,0,0,0\n1,c,0,0,0\n").unwrap_err();
        assert_eq!(err.line, Some(2));
        assert!(err.to_string().starts_with("line 2: person `c`"), "{err}");
        let err = parse_trajectory("0,a,0,nan,0\n").unwrap_err().to_string();
        assert!(err.contains("line 1") && err.contains("z"), "{err}");
        let err = parse_trajectory("0,a,0,0,0\n").unwrap_err();
        assert_eq!(
            (err.line, err.to_string()),
            (None, "no key for person b".into())
        );
        assert!(
            parse_trajectory("0,a,0,0\n")
                .unwrap_err()
                .to_string()
                .contains("4 fields")
        );
        // Comments, indented comments, blank and white-space lines count as lines and are
        // skipped, as they were when the file was split by hand.
        let text = "# head\n\n   \n  # note\n time , person,x,z,facing\n 0 , a ,0,0,0\n1,c,0,0,0\n";
        let err = parse_trajectory(text).unwrap_err();
        assert_eq!(err.line, Some(7), "{err}");
        assert!(err.to_string().contains("person `c`"), "{err}");
    }

    #[test]
    fn walking_to_a_target_stops_there() {
        let rows = walk_to((0.0, 0.0, 0.0), Some((1.0, 0.0)), 0.05, 45);
        assert!((rows[0][0] - 0.05).abs() < 1e-6);
        assert!((rows[44][0] - 1.0).abs() < 1e-6 && (rows[30][0] - 1.0).abs() < 1e-6);
        assert!((row_yaw(&rows[0]) - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        let still = walk_to((2.0, 3.0, 0.5), None, 0.05, 3);
        assert!(still.iter().all(|r| r[0] == 2.0 && r[1] == 3.0));
    }
}
