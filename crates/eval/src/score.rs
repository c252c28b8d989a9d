//! Every metric of a generated set against a reference set, in memory.
//!
//! [`score_sets`] takes decoded clips ([`ClipSample`]: world joint positions on the 65-joint
//! rig at one frame rate, plus audio beats) — from files ([`crate::files`]) or straight from a
//! generator, as `dyad eval` does — and returns [`Scores`]: the set-level value of each metric
//! that the data allows, why the others have none, and per-clip values.
//!
//! Which persons feed which metric:
//! - FPD: all persons of all generated clips vs all persons of all reference clips;
//! - BA, BA_rand, BA_gain, Div, Dyn, Foot.Slid and the battery's per-person figures
//!   ([`crate::metrics::quality::PERSON_FIGURES`]): all persons of the generated clips;
//! - FDD: the two-person generated clips vs the two-person reference clips;
//! - Interaction Div and the battery's pair figures
//!   ([`crate::metrics::quality::PAIR_FIGURES`]): the two-person generated clips.
//!
//! The same BA chance level and battery of the reference set ([`reference_values`], or the
//! ground-truth row) give every such figure a ratio to the reference's ([`Scores::ratio`]).
//!
//! Per clip (a generated clip and, where it has one, the reference clip of the same name):
//! BA, BA_rand, BA_gain, Dyn, Foot.Slid and the battery of the generated clip, FPD (and FDD
//! for pairs) against its own reference. The ground-truth row of a table is
//! `score_sets(reference, reference)` — the same code on the reference motion.

use std::collections::BTreeMap;

use dyad_data::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

use crate::error::MetricError;
use crate::metric::Metric;
use crate::metrics::beat_align::{BeatAlignConfig, beat_align};
use crate::metrics::beat_chance::beat_chance;
use crate::metrics::diversity::{DiversityConfig, diversity};
use crate::metrics::dynamics::dynamics;
use crate::metrics::foot_sliding::{SlidingSum, sliding_sum};
use crate::metrics::interaction::{PairRef, fdd, interaction_diversity};
use crate::metrics::pose::fpd;
use crate::metrics::quality::battery;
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

    /// This set's value over `reference`'s (the ground truth's values, e.g. of
    /// [`reference_values`] or of `score_sets(reference, reference)`), where both exist and
    /// the reference's magnitude is at least [`Metric::ratio_floor`] (a reference value of
    /// about 0 has no ratio).
    pub fn ratio(&self, metric: Metric, reference: &BTreeMap<Metric, f64>) -> Option<f64> {
        let r = reference.get(&metric).copied()?;
        if r.abs() < metric.ratio_floor() {
            return None;
        }
        let ratio = self.value(metric)? / r;
        ratio.is_finite().then_some(ratio)
    }
}

/// The metrics that have a ratio to the ground truth: BA, BA_rand, BA_gain and the battery.
pub fn ratio_metrics() -> Vec<Metric> {
    let mut out = vec![Metric::Ba, Metric::BaRand, Metric::BaGain];
    out.extend(crate::metrics::quality::figures());
    out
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

fn person_pairs(clips: &[ClipSample]) -> Vec<(&PersonSample, &PersonSample)> {
    clips
        .iter()
        .filter(|c| c.is_pair())
        .map(|c| (&c.persons[0], &c.persons[1]))
        .collect()
}

/// BA_rand, BA_gain and the battery of one set into `metrics` / `skipped`.
fn record_quality(
    metrics: &mut BTreeMap<Metric, f64>,
    skipped: &mut BTreeMap<Metric, String>,
    skeleton: &Skeleton,
    clips: &[ClipSample],
    config: &ScoreConfig,
) {
    let ps = persons(clips);
    let chance = beat_chance(skeleton, &ps, &config.beat_align);
    record(
        metrics,
        skipped,
        Metric::BaRand,
        chance.clone().map(|c| c.ba_rand),
    );
    record(metrics, skipped, Metric::BaGain, chance.map(|c| c.ba_gain));
    for (m, v) in battery(skeleton, &ps, &person_pairs(clips)) {
        record(metrics, skipped, m, v);
    }
}

/// BA, BA_rand, BA_gain and the battery of a set on its own (the reference's values that
/// [`Scores::ratio`] divides by), with the metrics it could compute.
pub fn reference_values(
    skeleton: &Skeleton,
    reference: &[ClipSample],
    config: &ScoreConfig,
) -> BTreeMap<Metric, f64> {
    let (mut m, mut ignored) = (BTreeMap::new(), BTreeMap::new());
    record(
        &mut m,
        &mut ignored,
        Metric::Ba,
        beat_align(skeleton, &persons(reference), &config.beat_align),
    );
    record_quality(&mut m, &mut ignored, skeleton, reference, config);
    m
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
    record_quality(
        &mut m,
        &mut ignored,
        skeleton,
        std::slice::from_ref(clip),
        config,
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
    record_quality(m, s, skeleton, generated, config);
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
