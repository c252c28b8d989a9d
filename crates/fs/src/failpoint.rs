//! Failpoints: named places in the write paths where a test can make the process die (as
//! SIGKILL would leave it) or a write fail (as a full disk or a read-only folder would).
//!
//! In: the environment variable `DYAD_FAILPOINT`, a comma-separated list of entries
//! `NAME[@FILTER][:COUNT][:ACTION]`, read once per process; or, inside one thread (unit tests),
//! [`with`]. Out: [`hit`] aborts the process or returns the injected error when an entry
//! matches; otherwise it costs one relaxed atomic load.
//!
//! - `NAME`: a point, e.g. `atomic.before-rename` (the list is [`POINTS`]).
//! - `FILTER`: only hits whose path contains this text count (`atomic.mid-write@clips/`: in the
//!   middle of a cache clip file).
//! - `COUNT`: the entry fires at its COUNT-th matching hit (1-based, default 1); an error
//!   action then keeps firing on every later hit (a full disk stays full).
//! - `ACTION`: `abort` (default: `std::process::abort`, no destructor, no flush: what a kill
//!   leaves), `enospc` (no space left on device), `eacces` (permission denied), `erofs`
//!   (read-only file system), `stall` (the process stops there, holding whatever it holds,
//!   until it is killed; after [`STALL_LIMIT`] it aborts, so a forgotten one cannot linger).
//!   A test uses `stall` to catch a process at a known point without racing its speed.
//!
//! Example: `DYAD_FAILPOINT=checkpoint.before-marker:3 dyad train ...` dies while writing its
//! third checkpoint, after every weight file is written and before the completion marker.

use std::cell::RefCell;
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Mutex, OnceLock};

/// The environment variable read by [`hit`].
pub const ENV: &str = "DYAD_FAILPOINT";

/// Every failpoint, with where it is.
pub const POINTS: [(&str, &str); 9] = [
    (
        "atomic.write",
        "dyad_fs::atomic::write_atomic, before the temporary file is created",
    ),
    (
        "atomic.mid-write",
        "write_atomic, half of the bytes in the temporary file",
    ),
    (
        "atomic.before-rename",
        "write_atomic, the temporary file written and synced, not yet renamed",
    ),
    (
        "checkpoint.module",
        "a checkpoint's weight or optimiser file, before it is saved",
    ),
    (
        "checkpoint.before-marker",
        "a checkpoint folder with every file but its COMPLETE marker",
    ),
    (
        "checkpoint.before-rename",
        "a complete checkpoint folder not yet renamed into place",
    ),
    (
        "log.append",
        "an append to a log file (`log.jsonl`), before any byte of the line is written",
    ),
    (
        "log.mid-append",
        "an append to a log file, half of the line written (a torn last line)",
    ),
    (
        "log.tensorboard-append",
        "a TensorBoard scalar, before it is handed to the event writer (path: folder/tag)",
    ),
];

/// How long a `stall` failpoint waits to be killed before it aborts.
pub const STALL_LIMIT: std::time::Duration = std::time::Duration::from_secs(600);

/// What a matching entry does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Abort,
    Error(i32),
    /// Wait to be killed (see the module docs).
    Stall,
}

/// One parsed entry of `DYAD_FAILPOINT`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    pub name: String,
    pub filter: Option<String>,
    pub count: u64,
    pub action: Action,
}

/// A `DYAD_FAILPOINT` value that cannot be used: the entry and what is wrong with it (the
/// reason names the entry too).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{ENV}: {reason}")]
pub struct SpecError {
    pub entry: String,
    pub reason: String,
}

/// Parses a `DYAD_FAILPOINT` value; the error names the bad entry.
pub fn parse(spec: &str) -> Result<Vec<Entry>, SpecError> {
    let mut out = Vec::new();
    for raw in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let mut parts = raw.split(':');
        let head = parts.next().unwrap_or_default();
        let (name, filter) = match head.split_once('@') {
            Some((n, f)) => (n, Some(f.to_string())),
            None => (head, None),
        };
        if !POINTS.iter().any(|(p, _)| *p == name) {
            return Err(SpecError {
                entry: raw.to_string(),
                reason: format!(
                    "unknown failpoint `{name}` in `{raw}` (known: {})",
                    POINTS.map(|p| p.0).join(", ")
                ),
            });
        }
        let mut entry = Entry {
            name: name.to_string(),
            filter,
            count: 1,
            action: Action::Abort,
        };
        for part in parts {
            entry.action = match part {
                "abort" => Action::Abort,
                "enospc" => Action::Error(28),
                "eacces" => Action::Error(13),
                "erofs" => Action::Error(30),
                "stall" => Action::Stall,
                n => match n.parse::<u64>() {
                    Ok(c) if c >= 1 => {
                        entry.count = c;
                        continue;
                    }
                    _ => {
                        return Err(SpecError {
                            entry: raw.to_string(),
                            reason: format!(
                                "`{part}` in `{raw}` is neither a count >= 1 nor abort|enospc|eacces|erofs|stall"
                            ),
                        });
                    }
                },
            };
        }
        out.push(entry);
    }
    Ok(out)
}

struct State {
    entries: Vec<Entry>,
    hits: HashMap<usize, u64>,
}

impl State {
    fn check(&mut self, name: &str, path: &Path) -> Option<Action> {
        let text = path.to_string_lossy();
        for (i, e) in self.entries.iter().enumerate() {
            if e.name != name || e.filter.as_deref().is_some_and(|f| !text.contains(f)) {
                continue;
            }
            let n = self.hits.entry(i).or_insert(0);
            *n += 1;
            let fires = match e.action {
                Action::Abort | Action::Stall => *n == e.count,
                Action::Error(_) => *n >= e.count,
            };
            if fires {
                return Some(e.action);
            }
        }
        None
    }
}

/// 0: not read yet, 1: no entries, 2: entries in [`GLOBAL`].
static ENABLED: AtomicU8 = AtomicU8::new(0);
static GLOBAL: OnceLock<Mutex<State>> = OnceLock::new();

thread_local! {
    static LOCAL: RefCell<Option<State>> = const { RefCell::new(None) };
}

fn global() -> Option<&'static Mutex<State>> {
    if ENABLED.load(Ordering::Relaxed) == 1 {
        return None;
    }
    let state = GLOBAL.get_or_init(|| {
        let entries = match std::env::var(ENV) {
            Ok(spec) => parse(&spec).unwrap_or_else(|e| {
                eprintln!("error: {e}");
                std::process::exit(2)
            }),
            Err(_) => Vec::new(),
        };
        ENABLED.store(if entries.is_empty() { 1 } else { 2 }, Ordering::Relaxed);
        Mutex::new(State {
            entries,
            hits: HashMap::new(),
        })
    });
    (ENABLED.load(Ordering::Relaxed) == 2).then_some(state)
}

/// Checks `DYAD_FAILPOINT` (call at start-up, so that a typo is an error before any work).
pub fn check_env() -> Result<(), SpecError> {
    match std::env::var(ENV) {
        Ok(spec) => parse(&spec).map(|_| ()),
        Err(_) => Ok(()),
    }
}

/// Passes the point `name` (on the way to `path`): aborts the process, or returns the
/// injected error, when an entry matches.
pub fn hit(name: &str, path: &Path) -> std::io::Result<()> {
    let local = LOCAL.with(|l| l.borrow_mut().as_mut().map(|s| s.check(name, path)));
    let action = match local {
        Some(a) => a,
        None => global().and_then(|g| g.lock().ok()?.check(name, path)),
    };
    match action {
        None => Ok(()),
        Some(Action::Abort) => {
            eprintln!("failpoint {name} ({}): aborting", path.display());
            std::process::abort()
        }
        Some(Action::Error(code)) => Err(std::io::Error::from_raw_os_error(code)),
        Some(Action::Stall) => {
            eprintln!(
                "failpoint {name} ({}): stalling until killed",
                path.display()
            );
            std::thread::sleep(STALL_LIMIT);
            eprintln!("failpoint {name}: nobody killed this process; aborting");
            std::process::abort()
        }
    }
}

/// Whether any failpoint could fire here (this thread's [`with`] or `DYAD_FAILPOINT`): lets a
/// write path that is one system call in normal runs split itself only under test.
pub fn enabled() -> bool {
    LOCAL.with(|l| l.borrow().is_some()) || global().is_some()
}

/// Runs `f` with `spec` as this thread's failpoints (instead of `DYAD_FAILPOINT`).
pub fn with<T>(spec: &str, f: impl FnOnce() -> T) -> T {
    let entries = parse(spec).expect("a valid failpoint spec");
    LOCAL.with(|l| {
        *l.borrow_mut() = Some(State {
            entries,
            hits: HashMap::new(),
        })
    });
    struct Reset;
    impl Drop for Reset {
        fn drop(&mut self) {
            LOCAL.with(|l| *l.borrow_mut() = None);
        }
    }
    let _reset = Reset;
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_bad_ones_name_the_entry() {
        let e = parse("atomic.mid-write@clips/:2, checkpoint.module:enospc").unwrap();
        assert_eq!(e.len(), 2);
        assert_eq!(e[0].filter.as_deref(), Some("clips/"));
        assert_eq!((e[0].count, e[0].action), (2, Action::Abort));
        assert_eq!((e[1].count, e[1].action), (1, Action::Error(28)));
        let err = parse("atomic.nope").unwrap_err();
        assert_eq!(err.entry, "atomic.nope");
        assert!(
            err.to_string().contains("unknown failpoint `atomic.nope`"),
            "{err}"
        );
        assert!(
            parse("atomic.write:0")
                .unwrap_err()
                .to_string()
                .contains("`0`")
        );
    }

    #[test]
    fn errors_fire_from_the_count_on_and_only_for_matching_paths() {
        with("atomic.write@b.txt:2:eacces", || {
            let (a, b) = (Path::new("/x/a.txt"), Path::new("/x/b.txt"));
            assert!(hit("atomic.write", a).is_ok());
            assert!(hit("atomic.write", b).is_ok());
            assert!(hit("atomic.before-rename", b).is_ok());
            let err = hit("atomic.write", b).unwrap_err();
            assert_eq!(err.raw_os_error(), Some(13));
            assert!(hit("atomic.write", b).is_err());
            assert!(hit("atomic.write", a).is_ok());
        });
        assert!(hit("atomic.write", Path::new("/x/b.txt")).is_ok());
    }
}
