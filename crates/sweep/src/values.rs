//! TOML values written back out, two ways: as the value half of a `key=value` override (valid
//! TOML on one line, so the trainer's `--set` parser reads back exactly the value the sweep file
//! held) and as a short, safe piece of a run folder name (`lr1e-4`, `condition_tokens-merged`).
//!
//! In: a `toml::Value` (and its dotted key). Out: `String`s. No I/O.

use toml::Value;

/// Longest value text kept verbatim in a run name; longer (or lossy) values are cut and given
/// a hash suffix so that names stay short and distinct values stay distinct.
pub const MAX_NAME_VALUE_CHARS: usize = 24;

/// Longest run name accepted (folder names are limited to 255 bytes on common file systems;
/// the rest is head room for `<run>-<grid point>` and log file suffixes).
pub const MAX_RUN_NAME_CHARS: usize = 160;

/// `key=value` with the value as one line of TOML: strings quoted and escaped, floats with
/// TOML's spelling (`1.0`, `0.0001`, `nan`, `inf`), arrays and inline tables spelled out.
pub fn override_text(key: &str, value: &Value) -> String {
    format!("{key}={}", value_text(value))
}

/// One line of TOML for `value` (the right-hand side of `x = ...`).
pub fn value_text(value: &Value) -> String {
    match value {
        Value::String(s) => basic_string(s),
        Value::Integer(i) => i.to_string(),
        // toml's own writer handles `nan`, `inf` and the `.0` that keeps `1.0` a float.
        Value::Float(_) => value.to_string(),
        Value::Boolean(b) => b.to_string(),
        Value::Datetime(d) => d.to_string(),
        Value::Array(items) => {
            let items: Vec<String> = items.iter().map(value_text).collect();
            format!("[{}]", items.join(", "))
        }
        Value::Table(table) if table.is_empty() => "{}".to_owned(),
        Value::Table(table) => {
            let pairs: Vec<String> = table
                .iter()
                .map(|(k, v)| format!("{} = {}", table_key(k), value_text(v)))
                .collect();
            format!("{{ {} }}", pairs.join(", "))
        }
    }
}

/// A TOML basic string (`"..."`) for `s` on one line. Escapes per TOML 1.0 "String": quote,
/// backslash and every control character other than tab (U+0000-U+001F, U+007F).
fn basic_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push('\t'),
            c if (c as u32) < 0x20 || c as u32 == 0x7f => {
                out.push_str(&format!("\\u{:04X}", c as u32));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn table_key(key: &str) -> String {
    if is_bare_key(key) {
        key.to_owned()
    } else {
        basic_string(key)
    }
}

/// A TOML bare key segment: `A-Za-z0-9_-`, not empty.
pub fn is_bare_key(segment: &str) -> bool {
    !segment.is_empty()
        && segment
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// A dotted config key (`model.transformer.d_model`): bare segments joined by dots.
pub fn is_dotted_key(key: &str) -> bool {
    key.split('.').all(is_bare_key)
}

/// Whether `name` can be a run or sweep folder name: `A-Za-z0-9._-`, not starting with `.` or
/// `-`, at most [`MAX_RUN_NAME_CHARS`] characters.
pub fn is_safe_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= MAX_RUN_NAME_CHARS
        && !name.starts_with(['.', '-'])
        && name.chars().all(is_name_char)
}

fn is_name_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')
}

/// The name piece for one grid value: the key's last segment, then the value. Numbers follow
/// the segment directly (`lr1e-4`, `d_model256`, `shift-2`); other values after a `-`
/// (`partner_motion-false`, `normalisation-self`). Characters outside `A-Za-z0-9._-` become
/// `-`; a value that lost characters that way, or is longer than [`MAX_NAME_VALUE_CHARS`], is
/// cut and gets `-` plus 8 hex digits of the FNV-1a hash of its TOML text, so that different
/// values of one key give different names.
pub fn name_part(key: &str, value: &Value) -> String {
    let segment = key.rsplit('.').next().unwrap_or(key);
    let (raw, joiner) = match value {
        Value::Integer(i) => (i.to_string(), ""),
        Value::Float(f) => (short_float(*f), ""),
        Value::String(s) => (s.clone(), "-"),
        Value::Boolean(b) => (b.to_string(), "-"),
        other => (value_text(other), "-"),
    };
    let cleaned: String = raw
        .chars()
        .map(|c| if is_name_char(c) { c } else { '-' })
        .collect();
    let piece = if cleaned == raw && !raw.is_empty() && raw.len() <= MAX_NAME_VALUE_CHARS {
        raw
    } else {
        let cut: String = cleaned.chars().take(MAX_NAME_VALUE_CHARS).collect();
        let hash = format!("{:08x}", fnv1a_32(value_text(value).as_bytes()));
        if cut.is_empty() {
            hash
        } else {
            format!("{cut}-{hash}")
        }
    };
    format!("{segment}{joiner}{piece}")
}

/// The shorter of Rust's plain and scientific spellings: `1e-4` rather than `0.0001`, `0.5`
/// rather than `5e-1`, `1` for `1.0`.
fn short_float(f: f64) -> String {
    if f.is_nan() {
        return "nan".to_owned();
    }
    if f.is_infinite() {
        return if f > 0.0 { "inf" } else { "-inf" }.to_owned();
    }
    let plain = format!("{f}");
    let sci = format!("{f:e}");
    if sci.len() < plain.len() { sci } else { plain }
}

/// 64-bit FNV-1a ([`dyad_fs::hash`]) folded to 32 bits by xor of the halves. Stable across
/// platforms and Rust versions, unlike `std`'s `DefaultHasher`.
fn fnv1a_32(bytes: &[u8]) -> u32 {
    let h = dyad_fs::hash::fnv1a_64(bytes);
    (h ^ (h >> 32)) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_value(text: &str) -> Value {
        let table: toml::Table = toml::from_str(&format!("v = {text}"))
            .unwrap_or_else(|e| panic!("`{text}` is not TOML: {e}"));
        table["v"].clone()
    }

    #[test]
    fn override_values_round_trip_through_toml() {
        let doc = r#"
            a = 1e-4
            b = 5e-4
            c = 1.0
            d = -3
            e = true
            f = "merged"
            g = "it's \"quoted\"\n\ttab \\ back \u007f del \u0001"
            h = [256, 512]
            i = [["x", 1.5], []]
            j = { x = 1, "odd key" = "s", nested = { k = false } }
            k = 1979-05-27T07:32:00Z
            l = inf
            m = {}
        "#;
        let table: toml::Table = toml::from_str(doc).expect("test document is TOML");
        for (key, value) in &table {
            let text = value_text(value);
            assert!(
                !text.contains('\n'),
                "{key}: override text must be one line: {text}"
            );
            assert_eq!(&parse_value(&text), value, "{key} via `{text}`");
        }
        assert_eq!(value_text(&Value::Float(f64::NAN)), "nan");
        assert_eq!(
            override_text("train.lr", &Value::Float(1e-4)),
            "train.lr=0.0001"
        );
        assert_eq!(
            override_text("model.condition_tokens", &Value::String("merged".into())),
            r#"model.condition_tokens="merged""#
        );
    }

    #[test]
    fn name_parts_are_short_and_readable() {
        assert_eq!(name_part("train.lr", &Value::Float(1e-4)), "lr1e-4");
        assert_eq!(name_part("train.lr", &Value::Float(5e-4)), "lr5e-4");
        assert_eq!(name_part("train.lr", &Value::Float(0.5)), "lr0.5");
        assert_eq!(name_part("train.lr", &Value::Float(1.5e-4)), "lr1.5e-4");
        assert_eq!(name_part("x", &Value::Float(2.0)), "x2");
        assert_eq!(name_part("x", &Value::Float(f64::NEG_INFINITY)), "x-inf");
        assert_eq!(
            name_part("model.transformer.d_model", &Value::Integer(256)),
            "d_model256"
        );
        assert_eq!(name_part("a.shift", &Value::Integer(-2)), "shift-2");
        assert_eq!(
            name_part("m.partner_motion", &Value::Boolean(false)),
            "partner_motion-false"
        );
        assert_eq!(name_part("n", &Value::String("self".into())), "n-self");
    }

    #[test]
    fn lossy_or_long_values_get_a_distinguishing_hash() {
        let a = name_part("k", &Value::String("a b".into()));
        let b = name_part("k", &Value::String("a/b".into()));
        let c = name_part("k", &Value::String("a-b".into()));
        assert!(
            a.starts_with("k-a-b-") && a.len() == "k-a-b-".len() + 8,
            "{a}"
        );
        assert_ne!(a, b);
        assert_eq!(c, "k-a-b");
        let long = name_part("k", &Value::String("x".repeat(100)));
        assert_eq!(long.len(), 2 + MAX_NAME_VALUE_CHARS + 9, "{long}");
        let arr = name_part("k", &parse_value("[1, 2]"));
        assert!(arr.starts_with("k--1--2--") && is_safe_name(&arr), "{arr}");
        assert_ne!(arr, name_part("k", &parse_value("[1, 3]")));
        let empty = name_part("k", &Value::String(String::new()));
        assert_eq!(empty.len(), 2 + 8, "{empty}");
        // Hash pinned so that run names do not change between versions (FNV-1a of `"a b"`).
        assert_eq!(a, format!("k-a-b-{:08x}", fnv1a_32(b"\"a b\"")));
        // Published FNV-1a 64 test vector: "a" -> 0xaf63dc4c8601ec8c; folded 0xaf63dc4c ^ 0x8601ec8c.
        assert_eq!(fnv1a_32(b"a"), 0x2962_30c0);
    }

    #[test]
    fn keys_and_names_are_checked() {
        assert!(is_dotted_key("model.transformer.d_model"));
        assert!(!is_dotted_key("model..x") && !is_dotted_key("") && !is_dotted_key("a b"));
        assert!(is_safe_name("wo_ref_mot") && is_safe_name("full-lr1e-4_d_model256"));
        for bad in [
            "",
            ".hidden",
            "-x",
            "a b",
            "a/b",
            "ä",
            &"x".repeat(MAX_RUN_NAME_CHARS + 1),
        ] {
            assert!(!is_safe_name(bad), "{bad:?}");
        }
    }
}
