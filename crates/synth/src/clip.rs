//! One synthetic clip in memory: scripts -> scene -> audio and motion per person.
//!
//! In: the config, the clip's index and its frame rate. Out: a [`Conversation`] (two persons
//! in one world frame, InterAct-style) or a [`Monologue`] (one speaker, BEAT-style), each
//! person with a [`Motion`] on the 65-joint Mixamo rig, 16 kHz audio and the script that
//! made both. Every random choice comes from a [`super::stream`] named after what it drives,
//! so changing, say, the voice model leaves the motion of the same seed unchanged.

use super::body::{BodyRig, Performance, animate};
use super::config::SynthConfig;
use super::gait;
use super::gesture::GesturePlan;
use super::head;
use super::interaction::Interactions;
use super::scene::Scene;
use super::script::{self, PersonScript};
use super::speech::{self, Voice};
use super::{SynthError, stream};
use dyad_data::motion::Motion;
use dyad_data::rotation::Vec3;
use rand::RngExt;

/// Audio sample rate of every WAV (SPEC 2).
pub const SAMPLE_RATE: u32 = 16000;

/// Named RNG stream domains.
mod domain {
    pub const SCRIPT: u64 = 1;
    pub const SCENE: u64 = 2;
    pub const VOICE: u64 = 3;
    pub const AUDIO: u64 = 4;
    pub const GESTURE: u64 = 5;
    pub const BODY: u64 = 6;
    /// Added to a domain for BEAT-layout clips, so they never share a stream with a
    /// conversation of the same index.
    pub const BEAT: u64 = 100;
}

/// One person of a clip.
#[derive(Debug, Clone)]
pub struct PersonClip {
    pub motion: Motion,
    /// Mono samples at [`SAMPLE_RATE`], exactly as long as the motion.
    pub audio: Vec<f32>,
    pub script: PersonScript,
}

#[derive(Debug, Clone)]
pub struct Conversation {
    pub scene: Scene,
    pub interactions: Interactions,
    pub persons: [PersonClip; 2],
}

#[derive(Debug, Clone)]
pub struct Monologue {
    pub scene: Scene,
    pub person: PersonClip,
}

/// Frames of a clip of `seconds` at `fps`; the audio covers exactly `frames / fps`.
pub fn frame_count(seconds: f64, fps: f64) -> usize {
    (seconds * fps).round() as usize
}

struct Clip<'a> {
    cfg: &'a SynthConfig,
    body: &'a BodyRig,
    scene: &'a Scene,
    interactions: &'a Interactions,
    fps: f64,
    frames: usize,
    base: u64,
    index: u64,
}

impl Clip<'_> {
    fn person(
        &self,
        p: usize,
        own: &PersonScript,
        partner: Option<&PersonScript>,
    ) -> Result<PersonClip, SynthError> {
        let id = |d: u64| (d + self.base, self.index, p as u64);
        let s = |d: u64| {
            let (d, c, p) = id(d);
            stream(self.cfg.seed, d, c, p)
        };
        let seconds = self.frames as f64 / self.fps;
        let voice = Voice::random(&mut s(domain::VOICE));
        let audio_len = (seconds * SAMPLE_RATE as f64).round() as usize;
        let mut audio = speech::render(
            own,
            &voice,
            seconds,
            SAMPLE_RATE,
            self.cfg.noise_amplitude,
            &mut s(domain::AUDIO),
        );
        audio.resize(audio_len, 0.0);

        let b = self.body;
        let rest = [
            b.chest_offset(Vec3::new(0.21, 0.92, 0.0)),
            b.chest_offset(Vec3::new(-0.21, 0.92, 0.0)),
        ];
        let centre = [
            b.chest_offset(Vec3::new(0.15, 1.05, 0.26)),
            b.chest_offset(Vec3::new(-0.15, 1.05, 0.26)),
        ];
        let gestures = GesturePlan::new(&own.phrases, rest, centre, &mut s(domain::GESTURE));
        let roots: Vec<(f64, f64, f64)> = (0..self.frames)
            .map(|f| self.scene.pose_at(p, f as f64 / self.fps))
            .collect();
        let feet = gait::plan(&b.legs, &roots, self.fps);
        let nods = head::nods(own, &gestures, self.fps, self.frames);
        let mut body_rng = s(domain::BODY);
        let drift = body_rng.random_range(0.0..std::f64::consts::TAU);
        let look = head::look(
            self.scene,
            p,
            own,
            partner.map(|q| (1 - p, q)),
            self.fps,
            self.frames,
            drift,
        );
        let perf = Performance {
            scene: self.scene,
            person: p,
            gestures: &gestures,
            feet: &feet,
            nods: &nods,
            look: &look,
            interactions: self.interactions,
            breath_phase: body_rng.random_range(0.0..std::f64::consts::TAU),
            finger_curl: body_rng.random_range(12.0f64..22.0).to_radians(),
        };
        let motion = animate(b, &perf, self.fps, self.frames)?;
        Ok(PersonClip {
            motion,
            audio,
            script: own.clone(),
        })
    }
}

/// Conversation `index` (two persons) at `fps`.
pub fn conversation(
    cfg: &SynthConfig,
    body: &BodyRig,
    index: usize,
    fps: f64,
) -> Result<Conversation, SynthError> {
    let i = index as u64;
    let scripts = script::dialogue(
        &mut stream(cfg.seed, domain::SCRIPT, i, 0),
        cfg.seconds,
        cfg,
    );
    let scene = Scene::conversation(&mut stream(cfg.seed, domain::SCENE, i, 0), cfg.seconds, cfg);
    let interactions = Interactions::new(&scene, &body.rig);
    let frames = frame_count(cfg.seconds, fps);
    let clip = Clip {
        cfg,
        body,
        scene: &scene,
        interactions: &interactions,
        fps,
        frames,
        base: 0,
        index: i,
    };
    let a = clip.person(0, &scripts[0], Some(&scripts[1]))?;
    let b = clip.person(1, &scripts[1], Some(&scripts[0]))?;
    Ok(Conversation {
        scene: scene.clone(),
        interactions: interactions.clone(),
        persons: [a, b],
    })
}

/// BEAT-layout clip `index` (one speaker, standing) at `fps`.
pub fn monologue(
    cfg: &SynthConfig,
    body: &BodyRig,
    index: usize,
    fps: f64,
) -> Result<Monologue, SynthError> {
    let i = index as u64;
    let own = script::monologue(
        &mut stream(cfg.seed, domain::SCRIPT + domain::BEAT, i, 0),
        cfg.beat_seconds,
        cfg,
    );
    let scene = Scene::monologue(
        &mut stream(cfg.seed, domain::SCENE + domain::BEAT, i, 0),
        cfg.beat_seconds,
    );
    let interactions = Interactions::new(&scene, &body.rig);
    let frames = frame_count(cfg.beat_seconds, fps);
    let clip = Clip {
        cfg,
        body,
        scene: &scene,
        interactions: &interactions,
        fps,
        frames,
        base: domain::BEAT,
        index: i,
    };
    let person = clip.person(0, &own, None)?;
    Ok(Monologue { scene, person })
}
