//! POSIX shell quoting, and a `std::process::Command` written as one shell command line (for
//! `--dry-run`, the log headers and the Slurm script).
//!
//! In: strings, or a `Command` (program, arguments, environment changes, working dir).
//! Out: text that `sh`/`bash` parse back into exactly those words.

use std::ffi::OsStr;
use std::process::Command;

/// `s` as one shell word: unchanged when it holds only characters no shell treats specially
/// (`A-Za-z0-9` and `_-./=:,+@`), else in single quotes with each `'` written `'\''` (POSIX
/// "Shell Command Language" 2.2.3: nothing is special inside single quotes except `'`).
pub fn quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=:,+@".contains(c));
    if plain {
        s.to_owned()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The command word: like [`quote`], but a word with `=` is quoted too, since an unquoted
/// `a=b` in command position is a variable assignment, not a program.
fn quote_program(s: &str) -> String {
    if s.contains('=') {
        format!("'{}'", s.replace('\'', "'\\''"))
    } else {
        quote(s)
    }
}

/// Why a [`Command`] cannot be written as a shell line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShellError {
    /// A part is not UTF-8 (a script is text).
    #[error("{what} {value} is not valid UTF-8")]
    NotUtf8 {
        /// Which part: "argument", "program", ...
        what: &'static str,
        /// The part, shown lossily and quoted.
        value: String,
    },
    /// `env PROGRAM` would read a program name with `=` as a variable.
    #[error("program {program:?} contains `=`, which `env` reads as a variable")]
    ProgramWithEquals {
        /// The program.
        program: String,
    },
}

fn utf8<'a>(s: &'a OsStr, what: &'static str) -> Result<&'a str, ShellError> {
    s.to_str().ok_or_else(|| ShellError::NotUtf8 {
        what,
        value: format!("{s:?}"),
    })
}

/// `cmd` as a shell command line: `[cd -- DIR && ][env -u K1 'K2=V' ]program args...`. Only
/// what `Command` exposes is written (program, arguments, variables set or removed, working
/// dir); stdio and `env_clear` are not. Errors when a part is not UTF-8.
pub fn command_line(cmd: &Command) -> Result<String, ShellError> {
    let mut words = Vec::new();
    let envs: Vec<_> = cmd.get_envs().collect();
    if !envs.is_empty() {
        // `env` takes its options (`-u`) before the assignments.
        words.push("env".to_owned());
        for (key, _) in envs.iter().filter(|(_, value)| value.is_none()) {
            words.extend([
                "-u".to_owned(),
                quote(utf8(key, "environment variable name")?),
            ]);
        }
        for (key, value) in envs.iter().filter_map(|(k, v)| v.map(|v| (k, v))) {
            let key = utf8(key, "environment variable name")?;
            let value = utf8(value, "environment variable value")?;
            words.push(quote(&format!("{key}={value}")));
        }
        let program = utf8(cmd.get_program(), "program")?;
        if program.contains('=') {
            return Err(ShellError::ProgramWithEquals {
                program: program.to_owned(),
            });
        }
        words.push(quote(program));
    } else {
        words.push(quote_program(utf8(cmd.get_program(), "program")?));
    }
    for arg in cmd.get_args() {
        words.push(quote(utf8(arg, "argument")?));
    }
    let line = words.join(" ");
    match cmd.get_current_dir() {
        Some(dir) => {
            let dir = utf8(dir.as_os_str(), "working dir")?;
            Ok(format!("cd -- {} && {line}", quote(dir)))
        }
        None => Ok(line),
    }
}

/// [`command_line`] for display: parts that are not UTF-8 are shown lossily.
pub fn display_line(cmd: &Command) -> String {
    command_line(cmd).unwrap_or_else(|_| {
        let mut words = vec![cmd.get_program().to_string_lossy().into_owned()];
        words.extend(cmd.get_args().map(|a| quote(&a.to_string_lossy())));
        words.join(" ")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `line` with `sh -c` and returns stdout, or None when there is no `sh`.
    fn sh(line: &str) -> Option<String> {
        let out = Command::new("sh").arg("-c").arg(line).output().ok()?;
        assert!(
            out.status.success(),
            "`{line}` failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        Some(String::from_utf8(out.stdout).expect("test output is UTF-8"))
    }

    #[test]
    fn quoting_leaves_plain_words_and_wraps_the_rest() {
        assert_eq!(quote("train.lr=0.0001"), "train.lr=0.0001");
        assert_eq!(quote("runs/sweeps/a-b_c"), "runs/sweeps/a-b_c");
        assert_eq!(quote(""), "''");
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), r"'it'\''s'");
        assert_eq!(quote("~/x"), "'~/x'");
        assert_eq!(quote_program("a=b"), "'a=b'");
    }

    #[test]
    fn the_shell_reads_back_the_same_words() {
        let nasty = [
            "plain",
            "a b",
            "it's",
            "\"dq\"",
            "$HOME",
            "`id`",
            "a\nb",
            "*",
            "-n",
            "",
            "x=\"y z\"",
            "back\\slash",
            "semi;colon",
            "!bang",
            "tab\there",
            "~",
        ];
        let mut cmd = Command::new("printf");
        cmd.arg("<%s>\n").args(nasty);
        let line = command_line(&cmd).expect("all UTF-8");
        let Some(out) = sh(&line) else {
            eprintln!("note: no `sh` here; shell round trip not checked");
            return;
        };
        let expected: String = nasty.iter().map(|w| format!("<{w}>\n")).collect();
        assert_eq!(out, expected, "line was: {line}");
    }

    #[test]
    fn environment_and_working_dir_are_written() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut cmd = Command::new("sh");
        cmd.args([
            "-c",
            "printf '%s|%s|%s' \"$A\" \"${B-unset}\" \"$(pwd -P)\"",
        ])
        .env("A", "x y")
        .env_remove("B")
        .current_dir(dir.path());
        let line = command_line(&cmd).expect("all UTF-8");
        assert!(line.starts_with("cd -- "), "{line}");
        let Some(out) = sh(&format!("B=set; export B; {line}")) else {
            eprintln!("note: no `sh` here; the `cd` and environment round trip not checked");
            return;
        };
        let real = dir.path().canonicalize().expect("temp dir exists");
        assert_eq!(out, format!("x y|unset|{}", real.display()));
    }

    #[cfg(unix)]
    #[test]
    fn non_utf8_arguments_are_refused_for_scripts_and_shown_for_display() {
        use std::os::unix::ffi::OsStrExt;
        let mut cmd = Command::new("dyad");
        cmd.arg(OsStr::from_bytes(b"bad\xff"));
        let err = command_line(&cmd).expect_err("not UTF-8");
        assert!(
            matches!(
                &err,
                ShellError::NotUtf8 {
                    what: "argument",
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("argument"), "{err}");
        assert!(display_line(&cmd).starts_with("dyad 'bad"));
    }
}
