//! Which runs a launch starts, and how: from the sweep, the manifest of an earlier launch
//! (if any) and the options (`jobs`, `force`, `only`). Also the dry run, which shows the plan.
//!
//! In: a [`Sweep`], `Option<&Manifest>`, [`RunOptions`]. Out: the manifest this launch starts
//! from and, per run, a [`Launch`] (start it: new, retry or redo) or a [`SkipReason`].

use std::process::Command;

use super::SweepError;
use super::manifest::{Manifest, RunStatus};
use super::shell::display_line;
use super::spec::{Sweep, SweepRun};

/// How to run a sweep.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunOptions {
    /// Runs at a time (at least 1).
    pub jobs: usize,
    /// Run again runs that are already `done`.
    pub force: bool,
    /// Only these runs (by name); empty: all. The others are left as they were.
    pub only: Vec<String>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            jobs: 1,
            force: false,
            only: Vec::new(),
        }
    }
}

/// Why a run is started, so the command builder can pick `--resume` or `--overwrite`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Launch {
    /// Never started before (as far as the manifest knows).
    New,
    /// Started before with this definition and did not finish (`running` after a crash, or
    /// `failed`): its run folder may hold checkpoints to resume from.
    Retry,
    /// Has an earlier result that is to be replaced: `done` and forced, or its definition
    /// (config, overrides, folder) changed since.
    Redo,
}

/// Why a run is not started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkipReason {
    /// `done` with the same definition (and not forced).
    Done,
    /// Not named in `only`.
    NotSelected,
}

/// The manifest this launch starts from, and what to do with each run (by index).
pub(super) fn plan(
    sweep: &Sweep,
    previous: Option<&Manifest>,
    opts: &RunOptions,
) -> Result<(Manifest, Vec<Result<Launch, SkipReason>>), SweepError> {
    if opts.jobs == 0 {
        return Err(SweepError::Options("--jobs must be at least 1".into()));
    }
    for name in &opts.only {
        if !sweep.runs.iter().any(|r| &r.name == name) {
            let names: Vec<&str> = sweep.runs.iter().map(|r| r.name.as_str()).collect();
            return Err(SweepError::Options(format!(
                "sweep `{}` has no run `{name}`; its runs are: {}",
                sweep.name,
                names.join(", ")
            )));
        }
    }
    let mut manifest = Manifest::new(sweep);
    let mut actions = Vec::with_capacity(sweep.runs.len());
    for (entry, run) in manifest.runs.iter_mut().zip(&sweep.runs) {
        let old = previous.and_then(|p| p.entry(&run.name));
        let same = old.filter(|o| o.same_definition(run));
        if let Some(old) = same {
            entry.status = old.status;
            entry.seconds = old.seconds;
            entry.note = old.note.clone();
            if old.status == RunStatus::Running {
                entry.status = RunStatus::Failed(None);
                entry.note = Some("interrupted: the sweep stopped while it ran".into());
            }
        }
        let selected = opts.only.is_empty() || opts.only.contains(&run.name);
        let action = match (selected, same.map(|o| o.status), old) {
            (false, _, _) => {
                if same.is_none() {
                    entry.status = RunStatus::Skipped;
                }
                Err(SkipReason::NotSelected)
            }
            (true, Some(RunStatus::Done), _) if !opts.force => Err(SkipReason::Done),
            (true, Some(RunStatus::Done), _) => Ok(Launch::Redo),
            (true, Some(RunStatus::Running | RunStatus::Failed(_)), _) => Ok(Launch::Retry),
            (true, Some(RunStatus::Pending | RunStatus::Skipped), _) => Ok(Launch::New),
            (true, None, Some(old))
                if !matches!(old.status, RunStatus::Pending | RunStatus::Skipped) =>
            {
                entry.note = Some("definition changed since the last launch".into());
                Ok(Launch::Redo)
            }
            (true, None, _) => Ok(Launch::New),
        };
        actions.push(action);
    }
    Ok((manifest, actions))
}

/// What [`super::runner::run`] would do, one line per run, nothing written: the shell-quoted
/// command line of each run it would start, `# <run>: skipped (...)` for the others.
pub fn dry_run(
    sweep: &Sweep,
    opts: &RunOptions,
    mut build: impl FnMut(&SweepRun, Launch) -> Command,
) -> Result<Vec<String>, SweepError> {
    let previous = Manifest::read(&sweep.dir)?;
    let (_, actions) = plan(sweep, previous.as_ref(), opts)?;
    let lines = sweep
        .runs
        .iter()
        .zip(actions)
        .map(|(run, action)| match action {
            Ok(launch) => display_line(&build(run, launch)),
            Err(SkipReason::Done) => {
                format!("# {}: skipped (done; --overwrite runs it again)", run.name)
            }
            Err(SkipReason::NotSelected) => format!("# {}: skipped (not selected)", run.name),
        });
    Ok(lines.collect())
}

#[cfg(test)]
mod tests;
