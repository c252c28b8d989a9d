//! A small fuzzer on stable Rust, shared by the `fuzz_*` test binaries (the train crate's
//! includes it by path).
//!
//! In: a target name, seed inputs (valid files), a dictionary of tokens of the format, and a
//! check `&[u8] -> Result<(), label>` that runs the parser. Out: a [`Report`] (printed, and
//! written as JSON to `$CARGO_TARGET_TMPDIR/fuzz-report/<name>.json`); the test fails on any
//! panic, and the process aborts, naming the input, on a hang or a huge allocation.
//!
//! - Inputs: each seed mutated 1-4 times by byte flips, interesting bytes, span deletion,
//!   duplication, truncation, dictionary tokens, numbers swapped for huge/NaN/negative ones,
//!   little-endian integers overwritten (binary headers), deep nesting, splices of two inputs,
//!   and the empty input. Inputs that hit a new error label join the corpus (up to 512), so
//!   later mutations start past the first check.
//! - `DYAD_FUZZ_CASES` (default: the CI count given by the caller), `DYAD_FUZZ_SEED`,
//!   `DYAD_FUZZ_TARGET` (run only that target), `DYAD_FUZZ_TIME_LIMIT_MS` (per input, default
//!   2000), `DYAD_FUZZ_ALLOC_LIMIT_MB` (largest single allocation, default 1024),
//!   `DYAD_FUZZ_SECONDS` (stop after this long even if fewer inputs ran; the report says how
//!   many did), `DYAD_FUZZ_PROGRESS` (print a progress line every this many inputs).
//! - Regression inputs: every file in `tests/fuzz_cases/<name>/` of the calling crate runs
//!   first; a panicking input is saved under `$CARGO_TARGET_TMPDIR/fuzz-crashes/`.
//!
//! The binary must install the allocation guard: `#[global_allocator] static A: Guard = Guard;`.

#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

static LARGEST: AtomicUsize = AtomicUsize::new(0);
static OVER: AtomicUsize = AtomicUsize::new(0);
static LIMIT: AtomicUsize = AtomicUsize::new(usize::MAX);

/// Records the largest single allocation; one above the limit parks its thread, and the
/// watchdog reports the input and aborts.
pub struct Guard;

fn note(size: usize) {
    LARGEST.fetch_max(size, Ordering::Relaxed);
    if size > LIMIT.load(Ordering::Relaxed) {
        OVER.store(size, Ordering::SeqCst);
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    }
}

// SAFETY: every method forwards to the system allocator unchanged; the guard only records
// sizes. The workspace denies `unsafe_code`; a counting allocator cannot be written without it.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Guard {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// One target at a time per binary (the allocation figures are process-wide).
static SERIAL: Mutex<()> = Mutex::new(());

/// What a run found.
#[derive(Debug)]
pub struct Report {
    pub name: String,
    pub inputs: u64,
    pub seconds: f64,
    pub ok: u64,
    pub errors: BTreeMap<String, u64>,
    pub panics: Vec<(PathBuf, String)>,
    pub largest_allocation: usize,
    pub slowest_ms: f64,
}

impl Report {
    fn json(&self) -> String {
        let errors: Vec<String> = self
            .errors
            .iter()
            .map(|(k, v)| format!("{}:{v}", serde_json::to_string(k).unwrap()))
            .collect();
        format!(
            "{{\"target\":{:?},\"inputs\":{},\"seconds\":{:.3},\"inputs_per_second\":{:.0},\"ok\":{},\"ok_share\":{:.4},\"error_labels\":{},\"panics\":{},\"hangs\":0,\"largest_allocation_bytes\":{},\"slowest_input_ms\":{:.3},\"errors\":{{{}}}}}\n",
            self.name,
            self.inputs,
            self.seconds,
            self.inputs as f64 / self.seconds.max(1e-9),
            self.ok,
            self.ok as f64 / self.inputs.max(1) as f64,
            self.errors.len(),
            self.panics.len(),
            self.largest_allocation,
            self.slowest_ms,
            errors.join(",")
        )
    }
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

/// A label for an error: its Debug variant name and its message with numbers folded and
/// quoted text (paths, tokens, keys) replaced by `_`, cut after two quoted parts, so that
/// `line 3` and `line 7` (or two bad tokens at one check) count as one kind: the labels
/// count the checks that inputs reached.
pub fn label<E: std::fmt::Debug + std::fmt::Display>(e: &E) -> String {
    let debug = format!("{e:?}");
    let variant: String = debug
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    let message = e.to_string();
    let mut folded = String::new();
    let (mut in_digits, mut quoted) = (false, 0);
    let mut chars = message.chars();
    while let Some(c) = chars.next() {
        if folded.len() >= 60 {
            break;
        }
        if c == '`' || c == '"' || c == '\'' {
            // Skip to the closing quote; an unclosed one ends the label.
            if !chars.by_ref().any(|d| d == c) {
                break;
            }
            folded.push('_');
            quoted += 1;
            if quoted == 2 {
                break;
            }
            continue;
        }
        if c.is_ascii_digit() {
            if !in_digits {
                folded.push('N');
            }
            in_digits = true;
            continue;
        }
        in_digits = false;
        folded.push(c);
    }
    format!("{variant}: {}", folded.trim_end())
}

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

const NUMBERS: [&str; 16] = [
    "0",
    "-1",
    "-0",
    "1e309",
    "-1e309",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "4294967296",
    "18446744073709551616",
    "1000000000000",
    "99999999999999999999999",
    "0.0000000000000000001",
    "2147483648",
    "1e-320",
];

const BYTES: [u8; 14] = [
    0, 0xff, 0x7f, 0x80, b'\n', b'\r', b'{', b'}', b'[', b'"', b' ', b'-', b'.', 0xc3,
];

const INTS: [u64; 9] = [
    0,
    1,
    0xff,
    0xffff,
    0x7fff_ffff,
    0xffff_ffff,
    1_000_000_000_000,
    u64::MAX,
    1 << 40,
];

fn mutate(rng: &mut Rng, input: &mut Vec<u8>, dict: &[&[u8]], other: &[u8]) {
    let pos = |rng: &mut Rng, v: &Vec<u8>| rng.below(v.len() + 1);
    match rng.below(12) {
        0 if !input.is_empty() => {
            let i = rng.below(input.len());
            input[i] ^= 1 << rng.below(8);
        }
        1 if !input.is_empty() => {
            let i = rng.below(input.len());
            input[i] = BYTES[rng.below(BYTES.len())];
        }
        2 if !input.is_empty() => {
            let a = rng.below(input.len());
            let b = (a + 1 + rng.below(64)).min(input.len());
            input.drain(a..b);
        }
        3 if !input.is_empty() => {
            let a = rng.below(input.len());
            let b = (a + 1 + rng.below(256)).min(input.len());
            let span = input[a..b].to_vec();
            let at = pos(rng, input);
            input.splice(at..at, span);
        }
        4 => {
            let at = pos(rng, input);
            input.truncate(at);
        }
        5 if !dict.is_empty() => {
            let token = dict[rng.below(dict.len())];
            let at = pos(rng, input);
            input.splice(at..at, token.iter().copied());
        }
        6 | 7 => {
            // A number (a run of digits, maybe with sign, point, exponent) swapped for a
            // hostile one.
            let starts: Vec<usize> = (0..input.len())
                .filter(|&i| {
                    input[i].is_ascii_digit() && (i == 0 || !input[i - 1].is_ascii_digit())
                })
                .collect();
            if starts.is_empty() {
                return;
            }
            let a = starts[rng.below(starts.len())];
            let mut b = a;
            while b < input.len() && (input[b].is_ascii_digit() || b".eE+-".contains(&input[b])) {
                b += 1;
            }
            let n = NUMBERS[rng.below(NUMBERS.len())].as_bytes();
            input.splice(a..b, n.iter().copied());
        }
        8 if input.len() >= 8 => {
            // A little-endian integer of a binary header overwritten.
            let width = [2usize, 4, 8][rng.below(3)];
            let limit = input.len().min(128).saturating_sub(width);
            let at = rng.below(limit + 1) & !(width - 1);
            let v = INTS[rng.below(INTS.len())].to_le_bytes();
            if at + width <= input.len() {
                input[at..at + width].copy_from_slice(&v[..width]);
            }
        }
        9 => {
            // Deep nesting or a long run of one token.
            let unit: &[u8] = match rng.below(4) {
                0 => b"[",
                1 => b"{",
                2 if !dict.is_empty() => dict[rng.below(dict.len())],
                _ => b"a = [",
            };
            let times = 1 + rng.below(20_000);
            let at = pos(rng, input);
            let run: Vec<u8> = unit
                .iter()
                .copied()
                .cycle()
                .take(unit.len() * times)
                .collect();
            input.splice(at..at, run);
        }
        10 if !other.is_empty() => {
            let a = pos(rng, input);
            let b = rng.below(other.len());
            input.truncate(a);
            input.extend_from_slice(&other[b..]);
        }
        11 if rng.below(16) == 0 => input.clear(),
        _ => {
            if !input.is_empty() {
                let i = rng.below(input.len());
                input[i] = rng.next() as u8;
            }
        }
    }
}

/// Runs `cases` inputs (or `DYAD_FUZZ_CASES`) through `check`; fails the test on panics.
pub fn fuzz(
    name: &str,
    ci_cases: u64,
    seeds: Vec<Vec<u8>>,
    dict: &[&[u8]],
    cases_dir: &Path,
    check: impl Fn(&[u8]) -> Result<(), String>,
) -> Option<Report> {
    if std::env::var("DYAD_FUZZ_TARGET").is_ok_and(|t| t != name) {
        eprintln!("fuzz {name}: skipped (DYAD_FUZZ_TARGET)");
        return None;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let cases = env_u64("DYAD_FUZZ_CASES").unwrap_or(ci_cases);
    let time_limit = Duration::from_millis(env_u64("DYAD_FUZZ_TIME_LIMIT_MS").unwrap_or(2000));
    let alloc_limit = (env_u64("DYAD_FUZZ_ALLOC_LIMIT_MB").unwrap_or(1024) as usize) << 20;
    let mut rng = Rng(env_u64("DYAD_FUZZ_SEED").unwrap_or(0xd1ad) ^ fnv(name.as_bytes()) | 1);
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));

    // The watchdog: a hang or a huge allocation saves the input and aborts the process.
    let current = Arc::new(Mutex::new(Vec::<u8>::new()));
    let started = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicBool::new(false));
    let epoch = Instant::now();
    let watchdog = {
        let (current, started, done) = (current.clone(), started.clone(), done.clone());
        let (name, out) = (name.to_string(), out.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
                let s = started.load(Ordering::SeqCst);
                let over = OVER.load(Ordering::SeqCst);
                let hung =
                    s > 0 && epoch.elapsed().as_millis() as u64 > s + time_limit.as_millis() as u64;
                if hung || over > 0 {
                    let input = current.lock().map(|c| c.clone()).unwrap_or_default();
                    let dir = out.join("fuzz-crashes");
                    let _ = std::fs::create_dir_all(&dir);
                    let path = dir.join(format!("{name}-{}.bin", fnv(&input)));
                    let _ = std::fs::write(&path, &input);
                    if hung {
                        eprintln!(
                            "fuzz {name}: HANG: an input ran over {time_limit:?}; saved as {}",
                            path.display()
                        );
                    } else {
                        eprintln!(
                            "fuzz {name}: an input asked for one allocation of {over} bytes (limit {alloc_limit}); saved as {}",
                            path.display()
                        );
                    }
                    std::process::abort();
                }
            }
        })
    };

    let previous_hook = std::panic::take_hook();
    let panic_message = Arc::new(Mutex::new(String::new()));
    {
        let panic_message = panic_message.clone();
        std::panic::set_hook(Box::new(move |info| {
            if let Ok(mut m) = panic_message.lock() {
                *m = info.to_string();
            }
        }));
    }

    let mut regressions: Vec<Vec<u8>> = std::fs::read_dir(cases_dir.join(name))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| std::fs::read(e.path()).ok())
        .collect();
    let n_regressions = regressions.len() as u64;
    let mut corpus = seeds.clone();
    let mut report = Report {
        name: name.into(),
        inputs: 0,
        seconds: 0.0,
        ok: 0,
        errors: BTreeMap::new(),
        panics: Vec::new(),
        largest_allocation: 0,
        slowest_ms: 0.0,
    };
    LARGEST.store(0, Ordering::SeqCst);
    LIMIT.store(alloc_limit, Ordering::SeqCst);
    let t0 = Instant::now();
    let total = cases + n_regressions + seeds.len() as u64;
    let budget = env_u64("DYAD_FUZZ_SECONDS").map(Duration::from_secs);
    let progress = env_u64("DYAD_FUZZ_PROGRESS").filter(|&n| n > 0);
    for i in 0..total {
        if budget.is_some_and(|b| t0.elapsed() > b) {
            eprintln!("fuzz {name}: stopped after DYAD_FUZZ_SECONDS");
            break;
        }
        if progress.is_some_and(|n| i > 0 && i % n == 0) {
            eprintln!(
                "fuzz {name}: {i} inputs in {:.0} s, {} error kinds, {} panics",
                t0.elapsed().as_secs_f64(),
                report.errors.len(),
                report.panics.len()
            );
        }
        let input = if let Some(r) = regressions.pop() {
            r
        } else if (i as usize) < n_regressions as usize + seeds.len() {
            seeds[i as usize - n_regressions as usize].clone()
        } else {
            let mut input = corpus[rng.below(corpus.len())].clone();
            let other = &corpus[rng.below(corpus.len())];
            // Mostly one or two mutations, so that many inputs get past the first checks.
            let n = 1 + rng.below(4).min(rng.below(4));
            for _ in 0..n {
                mutate(&mut rng, &mut input, dict, other);
            }
            input
        };
        if let Ok(mut c) = current.lock() {
            c.clear();
            c.extend_from_slice(&input);
        }
        let begin = Instant::now();
        started.store(epoch.elapsed().as_millis() as u64 + 1, Ordering::SeqCst);
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| check(&input)));
        started.store(0, Ordering::SeqCst);
        report.slowest_ms = report.slowest_ms.max(begin.elapsed().as_secs_f64() * 1e3);
        report.inputs += 1;
        match result {
            Ok(Ok(())) => report.ok += 1,
            Ok(Err(label)) => {
                let n = report.errors.entry(label).or_insert(0);
                *n += 1;
                if *n == 1 && corpus.len() < 512 {
                    corpus.push(input);
                }
            }
            Err(_) => {
                let dir = out.join("fuzz-crashes");
                let _ = std::fs::create_dir_all(&dir);
                let path = dir.join(format!("{name}-{}.bin", fnv(&input)));
                let _ = std::fs::write(&path, &input);
                let message = panic_message.lock().map(|m| m.clone()).unwrap_or_default();
                if report.panics.len() < 20 {
                    report.panics.push((path, message));
                }
            }
        }
    }
    report.seconds = t0.elapsed().as_secs_f64();
    report.largest_allocation = LARGEST.load(Ordering::SeqCst);
    LIMIT.store(usize::MAX, Ordering::SeqCst);
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    std::panic::set_hook(previous_hook);

    let dir = out.join("fuzz-report");
    let _ = std::fs::create_dir_all(&dir);
    let _ = std::fs::write(dir.join(format!("{name}.json")), report.json());
    let mut top: Vec<(&String, &u64)> = report.errors.iter().collect();
    top.sort_by(|a, b| b.1.cmp(a.1));
    eprintln!(
        "fuzz {name}: {} inputs ({n_regressions} regression cases) in {:.1} s ({:.0}/s), Ok {:.1}%, {} error kinds, {} panics, 0 hangs, largest allocation {:.1} KiB, slowest input {:.1} ms",
        report.inputs,
        report.seconds,
        report.inputs as f64 / report.seconds.max(1e-9),
        100.0 * report.ok as f64 / report.inputs.max(1) as f64,
        report.errors.len(),
        report.panics.len(),
        report.largest_allocation as f64 / 1024.0,
        report.slowest_ms
    );
    for (label, n) in top.iter().take(8) {
        eprintln!("    {n:>9}  {label}");
    }
    assert!(
        report.panics.is_empty(),
        "fuzz {name}: {} panics, e.g. {:?}",
        report.panics.len(),
        report.panics.first()
    );
    Some(report)
}

/// The workspace's one FNV-1a (the same hash this file wrote by hand before).
fn fnv(bytes: &[u8]) -> u64 {
    dyad_fs::hash::fnv1a_64(bytes)
}
