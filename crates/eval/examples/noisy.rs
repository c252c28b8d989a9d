//! White noise added to the ground truth, scored like `dyad metrics` (docs/metrics.md,
//! "Measured on the default synthetic set"): every joint position of every frame gets i.i.d.
//! Gaussian noise of `sigma` metres per axis (Box-Muller, ChaCha8 seed 7); prints each metric
//! of the noisy set, the clean set's value and their ratio.
//!
//! `cargo build --workspace --examples && target/debug/examples/noisy <dir> [sigma, 0.01]`,
//! `<dir>` in the `dyad metrics` layout (e.g. the default set's test clip).
use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Skeleton;
use dyad_eval::files::{LoadOptions, load_dir};
use dyad_eval::score::{ScoreConfig, reference_values, score_sets};
use dyad_eval::{ClipSample, JointPositions, Metric, PersonSample};
use rand::{RngExt, SeedableRng};
fn main() {
    let dir = std::env::args()
        .nth(1)
        .expect("usage: noisy <dir in the dyad metrics layout> [sigma in metres]");
    let sigma: f64 = std::env::args()
        .nth(2)
        .map_or(0.01, |s| s.parse().expect("sigma is a number of metres"));
    let rig = Skeleton::mixamo();
    let set = load_dir(dir.as_ref(), &LoadOptions::default(), &rig, &mut |_| {})
        .expect("the directory lists");
    assert!(
        set.problems.is_empty(),
        "unreadable files: {:?}",
        set.problems
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut gauss = move || {
        let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
        sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let noisy: Vec<ClipSample> = set
        .clips
        .iter()
        .map(|c| ClipSample {
            name: c.name.clone(),
            persons: c
                .persons
                .iter()
                .map(|p| {
                    let n = p.positions.frames() * p.positions.joints();
                    let mut v = Vec::with_capacity(n);
                    for f in 0..p.positions.frames() {
                        for j in 0..p.positions.joints() {
                            v.push(p.positions.at(f, j) + Vec3::new(gauss(), gauss(), gauss()));
                        }
                    }
                    PersonSample {
                        positions: JointPositions::new(p.positions.joints(), p.positions.fps(), v),
                        audio_beats: p.audio_beats.clone(),
                        voice: p.voice.clone(),
                    }
                })
                .collect(),
        })
        .collect();
    let cfg = ScoreConfig::default();
    let s = score_sets(&rig, &set.clips, &noisy, &cfg);
    let r = reference_values(&rig, &set.clips, &cfg);
    for m in Metric::ALL {
        if let Some(v) = s.value(m) {
            println!(
                "{} {:.4} ref {} ratio {}",
                m.key(),
                v,
                r.get(&m).map_or("-".into(), |x| format!("{x:.4}")),
                s.ratio(m, &r).map_or("-".into(), |x| format!("{x:.2}"))
            );
        }
    }
}
