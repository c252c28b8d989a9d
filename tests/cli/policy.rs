//! The command-line policy of `docs/cli.md`, checked on every subcommand's `--help` and on
//! what clap refuses while parsing. A new subcommand fails [`every_command_follows_the_policy`]
//! until it is entered in [`COMMANDS`] with what it does.

use crate::common::dyad_output;

/// What a command does, as the policy's rules ask it.
struct Policy {
    /// Writes an output (`-o/--output` and `--overwrite`; rules 1 and 4).
    writes: bool,
    /// Draws random numbers (`--seed`; rule 5).
    draws: bool,
    /// Runs a model (`--threads`; rule 6).
    computes: bool,
}

const fn p(writes: bool, draws: bool, computes: bool) -> Policy {
    Policy {
        writes,
        draws,
        computes,
    }
}

/// Every subcommand and what it does (the table of docs/cli.md).
const COMMANDS: &[(&str, Policy)] = &[
    ("inspect", p(false, false, false)),
    ("retarget", p(true, false, false)),
    ("features", p(true, false, false)),
    ("synth", p(true, true, false)),
    ("prepare", p(true, true, false)),
    ("train", p(true, true, true)),
    ("sweep", p(true, false, true)),
    ("export", p(true, false, false)),
    ("generate", p(true, true, true)),
    ("bench", p(false, true, true)),
    ("metrics", p(true, true, false)),
    // Eval's seeds are its replications 0..R (`-R`): the diffusion noise of each.
    ("eval", p(true, false, true)),
    ("table", p(true, false, false)),
    ("quickstart", p(true, true, true)),
    ("view", p(true, false, false)),
];

fn help(args: &[&str]) -> String {
    let out = dyad_output(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("help is UTF-8")
}

/// The subcommands `dyad --help` lists.
fn subcommands() -> Vec<String> {
    let text = help(&["--help"]);
    let list = text
        .split("Commands:\n")
        .nth(1)
        .expect("dyad --help lists its commands");
    list.lines()
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_string)
        .collect()
}

/// The lines of one section (`Arguments:`, `Options:`) of a help text.
fn section<'a>(text: &'a str, heading: &str) -> Vec<&'a str> {
    match text.split(&format!("{heading}\n")).nth(1) {
        Some(rest) => rest
            .lines()
            .take_while(|l| l.is_empty() || l.starts_with(' '))
            .filter(|l| !l.trim().is_empty())
            .collect(),
        None => Vec::new(),
    }
}

/// Whether the help's options list `flag` (e.g. `--seed`, `-o, --output`) as an option.
fn has_option(text: &str, flag: &str) -> bool {
    section(text, "Options:").iter().any(|l| {
        let l = l.trim_start();
        l.starts_with(&format!("{flag} ")) || l == flag || l.starts_with(&format!("{flag}\n"))
    })
}

/// A clap parse error (exit status 2) naming `flag`, before any work.
fn refused(args: &[&str], flag: &str) {
    let out = dyad_output(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?} was not refused: {stderr}"
    );
    assert!(stderr.contains(flag), "{args:?}: {stderr}");
}

#[test]
fn every_command_follows_the_policy() {
    let listed = subcommands();
    for name in &listed {
        assert!(
            COMMANDS.iter().any(|(c, _)| c == name),
            "`dyad {name}` is not in tests/cli/policy.rs COMMANDS (and docs/cli.md's table)"
        );
    }
    for (name, policy) in COMMANDS {
        assert!(listed.iter().any(|l| l == name), "`dyad {name}` is gone");
        let text = help(&[name, "--help"]);
        let says = |flag| has_option(&text, flag);
        // Rule 1 and 4: outputs are -o/--output, and nothing is replaced without --overwrite.
        assert_eq!(says("-o, --output"), policy.writes, "{name}: -o, --output");
        assert_eq!(says("--overwrite"), policy.writes, "{name}: --overwrite");
        // Rules 5 and 6.
        assert_eq!(says("--seed"), policy.draws, "{name}: --seed");
        assert_eq!(says("--threads"), policy.computes, "{name}: --threads");
        // Rules 2 and 3: a model and a config file are flags, never positional.
        for arg in section(&text, "Arguments:") {
            let arg = arg.trim_start().to_lowercase();
            assert!(
                !arg.starts_with("<model>") && !arg.starts_with("[model]"),
                "{name}: the model is positional"
            );
            assert!(
                !arg.starts_with("<config>") && !arg.starts_with("[config]"),
                "{name}: the config is positional"
            );
        }
        // One spelling per flag: no visible aliases (old spellings are hidden ones).
        assert!(!text.contains("[aliases:"), "{name}: a visible alias");
        // Rule 8: thread counts are checked by clap.
        if policy.computes {
            refused(&[name, "--threads", "0"], "--threads");
        }
        // Rule 7 and 10: every option with values lists them, every default is shown the
        // same way.
        assert!(
            !text.contains("(default:") && !text.contains("Default:"),
            "{name}: a default not written [default: ..]"
        );
    }
}

#[test]
fn ranges_types_and_choices_are_clap_s() {
    // Rule 8: a count of zero is refused while parsing.
    refused(&["sweep", "x.toml", "--jobs", "0"], "--jobs");
    refused(&["eval", "-R", "0"], "--replications");
    refused(&["metrics", "--scale", "0"], "--scale");
    refused(&["retarget", "in", "-o", "out", "--scale", "0"], "--scale");
    // Rule 9: --fps is one type everywhere: whole frames per second of at least 1.
    for cmd in ["features", "retarget"] {
        refused(&[cmd, "in", "-o", "out", "--fps", "0"], "--fps");
        refused(&[cmd, "in", "-o", "out", "--fps", "29.97"], "--fps");
    }
    // Rule 7: a choice is a value enum whose values --help lists.
    let text = help(&["generate", "--help"]);
    let values = text
        .split("--trajectory <TRAJECTORY>")
        .nth(1)
        .expect("generate has --trajectory");
    for value in ["- auto:", "- target:", "- file:"] {
        assert!(values.contains(value), "--trajectory {value}: {text}");
    }
    refused(&["generate", "--trajectory", "path.csv"], "--trajectory");
    // The backend is a value enum too, and the pair constraints are non-negative metres.
    for cmd in ["generate", "eval", "bench"] {
        refused(&[cmd, "--backend", "metal"], "--backend");
    }
    for cmd in ["generate", "eval"] {
        refused(&[cmd, "--min-distance=-1"], "--min-distance");
        refused(&[cmd, "--leash=-0.5"], "--leash");
    }
}

#[test]
fn old_spellings_still_parse() {
    // Hidden aliases: `train --run-dir`, `sweep --out`, `train <config>`, `export <model>`
    // get past clap (and then fail on the missing files, not on the arguments).
    for args in [
        &["train", "no-such.toml", "--run-dir", "r"][..],
        &["sweep", "no-such.toml", "--out", "o"],
        &["export", "no-such-run", "-o", "b"],
    ] {
        let out = dyad_output(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        let last = stderr.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("error:") && last.contains("no-such"),
            "{args:?}: {stderr}"
        );
    }
    // The positional model says what to write instead.
    let out = dyad_output(&["export", "no-such-run", "-o", "b"]);
    assert!(
        String::from_utf8_lossy(&out.stderr).starts_with(
            "warning: `dyad export <model>` is deprecated; write `dyad export --model"
        ),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
