// Reads a generated set and its ground truth back and prints, per clip, person and time bin,
// what a viewer sees: the root's floor speed (smoothed, m/s), the hands' smoothed
// root-relative speed (p95 in the bin, m/s), the upper body's median jerk (m/s^3, raw
// positions) and the root's own median jerk, the generated row under the ground truth's.
// Definitions as the battery's (docs/metrics.md).
//
//   cargo run --example clip_timeline -- <generated dir> <reference dir> [bin seconds] [clip]
//
// Directories in `dyad metrics` layout (e.g. an evaluation's generated/ and reference/).
// Then, per person, the upper body's median jerk by frame phase modulo 15 (the runtime's
// played chunk), generated and GT: a seam shows as one or two phases far above the rest.
use dyad_data::skeleton::Skeleton;
use dyad_eval::JointPositions;
use dyad_eval::files::{LoadOptions, load_dir};
use dyad_eval::metrics::quality::gesture::hand_speeds;
use dyad_eval::metrics::quality::signal::{
    SMOOTH_SIGMA, floor, jerk_magnitudes, percentile, smooth, speed,
};
use dyad_eval::metrics::root_joint;

/// Per bin: root speed mean, hand speed p95, upper-body jerk p50, root jerk p50.
fn bins(rig: &Skeleton, p: &JointPositions, bin: usize) -> Vec<[f64; 4]> {
    let root = root_joint(rig);
    let root_path: Vec<_> = (0..p.frames()).map(|f| floor(p.at(f, root))).collect();
    let root_speed = speed(&smooth(&root_path, SMOOTH_SIGMA), p.fps());
    let [l, r] = hand_speeds(rig, p).expect("a rig with hands");
    let raw_root: Vec<_> = (0..p.frames()).map(|f| p.at(f, root)).collect();
    let root_jerk = jerk_magnitudes(&raw_root, p.fps());
    let upper: Vec<Vec<f64>> = rig
        .upper_body()
        .iter()
        .map(|&j| {
            let path: Vec<_> = (0..p.frames()).map(|f| p.at(f, j)).collect();
            jerk_magnitudes(&path, p.fps())
        })
        .collect();
    let mut out = Vec::new();
    let mut start = 0;
    while start + 4 <= p.frames() {
        let end = (start + bin).min(p.frames());
        let rs: Vec<f64> = root_speed[start..end.min(root_speed.len())].to_vec();
        let hs: Vec<f64> = l[start..end.min(l.len())]
            .iter()
            .chain(&r[start..end.min(r.len())])
            .copied()
            .collect();
        let jend = end.min(root_jerk.len());
        let jerk: Vec<f64> = upper
            .iter()
            .flat_map(|v| v[start.min(jend)..jend].iter().copied())
            .collect();
        let rj = &root_jerk[start.min(jend)..jend];
        out.push([
            rs.iter().sum::<f64>() / rs.len().max(1) as f64,
            percentile(&hs, 0.95).unwrap_or(f64::NAN),
            percentile(&jerk, 0.5).unwrap_or(f64::NAN),
            percentile(rj, 0.5).unwrap_or(f64::NAN),
        ]);
        start = end;
    }
    out
}

/// The played chunk's length (frames) whose seams the phase row shows.
const PHASES: usize = 15;

/// Median upper-body jerk per frame phase `f % PHASES` (the jerk at `f` spans frames f..f+3).
fn phases(rig: &Skeleton, p: &JointPositions) -> Vec<f64> {
    let mut by: Vec<Vec<f64>> = vec![Vec::new(); PHASES];
    for j in rig.upper_body() {
        let path: Vec<_> = (0..p.frames()).map(|f| p.at(f, j)).collect();
        for (f, v) in jerk_magnitudes(&path, p.fps()).into_iter().enumerate() {
            by[f % PHASES].push(v);
        }
    }
    by.iter()
        .map(|v| percentile(v, 0.5).unwrap_or(f64::NAN))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (generated, reference) = (&args[1], &args[2]);
    let bin_s: f64 = args.get(3).map_or(2.0, |s| s.parse().expect("bin seconds"));
    let only = args.get(4);
    let rig = Skeleton::mixamo();
    let opts = LoadOptions::default();
    let g = load_dir(generated.as_ref(), &opts, &rig, &mut |_| {}).expect("generated dir");
    let r = load_dir(reference.as_ref(), &opts, &rig, &mut |_| {}).expect("reference dir");
    for gc in &g.clips {
        if only.is_some_and(|o| *o != gc.name) {
            continue;
        }
        let Some(rc) = r.clips.iter().find(|c| c.name == gc.name) else {
            continue;
        };
        for (k, (gp, rp)) in gc.persons.iter().zip(&rc.persons).enumerate() {
            let bin = (bin_s * gp.positions.fps()).round() as usize;
            println!(
                "{} person {k}: t(s) | root speed m/s gen/GT | hand p95 m/s gen/GT | upper jerk p50 gen/GT | root jerk p50 gen/GT",
                gc.name
            );
            let (gb, rb) = (
                bins(&rig, &gp.positions, bin),
                bins(&rig, &rp.positions, bin),
            );
            let (gph, rph) = (phases(&rig, &gp.positions), phases(&rig, &rp.positions));
            let fmt = |v: &[f64]| v.iter().map(|x| format!("{x:6.1}")).collect::<String>();
            println!("  jerk p50 by frame mod {PHASES}, gen: {}", fmt(&gph));
            println!("  jerk p50 by frame mod {PHASES}, GT:  {}", fmt(&rph));
            for (i, (a, b)) in gb.iter().zip(&rb).enumerate() {
                println!(
                    "{:5.0} | {:5.2} {:5.2} | {:5.2} {:5.2} | {:7.1} {:6.2} | {:7.1} {:6.2}",
                    i as f64 * bin_s,
                    a[0],
                    b[0],
                    a[1],
                    b[1],
                    a[2],
                    b[2],
                    a[3],
                    b[3]
                );
            }
        }
    }
}
