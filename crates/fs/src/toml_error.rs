//! TOML errors as one line: `toml`'s `Display` spans several lines (a caret drawing under the
//! offending text), which breaks the one-line error rule (STYLE) and hides what is wrong
//! below the first line. In: the text and the error. Out: `<what is wrong> (line L, column C:
//! `<that line>`)`, the line shown so that the key it sets is named.

/// `<message> (line L, column C: `<line>`)` for an error of parsing `text`.
pub fn one_line(text: &str, error: &toml::de::Error) -> String {
    let message = error.message().trim().replace('\n', "; ");
    match error.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            let shown: String = text
                .lines()
                .nth(line - 1)
                .unwrap_or_default()
                .trim()
                .chars()
                .take(80)
                .collect();
            format!("{message} (line {line}, column {column}: `{shown}`)")
        }
        None => message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_and_place_fit_on_one_line() {
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct T {
            a: u32,
        }
        let text = "a = 1\nb = 2\n";
        let e = toml::from_str::<T>(text).unwrap_err();
        let line = one_line(text, &e);
        assert!(!line.contains('\n'), "{line}");
        assert!(
            line.contains("unknown field `b`") && line.ends_with("(line 2, column 1: `b = 2`)"),
            "{line}"
        );
    }
}
