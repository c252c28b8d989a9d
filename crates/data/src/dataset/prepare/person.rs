//! One person of one clip, from files to rows: BVH -> Motion (metres) -> 30 fps -> the 65-joint
//! rig -> contacts and trajectory -> motion rows; WAV -> 16 kHz -> speech rows.

use super::PrepareConfig;
use crate::audio::clip::clip_features;
use crate::audio::codebook::Codebook;
use crate::dataset::contacts::foot_contacts;
use crate::dataset::source::PersonFiles;
use crate::dataset::trajectory::trajectory;
use crate::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM, encode_motion_frame};
use crate::motion::Motion;
use crate::retarget::{ImportOptions, import_bvh};
use crate::skeleton::Skeleton;

/// One person's rows before the clip's lengths are aligned.
#[derive(Debug, Clone)]
pub(crate) struct PersonRows {
    pub motion: Vec<f32>,
    pub trajectory: Vec<f32>,
    pub speech: Vec<f32>,
    pub motion_frames: usize,
    pub speech_frames: usize,
    /// What was done that a user should know (units guessed, map used).
    pub notes: Vec<String>,
}

/// The motion of one person on the 65-joint rig at the configured rate, with notes on what
/// a user should know (a unit other than cm guessed, a map other than Mixamo's).
fn load_motion(
    files: &PersonFiles,
    config: &PrepareConfig,
    rig: &Skeleton,
) -> Result<(Motion, Vec<String>), String> {
    let options = ImportOptions {
        fps: config.fps,
        scale: config.scale,
        map: None,
    };
    let imported = import_bvh(&files.bvh, &options, rig).map_err(|e| e.to_string())?;
    let mut notes = Vec::new();
    if let Some(u) = imported.unit.filter(|u| u.unit != "cm") {
        notes.push(format!("units guessed as {}", u.unit));
    }
    if imported.retargeted.report.map != "mixamo" {
        notes.push(format!(
            "retargeted with the {} map",
            imported.retargeted.report.map
        ));
    }
    Ok((imported.retargeted.motion, notes))
}

/// Motion, trajectory and speech rows of one person.
pub(crate) fn person_rows(
    files: &PersonFiles,
    config: &PrepareConfig,
    codebook: Option<&Codebook>,
    rig: &Skeleton,
) -> Result<PersonRows, String> {
    let (motion, notes) = load_motion(files, config, rig)?;
    let positions = motion.world_positions();
    let contacts = foot_contacts(rig, &positions);
    let traj = trajectory(rig, &positions, config.trajectory_sigma);
    let frames = motion.num_frames();
    let mut motion_rows = vec![0.0f32; frames * MOTION_DIM];
    for f in 0..frames {
        encode_motion_frame(
            motion.rotations(f),
            motion.root(f),
            contacts[f],
            &mut motion_rows[f * MOTION_DIM..(f + 1) * MOTION_DIM],
        );
    }
    let features =
        clip_features(&files.wav, &config.features, codebook).map_err(|e| e.to_string())?;
    let mut speech = Vec::with_capacity(features.rows.len() * SPEECH_DIM);
    for row in &features.rows {
        speech.extend_from_slice(&row.speech_row());
    }
    Ok(PersonRows {
        motion: motion_rows,
        trajectory: traj.into_iter().flatten().collect(),
        speech_frames: features.rows.len(),
        speech,
        motion_frames: frames,
        notes,
    })
}

impl PersonRows {
    /// Keeps the first `frames` frames of every stream.
    pub fn truncate(&mut self, frames: usize) {
        self.motion.truncate(frames * MOTION_DIM);
        self.trajectory.truncate(frames * TRAJ_DIM);
        self.speech.truncate(frames * SPEECH_DIM);
    }
}
