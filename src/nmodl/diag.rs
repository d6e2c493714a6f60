//! Diagnostics: what went wrong, where (file:line:col with the span underlined), and what would fix it.
//! Rendered the way rustc prints them (codespan-reporting), or as JSON for tools.

use super::source::{SourceMap, Span};
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Note,
    Warning,
    Error,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Label {
    pub span: Span,
    pub message: String,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diagnostic {
    pub severity: Severity,
    /// A short stable name for the kind of problem, e.g. `undefined-name`, `syntax`.
    pub code: &'static str,
    pub message: String,
    /// The first label is the primary one (underlined with `^`); others are context.
    pub labels: Vec<Label>,
    /// "help: …" lines.
    pub help: Vec<String>,
}

impl Diagnostic {
    pub fn error(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            code,
            message: message.into(),
            labels: vec![],
            help: vec![],
        }
    }

    pub fn warning(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message)
        }
    }

    pub fn note(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Note,
            ..Diagnostic::error(code, message)
        }
    }

    /// Adds a label; the first one added is the primary span.
    pub fn with_label(mut self, span: Span, message: impl Into<String>) -> Diagnostic {
        self.labels.push(Label {
            span,
            message: message.into(),
        });
        self
    }

    pub fn with_help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help.push(help.into());
        self
    }

    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    pub fn primary_span(&self) -> Option<Span> {
        self.labels.first().map(|l| l.span)
    }
}

/// Renders diagnostics as rustc does: severity, message, `--> file:line:col`, the source line with the
/// span underlined, and help lines. `color` selects ANSI colours.
pub fn render(sources: &SourceMap, diagnostics: &[Diagnostic], color: bool) -> String {
    use codespan_reporting::diagnostic as cs;
    use codespan_reporting::files::SimpleFiles;
    use codespan_reporting::term::{self, termcolor};

    let mut files = SimpleFiles::new();
    for f in sources.files() {
        files.add(f.path.display().to_string(), f.text.as_str());
    }
    let config = term::Config::default();
    let mut out: Vec<u8> = Vec::new();
    for d in diagnostics {
        let severity = match d.severity {
            Severity::Error => cs::Severity::Error,
            Severity::Warning => cs::Severity::Warning,
            Severity::Note => cs::Severity::Note,
        };
        let labels = d
            .labels
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let style = if i == 0 {
                    cs::LabelStyle::Primary
                } else {
                    cs::LabelStyle::Secondary
                };
                cs::Label::new(style, l.span.file.0 as usize, l.span.range())
                    .with_message(&l.message)
            })
            .collect();
        let notes = d.help.iter().map(|h| format!("help: {h}")).collect();
        let diag = cs::Diagnostic::new(severity)
            .with_code(d.code)
            .with_message(&d.message)
            .with_labels(labels)
            .with_notes(notes);
        if color {
            let mut w = termcolor::Ansi::new(&mut out);
            let _ = term::emit(&mut w, &config, &files, &diag);
        } else {
            let mut w = termcolor::NoColor::new(&mut out);
            let _ = term::emit(&mut w, &config, &files, &diag);
        }
    }
    cut_long_lines(&String::from_utf8_lossy(&out), color)
}

/// Source lines (and their underlines) of a rendered diagnostic are cut after this many visible
/// characters: a diagnostic on a file with an 800 KB line must not echo the whole line (the
/// `file:line:col` header still gives the place). Message and help lines are never cut; a label
/// written after an underline is, with its line.
const MAX_RENDERED_LINE: usize = 300;

fn cut_long_lines(text: &str, color: bool) -> String {
    let mut out = String::with_capacity(text.len().min(1 << 20));
    for line in text.split_inclusive('\n') {
        let body = line.strip_suffix('\n').unwrap_or(line);
        match visible_cut(body).filter(|_| is_snippet_line(body)) {
            Some(cut) => {
                out.push_str(&body[..cut]);
                out.push_str(" …");
                if color {
                    out.push_str("\x1b[0m");
                }
                if line.ends_with('\n') {
                    out.push('\n');
                }
            }
            None => out.push_str(line),
        }
    }
    out
}

/// The characters of `line` outside ANSI escape sequences (`ESC [ … letter`).
fn visible_chars(line: &str) -> impl Iterator<Item = (usize, char)> + '_ {
    let mut in_escape = false;
    line.char_indices().filter(move |&(_, ch)| {
        if in_escape {
            in_escape = !ch.is_ascii_alphabetic();
            false
        } else if ch == '\x1b' {
            in_escape = true;
            false
        } else {
            true
        }
    })
}

/// Where to cut `line` (a byte offset) when it has more than [`MAX_RENDERED_LINE`] visible
/// characters.
fn visible_cut(line: &str) -> Option<usize> {
    visible_chars(line).nth(MAX_RENDERED_LINE).map(|(i, _)| i)
}

/// Whether a rendered line shows source: a gutter (`12 │ …`, `   │ …`, `   · …`) before the text.
fn is_snippet_line(line: &str) -> bool {
    let mut rest = visible_chars(line)
        .map(|(_, c)| c)
        .skip_while(|c| *c == ' ');
    let mut next = rest.next();
    while next.is_some_and(|c| c.is_ascii_digit()) {
        next = rest.next();
    }
    while next == Some(' ') {
        next = rest.next();
    }
    matches!(next, Some('│' | '·'))
}

/// One diagnostic as JSON: `{severity, code, message, file, line, column, end_line, end_column, labels, help}`.
pub fn to_json(sources: &SourceMap, d: &Diagnostic) -> serde_json::Value {
    let place = |span: Span| {
        let f = sources.file(span.file);
        let (line, column) = f.line_col(span.start as usize);
        let (end_line, end_column) = f.line_col(span.end as usize);
        serde_json::json!({
            "file": f.path.display().to_string(),
            "line": line, "column": column, "end_line": end_line, "end_column": end_column,
        })
    };
    let mut v = serde_json::json!({
        "severity": d.severity,
        "code": d.code,
        "message": d.message,
        "help": d.help,
        "labels": d.labels.iter().map(|l| {
            let mut p = place(l.span);
            p["message"] = serde_json::Value::String(l.message.clone());
            p
        }).collect::<Vec<_>>(),
    });
    if let Some(span) = d.primary_span()
        && let serde_json::Value::Object(extra) = place(span)
    {
        v.as_object_mut().unwrap().extend(extra);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_source_lines_are_cut() {
        let long = "x".repeat(1000);
        let text = format!(
            "error[E1]: {long}\n  ┌─ a.mod:1:5\n  │\n1 │ {long}\n  │     ^^^^ {long}\n  = help: {long}\n"
        );
        let cut = cut_long_lines(&text, false);
        let lines: Vec<&str> = cut.lines().collect();
        assert_eq!(
            lines[0].len(),
            "error[E1]: ".len() + 1000,
            "the message stays whole"
        );
        assert!(lines[3].starts_with("1 │ xxx") && lines[3].ends_with(" …"));
        assert_eq!(lines[3].chars().count(), MAX_RENDERED_LINE + 2);
        assert!(lines[4].ends_with(" …"), "the underline is source too");
        assert!(lines[5].ends_with("xxx"), "help stays whole");
        // with colour, escapes do not count
        let colored = format!("\x1b[34m1\x1b[0m \x1b[34m│\x1b[0m {long}\n");
        let cut = cut_long_lines(&colored, true);
        let shown: String = visible_chars(&cut).map(|(_, c)| c).collect();
        assert_eq!(shown.trim_end().chars().count(), MAX_RENDERED_LINE + 2);
    }
}
