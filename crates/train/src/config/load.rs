//! Reading experiment configs: TOML files layered with `extends`, then `--set` overrides, then
//! typed deserialisation and [`ExperimentConfig::validate`].
//!
//! In: a file path (or a string) and override strings `a.b.c=value`. Out: the validated
//! [`ExperimentConfig`] and the list of files it was built from.
//!
//! - `extends = "base.toml"` (relative to the file that says it) loads the parent first; the
//!   child's tables merge into the parent's key by key, anything else (numbers, strings,
//!   arrays such as `[[data.sources]]`) replaces the parent's value. Chains are followed; a
//!   cycle is an error.
//! - `--set a.b.c=value`: the value is parsed as a TOML value (`5e-4`, `true`, `"self"`,
//!   `[1, 2]`); a bare word that is not valid TOML is taken as a string (`--set
//!   data.window.normalisation=self`). Array elements are addressed by index
//!   (`data.sources.0.weight=0.3`). The type is checked by the typed deserialisation below,
//!   like the file's own values.
//! - Unknown keys and wrong types fail with the dotted path of the key (serde_path_to_error
//!   over `deny_unknown_fields` structs).

use std::path::{Path, PathBuf};

use toml::{Table, Value};

use super::ExperimentConfig;
use crate::error::ConfigError;

/// Where a config came from: the files in load order (the root first) and the overrides.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConfigSource {
    pub files: Vec<PathBuf>,
    pub overrides: Vec<String>,
}

/// Loads `path` with its `extends` chain, applies `overrides` and validates.
pub fn load(
    path: &Path,
    overrides: &[String],
) -> Result<(ExperimentConfig, ConfigSource), ConfigError> {
    let mut files = Vec::new();
    let table = read_layered(path, &mut files, &mut Vec::new())?;
    let name = path.display().to_string();
    let config = finish(table, overrides, &name)?;
    Ok((
        config,
        ConfigSource {
            files,
            overrides: overrides.to_vec(),
        },
    ))
}

/// Loads a config from a string (no `extends`), applies `overrides` and validates.
pub fn load_str(text: &str, overrides: &[String]) -> Result<ExperimentConfig, ConfigError> {
    let table: Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Parse {
            file: "<string>".into(),
            message: e.message().to_string(),
        })?;
    if table.contains_key("extends") {
        return Err(ConfigError::Invalid {
            key: "extends".into(),
            value: table["extends"].to_string(),
            reason: "only config files can extend others".into(),
        });
    }
    finish(table, overrides, "<string>")
}

fn finish(file: Table, overrides: &[String], name: &str) -> Result<ExperimentConfig, ConfigError> {
    // The defaults underneath the file, so that `--set` can address keys the file leaves out
    // (`data.sources.0.weight`); the file merges over them like a child over its parent.
    let mut table = match Value::try_from(ExperimentConfig::default()) {
        Ok(Value::Table(t)) => t,
        _ => unreachable!("ExperimentConfig serialises to a table"),
    };
    merge(&mut table, file);
    for o in overrides {
        apply_override(&mut table, o)?;
    }
    let config: ExperimentConfig =
        serde_path_to_error::deserialize(Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let message = e.into_inner().to_string();
            // The TOML deserialiser appends "in `key`" lines; the key is named already.
            let message = message.lines().next().unwrap_or_default().to_string();
            ConfigError::Key {
                file: name.to_string(),
                key,
                message,
            }
        })?;
    config.validate()?;
    Ok(config)
}

/// Reads `path` and its parents; `chain` collects the files root first, `visiting` holds the
/// canonical paths on the current `extends` path (for cycle detection).
fn read_layered(
    path: &Path,
    chain: &mut Vec<PathBuf>,
    visiting: &mut Vec<PathBuf>,
) -> Result<Table, ConfigError> {
    let canonical = path.canonicalize().map_err(|e| ConfigError::Read {
        path: path.to_path_buf(),
        source: e,
    })?;
    if visiting.contains(&canonical) {
        return Err(ConfigError::Cycle {
            path: path.to_path_buf(),
        });
    }
    visiting.push(canonical);
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
        path: path.to_path_buf(),
        source: e,
    })?;
    let mut table: Table = text.parse().map_err(|e: toml::de::Error| {
        let at = e
            .span()
            .map(|s| format!(" (line {})", text[..s.start].lines().count().max(1)))
            .unwrap_or_default();
        ConfigError::Parse {
            file: path.display().to_string(),
            message: format!("{}{at}", e.message()),
        }
    })?;
    let parent = match table.remove("extends") {
        None => None,
        Some(Value::String(p)) => Some(path.parent().unwrap_or(Path::new(".")).join(p)),
        Some(other) => {
            return Err(ConfigError::Key {
                file: path.display().to_string(),
                key: "extends".into(),
                message: format!("must be a file name string, found {other}"),
            });
        }
    };
    let merged = match parent {
        None => {
            chain.push(path.to_path_buf());
            table
        }
        Some(parent) => {
            let mut base = read_layered(&parent, chain, visiting)?;
            chain.push(path.to_path_buf());
            merge(&mut base, table);
            base
        }
    };
    visiting.pop();
    Ok(merged)
}

/// Merges `child` into `base`: tables key by key, everything else replaced.
fn merge(base: &mut Table, child: Table) {
    for (key, value) in child {
        match (base.get_mut(&key), value) {
            (Some(Value::Table(b)), Value::Table(c)) => merge(b, c),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// Parses the value side of `key=value` as TOML, or as a plain string.
fn parse_value(raw: &str) -> Value {
    let raw = raw.trim();
    match format!("v = {raw}").parse::<Table>() {
        Ok(mut t) => t
            .remove("v")
            .expect("the table has the key it was parsed with"),
        Err(_) => Value::String(raw.to_string()),
    }
}

/// Applies one `a.b.c=value` override.
pub(crate) fn apply_override(table: &mut Table, raw: &str) -> Result<(), ConfigError> {
    let mut root = Value::Table(std::mem::take(table));
    let result = apply_to(&mut root, raw);
    *table = match root {
        Value::Table(t) => t,
        _ => unreachable!("the root stays the table it was built from"),
    };
    result
}

fn apply_to(root: &mut Value, raw: &str) -> Result<(), ConfigError> {
    let bad = |why: &str| ConfigError::Override {
        raw: raw.to_string(),
        reason: why.to_string(),
    };
    let (key, value) = raw
        .split_once('=')
        .ok_or_else(|| bad("expected key=value, e.g. train.lr=1e-4"))?;
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(bad("the key has an empty segment"));
    }
    let value = parse_value(value);
    let (last, path) = parts.split_last().expect("split always yields one part");
    let mut node = root;
    for (depth, part) in path.iter().enumerate() {
        let here = parts[..=depth].join(".");
        node = step_into(node, part, &here).map_err(|why| bad(&why))?;
    }
    let here = parts.join(".");
    match node {
        Value::Table(t) => {
            t.insert(last.to_string(), value);
        }
        Value::Array(items) => {
            let len = items.len();
            let i: usize = last
                .parse()
                .map_err(|_| bad(&format!("`{here}`: the parent is a list; use an index")))?;
            *items
                .get_mut(i)
                .ok_or_else(|| bad(&format!("`{here}`: the list has {len} elements")))? = value;
        }
        _ => return Err(bad(&format!("`{}` is not a table", path.join(".")))),
    }
    Ok(())
}

/// Walks one segment down, creating missing tables (unknown keys are caught later by the
/// typed deserialisation, which names them).
fn step_into<'a>(node: &'a mut Value, part: &str, here: &str) -> Result<&'a mut Value, String> {
    match node {
        Value::Table(t) => Ok(t
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()))),
        Value::Array(items) => {
            let len = items.len();
            let i: usize = part
                .parse()
                .map_err(|_| format!("`{here}`: the parent is a list; use an index"))?;
            items
                .get_mut(i)
                .ok_or_else(|| format!("`{here}`: the list has {len} elements"))
        }
        _ => Err(format!("`{here}` is not a table")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn extends_merges_tables_and_replaces_values() {
        let dir = tempfile::tempdir().unwrap();
        write(
            dir.path(),
            "base.toml",
            "[train]\nlr = 1e-3\nbatch_size = 8\n[model.transformer]\nd_model = 64\nn_heads = 2\n",
        );
        let child = write(
            dir.path(),
            "child.toml",
            "extends = \"base.toml\"\n[train]\nlr = 2e-3\n",
        );
        let (c, source) = load(&child, &[]).unwrap();
        assert_eq!(
            (c.train.lr, c.train.batch_size, c.model.transformer.d_model),
            (2e-3, 8, 64)
        );
        assert_eq!(source.files.len(), 2);
        assert!(source.files[0].ends_with("base.toml"));
    }

    #[test]
    fn an_unreadable_config_keeps_the_io_error_as_its_source() {
        let dir = tempfile::tempdir().unwrap();
        let err = load(&dir.path().join("missing.toml"), &[]).unwrap_err();
        let io = std::error::Error::source(&err).and_then(|e| e.downcast_ref::<std::io::Error>());
        assert_eq!(
            io.map(std::io::Error::kind),
            Some(std::io::ErrorKind::NotFound),
            "{err:?}"
        );
        assert!(err.to_string().starts_with("cannot read config "), "{err}");
    }

    #[test]
    fn extends_cycles_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "a.toml", "extends = \"b.toml\"\n");
        let b = write(dir.path(), "b.toml", "extends = \"a.toml\"\n");
        assert!(matches!(load(&b, &[]), Err(ConfigError::Cycle { .. })));
    }

    #[test]
    fn overrides_are_typed_and_reach_nested_keys_and_lists() {
        let c = load_str(
            "",
            &[
                "train.lr=1e-4".into(),
                "data.window.normalisation=self".into(),
                "model.condition_tokens=\"merged\"".into(),
                "data.sources.0.weight=0.3".into(),
                "experiment.models=[\"motion\"]".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.train.lr, 1e-4);
        assert_eq!(
            c.data.window.normalisation,
            dyad_data::dataset::NormalisationMode::SelfPrimary
        );
        assert_eq!(
            c.model.condition_tokens,
            dyad_model::ConditionTokens::Merged
        );
        assert_eq!(c.data.sources[0].weight, 0.3);
        assert_eq!(c.experiment.models, vec![super::super::ModelKind::Motion]);
    }

    #[test]
    fn typos_and_wrong_types_name_the_key() {
        let err = load_str("[train]\nlrr = 1.0\n", &[])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("`train.lrr`") && err.contains("unknown field"),
            "{err}"
        );
        let err = load_str("", &["train.lr=fast".into()])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("`train.lr`") && err.contains("invalid type"),
            "{err}"
        );
        let err = load_str("", &["model.transformer.d_modle=3".into()])
            .unwrap_err()
            .to_string();
        assert!(err.contains("model.transformer.d_modle"), "{err}");
        let err = load_str("", &["train.lr".into()]).unwrap_err().to_string();
        assert!(err.contains("key=value"), "{err}");
        let err = load_str("", &["data.sources.5.weight=1".into()])
            .unwrap_err()
            .to_string();
        assert!(err.contains("has 1 elements"), "{err}");
        let err = load_str("", &["train.max_steps=0".into()])
            .unwrap_err()
            .to_string();
        assert!(err.contains("train.max_steps"), "{err}");
    }

    #[test]
    fn parse_errors_give_the_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "bad.toml",
            "[train]\nlr = 1e-3\nbatch_size = = 3\n",
        );
        let err = load(&p, &[]).unwrap_err().to_string();
        assert!(err.contains("bad.toml") && err.contains("line 3"), "{err}");
        let err = load(&dir.path().join("missing.toml"), &[])
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing.toml"), "{err}");
    }
}
