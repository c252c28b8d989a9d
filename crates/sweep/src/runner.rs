//! Runs a sweep here: each run a child process, `jobs` at a time, a failed run not stopping the
//! others; the manifest rewritten after every start and finish, so a crashed or stopped sweep
//! can be launched again and picks up where it was.
//!
//! In: a [`Sweep`], [`RunOptions`] (what to start comes from [`super::plan`]), the caller's
//! command builder `FnMut(&SweepRun, Launch) -> Command` and a progress callback. Out:
//! `<sweep dir>/logs/<run>.log` (stdout and stderr, appended per attempt),
//! `manifest.{json,csv}`, a [`SweepOutcome`] listing the failures. Commands are built on the
//! calling thread; worker threads only spawn and wait.
//!
//! Ctrl-C reaches the children too (one process group): each stops as it handles SIGINT, the
//! sweep process ends, and the manifest keeps `running` for them, which the next launch
//! treats as interrupted ([`Launch::Retry`]).

use std::collections::VecDeque;
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Mutex, mpsc};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use super::SweepError;
use super::manifest::{Manifest, RunStatus};
use super::plan::{Launch, RunOptions, SkipReason, plan};
use super::shell::display_line;
use super::spec::{Sweep, SweepRun};

/// What happened to one run, for the caller's progress line.
#[derive(Debug, Clone, PartialEq)]
pub enum ProgressEvent {
    /// Not started.
    Skipped(SkipReason),
    /// Its process started.
    Started(Launch),
    /// Its process ended.
    Finished {
        /// `done` or `failed(..)`.
        status: RunStatus,
        /// Wall time.
        seconds: f64,
        /// Its log file.
        log: PathBuf,
    },
}

/// One progress report; `Display` gives the line to print (`[3/6] wo_traj: done in 41.2 s`).
#[derive(Debug, Clone, PartialEq)]
pub struct Progress<'a> {
    /// The run.
    pub run: &'a SweepRun,
    /// What happened.
    pub event: ProgressEvent,
    /// Runs finished or skipped so far, this one included.
    pub finished: usize,
    /// Runs in the sweep.
    pub total: usize,
}

impl fmt::Display for Progress<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}/{}] {}: ", self.finished, self.total, self.run.name)?;
        match &self.event {
            ProgressEvent::Skipped(SkipReason::Done) => write!(f, "skipped, already done"),
            ProgressEvent::Skipped(SkipReason::NotSelected) => write!(f, "skipped, not selected"),
            ProgressEvent::Started(Launch::New) => write!(f, "started"),
            ProgressEvent::Started(Launch::Retry) => write!(f, "started again (retry)"),
            ProgressEvent::Started(Launch::Redo) => write!(f, "started again (redo)"),
            ProgressEvent::Finished {
                status: RunStatus::Done,
                seconds,
                ..
            } => {
                write!(f, "done in {seconds:.1} s")
            }
            ProgressEvent::Finished {
                status,
                seconds,
                log,
            } => {
                write!(f, "{status} after {seconds:.1} s; see {}", log.display())
            }
        }
    }
}

/// A run that did not finish with status 0.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFailure {
    /// Run name.
    pub name: String,
    /// `failed(code)` or `failed`.
    pub status: RunStatus,
    /// Its log.
    pub log: PathBuf,
    /// Why, when there is no exit code (could not start, killed by a signal).
    pub note: Option<String>,
}

/// The result of [`run`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepOutcome {
    /// Runs that finished with status 0 in this launch.
    pub done: usize,
    /// Runs not started (done earlier, or not selected).
    pub skipped: usize,
    /// Runs that failed in this launch, in the order they finished.
    pub failures: Vec<RunFailure>,
}

struct Job {
    index: usize,
    cmd: Command,
    log: PathBuf,
    header: String,
}

enum Message {
    Started(usize),
    Finished {
        index: usize,
        status: RunStatus,
        seconds: f64,
        note: Option<String>,
    },
}

/// Runs the sweep: reads the previous manifest (if any), skips what is done, starts the rest
/// `opts.jobs` at a time with commands from `build`, and reports every skip, start and finish
/// to `progress` (on the calling thread). Errors only for what stops the whole sweep (bad
/// options, a manifest that cannot be read or written); a failed run is in the outcome. After
/// a manifest write error no new run starts; the running ones are waited for.
pub fn run(
    sweep: &Sweep,
    opts: &RunOptions,
    mut build: impl FnMut(&SweepRun, Launch) -> Command,
    mut progress: impl FnMut(&Progress<'_>),
) -> Result<SweepOutcome, SweepError> {
    // One sweep per folder: a second launch is refused while this one runs.
    let _lock = dyad_fs::lock::FolderLock::acquire(&sweep.dir, "dyad sweep")?;
    let previous = Manifest::read(&sweep.dir)?;
    let (mut manifest, actions) = plan(sweep, previous.as_ref(), opts)?;
    let logs = sweep.dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(|source| SweepError::Write { path: logs, source })?;
    manifest.write(&sweep.dir)?;

    let mut state = State {
        outcome: SweepOutcome::default(),
        finished: 0,
        total: sweep.runs.len(),
        launches: vec![None; sweep.runs.len()],
    };
    let mut queue = VecDeque::new();
    for (index, (run, action)) in sweep.runs.iter().zip(actions).enumerate() {
        match action {
            Err(reason) => {
                state.finished += 1;
                state.outcome.skipped += 1;
                progress(&state.progress(run, ProgressEvent::Skipped(reason)));
            }
            Ok(launch) => {
                state.launches[index] = Some(launch);
                let log = manifest.runs[index].log.clone();
                queue.push_back(Job::new(sweep, run, index, launch, log, &mut build));
            }
        }
    }
    let write_error = run_queue(sweep, &mut manifest, &mut state, queue, opts.jobs, progress);
    match write_error {
        Some(e) => Err(e),
        None => Ok(state.outcome),
    }
}

/// What [`run`] counts while the sweep runs.
struct State {
    outcome: SweepOutcome,
    /// Runs finished or skipped so far.
    finished: usize,
    total: usize,
    /// How each queued run is launched (`None`: skipped).
    launches: Vec<Option<Launch>>,
}

impl State {
    fn progress<'a>(&self, run: &'a SweepRun, event: ProgressEvent) -> Progress<'a> {
        Progress {
            run,
            event,
            finished: self.finished,
            total: self.total,
        }
    }

    /// Records a worker's message in the manifest and the outcome; the run's index and the
    /// event to report.
    fn record(&mut self, manifest: &mut Manifest, message: Message) -> (usize, ProgressEvent) {
        match message {
            Message::Started(index) => {
                manifest.runs[index].status = RunStatus::Running;
                let launch = self.launches[index].expect("only queued runs start");
                (index, ProgressEvent::Started(launch))
            }
            Message::Finished {
                index,
                status,
                seconds,
                note,
            } => {
                self.finished += 1;
                let entry = &mut manifest.runs[index];
                entry.status = status;
                entry.seconds = Some(seconds);
                entry.note = note.clone();
                match status {
                    RunStatus::Done => self.outcome.done += 1,
                    _ => self.outcome.failures.push(RunFailure {
                        name: entry.name.clone(),
                        status,
                        log: entry.log.clone(),
                        note,
                    }),
                }
                let log = entry.log.clone();
                let event = ProgressEvent::Finished {
                    status,
                    seconds,
                    log,
                };
                (index, event)
            }
        }
    }
}

impl Job {
    /// The job of `run`: its command from `build` and the header line of its log.
    fn new(
        sweep: &Sweep,
        run: &SweepRun,
        index: usize,
        launch: Launch,
        log: PathBuf,
        build: &mut impl FnMut(&SweepRun, Launch) -> Command,
    ) -> Job {
        let cmd = build(run, launch);
        let header = format!(
            "==== dyad sweep `{}`: run `{}` ({launch:?}) at unix time {}: {}",
            sweep.name,
            run.name,
            SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            display_line(&cmd)
        );
        Job {
            index,
            cmd,
            log,
            header,
        }
    }
}

/// Runs the queued jobs on `jobs` worker threads. The calling thread hands out jobs one at a
/// time as workers finish, so that after a manifest write error (returned) no new run starts.
fn run_queue(
    sweep: &Sweep,
    manifest: &mut Manifest,
    state: &mut State,
    mut queue: VecDeque<Job>,
    jobs: usize,
    mut progress: impl FnMut(&Progress<'_>),
) -> Option<SweepError> {
    let workers = jobs.min(queue.len());
    let (job_tx, job_rx) = mpsc::channel::<Job>();
    let job_rx = Mutex::new(job_rx);
    let mut in_flight = 0;
    let mut write_error = None;
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        for _ in 0..workers {
            let (tx, job_rx) = (tx.clone(), &job_rx);
            scope.spawn(move || worker(job_rx, tx));
        }
        drop(tx);
        while in_flight < workers {
            let Some(job) = queue.pop_front() else { break };
            job_tx
                .send(job)
                .expect("workers wait for jobs until the sender is dropped");
            in_flight += 1;
        }
        while in_flight > 0 {
            let Ok(message) = rx.recv() else { break };
            if matches!(message, Message::Finished { .. }) {
                in_flight -= 1;
            }
            let (index, event) = state.record(manifest, message);
            if let Err(e) = manifest.write(&sweep.dir) {
                write_error.get_or_insert(e);
            }
            if matches!(event, ProgressEvent::Finished { .. })
                && write_error.is_none()
                && let Some(job) = queue.pop_front()
            {
                job_tx
                    .send(job)
                    .expect("workers wait for jobs until the sender is dropped");
                in_flight += 1;
            }
            progress(&state.progress(&sweep.runs[index], event));
        }
        drop(job_tx);
    });
    write_error
}

/// A worker thread: takes jobs until the job sender is dropped, runs each and reports its
/// start and end.
fn worker(jobs: &Mutex<mpsc::Receiver<Job>>, tx: mpsc::Sender<Message>) {
    loop {
        // The guard drops at the end of this statement: one worker waits at a time, none
        // holds the lock while its run runs.
        let next = jobs.lock().unwrap_or_else(|p| p.into_inner()).recv();
        let Ok(job) = next else { break };
        // A send fails only once the calling thread stopped listening.
        let _ = tx.send(Message::Started(job.index));
        let start = Instant::now();
        let (status, note) = execute(job.cmd, &job.log, &job.header);
        let seconds = start.elapsed().as_secs_f64();
        let _ = tx.send(Message::Finished {
            index: job.index,
            status,
            seconds,
            note,
        });
    }
}

/// Runs one command with stdout and stderr appended to `log` (after `header`); stdin is
/// closed. Returns the status and, when there is no exit code, why.
fn execute(mut cmd: Command, log: &Path, header: &str) -> (RunStatus, Option<String>) {
    let opened = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log);
    let files = opened.and_then(|mut out| {
        writeln!(out, "{header}")?;
        let err = out.try_clone()?;
        Ok((out, err))
    });
    let (out, err) = match files {
        Ok(files) => files,
        Err(e) => {
            return (
                RunStatus::Failed(None),
                Some(format!("cannot write log {}: {e}", log.display())),
            );
        }
    };
    cmd.stdin(Stdio::null()).stdout(out).stderr(err);
    match cmd.status() {
        Ok(status) if status.success() => (RunStatus::Done, None),
        Ok(status) => (RunStatus::Failed(status.code()), signal_note(&status)),
        Err(e) => {
            let program = cmd.get_program().to_string_lossy().into_owned();
            (
                RunStatus::Failed(None),
                Some(format!("could not start `{program}`: {e}")),
            )
        }
    }
}

#[cfg(unix)]
fn signal_note(status: &std::process::ExitStatus) -> Option<String> {
    use std::os::unix::process::ExitStatusExt;
    status.signal().map(|s| format!("killed by signal {s}"))
}

#[cfg(not(unix))]
fn signal_note(_status: &std::process::ExitStatus) -> Option<String> {
    None
}

#[cfg(test)]
mod tests;
