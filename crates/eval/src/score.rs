//! Every metric of a generated set against a reference set, in memory.
//!
//! [`score_sets`] takes decoded clips ([`ClipSample`]: world joint positions on the 65-joint
//! rig at one frame rate, plus audio beats) — from files ([`crate::files`]) or straight from a
//! generator, as `dyad eval` does — and returns [`Scores`]: the set-level value of each metric
//! that the data allows, why the others have none, and per-clip values.
//!
//! Which persons feed which metric:
//! - FPD: all persons of all generated clips vs all persons of all reference clips;
//! - BA, Div, Dyn, Foot.Slid: all persons of the generated clips;
//! - FDD: the two-person generated clips vs the two-person reference clips;
//! - Interaction Div: the two-person generated clips.
//!
//! Per clip (a generated clip and, where it has one, the reference clip of the same name):
//! BA, Dyn and Foot.Slid of the generated clip, FPD (and FDD for pairs) against its own
//! reference. The ground-truth row of a table is `score_sets(reference, reference)` — the
//! same code on the reference motion.

use std::collections::BTreeMap;

use dyad_data::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

use crate::error::MetricError;
use crate::metric::Metric;
use crate::metrics::beat_align::{BeatAlignConfig, beat_align};
use crate::metrics::diversity::{DiversityConfig, diversity};
use crate::metrics::dynamics::dynamics;
use crate::metrics::foot_sliding::{SlidingSum, sliding_sum};
use crate::metrics::interaction::{PairRef, fdd, interaction_diversity};
use crate::metrics::pose::fpd;
use crate::positions::{ClipSample, JointPositions, PersonSample};

/// Parameters of the metrics that have any.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScoreConfig {
    pub beat_align: BeatAlignConfig,
    /// Shared by Div and Interaction Div.
    pub diversity: DiversityConfig,
}

/// Metric values of one generated clip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipScores {
    pub name: String,
    pub persons: usize,
    pub frames: usize,
    pub metrics: BTreeMap<Metric, f64>,
}

/// Every metric of a generated set against a reference set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scores {
    /// Set-level values of the metrics that could be computed.
    pub metrics: BTreeMap<Metric, f64>,
    /// Why each other metric has no value.
    pub skipped: BTreeMap<Metric, String>,
    /// Per generated clip, in input order.
    pub clips: Vec<ClipScores>,
    pub generated_clips: usize,
    pub reference_clips: usize,
}

impl Scores {
    pub fn value(&self, metric: Metric) -> Option<f64> {
        self.metrics.get(&metric).copied()
    }
}

fn persons(clips: &[ClipSample]) -> Vec<&PersonSample> {
    clips.iter().flat_map(|c| &c.persons).collect()
}

fn positions<'a>(persons: &[&'a PersonSample]) -> Vec<&'a JointPositions> {
    persons.iter().map(|p| &p.positions).collect()
}

fn pairs(clips: &[ClipSample]) -> Vec<PairRef<'_>> {
    clips
        .iter()
        .filter(|c| c.is_pair())
        .map(|c| (&c.persons[0].positions, &c.persons[1].positions))
        .collect()
}

fn record(
    metrics: &mut BTreeMap<Metric, f64>,
    skipped: &mut BTreeMap<Metric, String>,
    metric: Metric,
    value: Result<f64, MetricError>,
) {
    match value {
        Ok(v) if v.is_finite() => {
            metrics.insert(metric, v);
        }
        Ok(v) => {
            skipped.insert(metric, format!("{metric}: non-finite result {v}"));
        }
        Err(e) => {
            skipped.insert(metric, e.to_string());
        }
    }
}

fn clip_scores(
    skeleton: &Skeleton,
    clip: &ClipSample,
    reference: Option<&ClipSample>,
    config: &ScoreConfig,
) -> ClipScores {
    let mut m = BTreeMap::new();
    let mut ignored = BTreeMap::new();
    let ps: Vec<&PersonSample> = clip.persons.iter().collect();
    let pos = positions(&ps);
    record(
        &mut m,
        &mut ignored,
        Metric::Ba,
        beat_align(skeleton, &ps, &config.beat_align),
    );
    record(&mut m, &mut ignored, Metric::Dyn, dynamics(skeleton, &pos));
    let slid = pos.iter().try_fold(SlidingSum::default(), |acc, p| {
        sliding_sum(skeleton, p).map(|s| acc + s)
    });
    record(
        &mut m,
        &mut ignored,
        Metric::FootSlid,
        slid.and_then(SlidingSum::mean),
    );
    if let Some(r) = reference {
        let rs: Vec<&PersonSample> = r.persons.iter().collect();
        record(
            &mut m,
            &mut ignored,
            Metric::Fpd,
            fpd(skeleton, &pos, &positions(&rs)),
        );
        if clip.is_pair() && r.is_pair() {
            let g = pairs(std::slice::from_ref(clip));
            let rp = pairs(std::slice::from_ref(r));
            record(&mut m, &mut ignored, Metric::Fdd, fdd(skeleton, &g, &rp));
        }
    }
    ClipScores {
        name: clip.name.clone(),
        persons: clip.persons.len(),
        frames: clip
            .persons
            .iter()
            .map(|p| p.positions.frames())
            .min()
            .unwrap_or(0),
        metrics: m,
    }
}

/// Every metric of `generated` against `reference` (see the module docs). Metrics the data
/// does not allow (no two-person clips for FDD, too few windows for Div, ...) are listed in
/// [`Scores::skipped`] with the reason.
pub fn score_sets(
    skeleton: &Skeleton,
    reference: &[ClipSample],
    generated: &[ClipSample],
    config: &ScoreConfig,
) -> Scores {
    let (mut metrics, mut skipped) = (BTreeMap::new(), BTreeMap::new());
    let gen_persons = persons(generated);
    let ref_persons = persons(reference);
    let gen_pos = positions(&gen_persons);
    let ref_pos = positions(&ref_persons);
    let (gen_pairs, ref_pairs) = (pairs(generated), pairs(reference));

    let m = &mut metrics;
    let s = &mut skipped;
    record(m, s, Metric::Fpd, fpd(skeleton, &gen_pos, &ref_pos));
    record(
        m,
        s,
        Metric::Ba,
        beat_align(skeleton, &gen_persons, &config.beat_align),
    );
    record(
        m,
        s,
        Metric::Div,
        diversity(skeleton, &gen_pos, &config.diversity),
    );
    record(m, s, Metric::Dyn, dynamics(skeleton, &gen_pos));
    let slid = gen_pos.iter().try_fold(SlidingSum::default(), |acc, p| {
        sliding_sum(skeleton, p).map(|x| acc + x)
    });
    record(m, s, Metric::FootSlid, slid.and_then(SlidingSum::mean));
    if gen_pairs.is_empty() || ref_pairs.is_empty() {
        let why = "no two-person clips in the generated or the reference set".to_string();
        s.insert(Metric::Fdd, why.clone());
        s.insert(Metric::InteractionDiv, why);
    } else {
        record(m, s, Metric::Fdd, fdd(skeleton, &gen_pairs, &ref_pairs));
        record(
            m,
            s,
            Metric::InteractionDiv,
            interaction_diversity(skeleton, &gen_pairs, &config.diversity),
        );
    }
    s.insert(
        Metric::InfTime,
        "timed by the generator (`dyad eval`), not computed from motion".into(),
    );

    let by_name: BTreeMap<&str, &ClipSample> =
        reference.iter().map(|c| (c.name.as_str(), c)).collect();
    let clips = generated
        .iter()
        .map(|c| clip_scores(skeleton, c, by_name.get(c.name.as_str()).copied(), config))
        .collect();
    Scores {
        metrics,
        skipped,
        clips,
        generated_clips: generated.len(),
        reference_clips: reference.len(),
    }
}
