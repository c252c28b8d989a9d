//! How the loop tells its caller about progress: one [`StepReport`] per finished step, and the
//! [`Observer`] that receives it together with validations and notes (the binary draws a
//! progress bar from it; [`Silent`] ignores everything).
//!
//! In: the [`StepStats`] of each trained model after a step. Out: calls on the observer, in
//! order `started`, then `step` per step with `validated` and `message` in between.

use crate::optimizer_step::StepStats;

/// One finished step.
#[derive(Debug, Clone)]
pub struct StepReport {
    /// Steps completed (1-based: the first step reports 1).
    pub step: u64,
    pub max_steps: u64,
    pub lr: f64,
    /// Per trained model ("motion", "trajectory").
    pub models: Vec<(&'static str, StepStats)>,
    /// Seconds the step took.
    pub seconds: f64,
    /// Of which reading the batch's windows.
    pub data_seconds: f64,
    pub batch: usize,
}

impl StepReport {
    /// The sum of the models' weighted totals (what the progress bar shows).
    pub fn loss(&self) -> f64 {
        self.models.iter().map(|(_, s)| s.total).sum()
    }
}

/// Receives progress from the loop; every method has a no-op default.
pub trait Observer {
    /// Once, before the first step: the step the run starts at, the last step, and lines
    /// describing the run (models, data, devices).
    fn started(&mut self, _start: u64, _max_steps: u64, _lines: &[String]) {}
    /// After every step.
    fn step(&mut self, _report: &StepReport) {}
    /// After every validation: the total (EMA weights) and whether it is the best so far.
    fn validated(&mut self, _step: u64, _total: f64, _best: bool) {}
    /// Anything else worth a line (checkpoints written, notes on resume).
    fn message(&mut self, _text: &str) {}
}

/// An observer that ignores everything (tests, sweeps' children print their own logs).
pub struct Silent;

impl Observer for Silent {}
