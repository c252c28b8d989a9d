//! Splits BVH text into numbered lines and whitespace-separated tokens.
//!
//! In: the file text (BOM already removed). Out: [`Token`]s with their 1-based line for the
//! hierarchy, then — once the parser has seen `MOTION` — the remaining raw lines for the
//! line-oriented motion section. Any Unicode whitespace separates tokens, so tabs, runs of
//! spaces and the `\r` of CRLF line ends need no special care.

use std::iter::Enumerate;
use std::str::{Split, SplitWhitespace};

/// One token and the 1-based line it is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Token<'a> {
    pub text: &'a str,
    pub line: usize,
}

impl Token<'_> {
    /// Case-insensitive keyword comparison (`End site` and `End Site` are both seen in the wild).
    pub fn is(&self, keyword: &str) -> bool {
        self.text.eq_ignore_ascii_case(keyword)
    }
}

/// A token stream that remembers lines.
pub(crate) struct Lexer<'a> {
    lines: Enumerate<Split<'a, char>>,
    current: Option<(usize, SplitWhitespace<'a>)>,
    /// The last line seen that holds a token (1 when none yet); where "unexpected end of
    /// file" errors point.
    last_content_line: usize,
}

impl<'a> Lexer<'a> {
    pub fn new(text: &'a str) -> Self {
        Lexer {
            lines: text.split('\n').enumerate(),
            current: None,
            last_content_line: 1,
        }
    }

    /// The next token anywhere in the file, or `None` at the end.
    pub fn next_token(&mut self) -> Option<Token<'a>> {
        loop {
            if let Some((line, words)) = &mut self.current
                && let Some(text) = words.next()
            {
                self.last_content_line = *line;
                return Some(Token { text, line: *line });
            }
            let (index, text) = self.lines.next()?;
            self.current = Some((index + 1, text.split_whitespace()));
        }
    }

    /// The next token only if it is on the current line (used to reject trailing garbage).
    pub fn next_on_line(&mut self) -> Option<Token<'a>> {
        let (line, words) = self.current.as_mut()?;
        let text = words.next()?;
        self.last_content_line = *line;
        Some(Token { text, line: *line })
    }

    /// The line to blame when the input ends too early.
    pub fn last_content_line(&self) -> usize {
        self.last_content_line
    }

    /// The lines after the current one, numbered from 1, for the motion section.
    pub fn into_remaining_lines(self) -> impl Iterator<Item = (usize, &'a str)> {
        self.lines.map(|(index, text)| (index + 1, text))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_carry_lines_across_crlf_tabs_and_blank_lines() {
        let mut lx = Lexer::new("HIERARCHY\r\n\r\n\tROOT  mixamorig:Hips\r\n{");
        let got: Vec<_> = std::iter::from_fn(|| lx.next_token())
            .map(|t| (t.text, t.line))
            .collect();
        assert_eq!(
            got,
            vec![
                ("HIERARCHY", 1),
                ("ROOT", 3),
                ("mixamorig:Hips", 3),
                ("{", 4)
            ]
        );
        assert_eq!(lx.last_content_line(), 4);
    }

    #[test]
    fn next_on_line_stops_at_the_line_end_and_rest_is_handed_over() {
        let mut lx = Lexer::new("MOTION extra\nMOTION\nFrames: 2\n");
        assert_eq!(lx.next_token().map(|t| t.text), Some("MOTION"));
        assert_eq!(lx.next_on_line().map(|t| t.text), Some("extra"));
        assert_eq!(lx.next_on_line(), None);
        assert_eq!(
            lx.next_token(),
            Some(Token {
                text: "MOTION",
                line: 2
            })
        );
        assert_eq!(lx.next_on_line(), None);
        let rest: Vec<_> = lx.into_remaining_lines().collect();
        assert_eq!(rest, vec![(3, "Frames: 2"), (4, "")]);
    }

    #[test]
    fn keywords_match_ignoring_case() {
        assert!(
            Token {
                text: "site",
                line: 1
            }
            .is("Site")
        );
        assert!(
            !Token {
                text: "Sites",
                line: 1
            }
            .is("Site")
        );
    }
}
