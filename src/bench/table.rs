//! The results table, as Markdown with padded columns (readable in a terminal, pasteable into
//! docs/performance.md), and skipped benchmarks listed under it with the reason.

use super::Row;

const HEADER: [&str; 8] = [
    "bench", "what", "sinew", "peer", "ratio", "target", "", "note",
];

fn cells(row: &Row) -> [String; 8] {
    let ratio = match row.ratio {
        Some(r) if row.ratio_meaning.is_empty() => format!("{r:.2}×"),
        Some(r) => format!("{r:.2}× ({})", row.ratio_meaning),
        None => String::new(),
    };
    [
        row.bench.clone(),
        row.what.clone(),
        row.sinew.clone(),
        row.peer.clone(),
        ratio,
        row.target.map(|t| t.describe()).unwrap_or_default(),
        row.verdict().to_string(),
        row.note.clone(),
    ]
}

/// Escapes the one character that would break a Markdown table cell.
fn escape(s: &str) -> String {
    s.replace('|', "\\|")
}

/// The table of `rows`, then one line per skipped benchmark.
pub fn render(rows: &[Row], skipped: &[(String, String)]) -> String {
    let body: Vec<[String; 8]> = rows.iter().map(|r| cells(r).map(|c| escape(&c))).collect();
    let mut width = HEADER.map(|h| h.chars().count().max(3));
    for r in &body {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cols: &[String]| {
        let padded: Vec<String> = cols
            .iter()
            .zip(&width)
            .map(|(c, &w)| format!("{c}{}", " ".repeat(w - c.chars().count())))
            .collect();
        format!("| {} |\n", padded.join(" | "))
    };
    let mut out = String::new();
    out.push_str(&line(&HEADER.map(String::from)));
    out.push_str(&line(&width.map(|w| "-".repeat(w))));
    for r in &body {
        out.push_str(&line(r));
    }
    for (name, why) in skipped {
        out.push_str(&format!("\nskipped {name}: {why}"));
    }
    if !skipped.is_empty() {
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::Target;
    use super::*;

    #[test]
    fn rows_line_up_and_show_the_verdict() {
        let rows = vec![
            Row::new("sim-axon", "100 ms")
                .sinew("1.0 s")
                .peer("3.0 s")
                .ratio(3.0, "NEURON/sinew")
                .target(Target::AtLeast(2.0)),
            Row::new("frontend", "files/s").sinew("1200").note("a|b"),
        ];
        let text = render(&rows, &[("body-lockstep".into(), "no model".into())]);
        assert!(!render(&[], &[]).is_empty());
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("| bench"));
        assert!(
            lines[2].contains("3.00× (NEURON/sinew)")
                && lines[2].contains("≥ 2×")
                && lines[2].contains("met")
        );
        assert!(lines[3].contains("a\\|b"));
        assert_eq!(lines[2].chars().filter(|&c| c == '|').count(), 9);
        assert!(text.contains("skipped body-lockstep: no model"));
    }
}
