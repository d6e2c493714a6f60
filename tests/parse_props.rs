//! Robustness: whatever the input, the parser returns (a module or diagnostics) without panicking and
//! in bounded time. Inputs are real .mod files cut, spliced and salted with NMODL tokens, plus
//! pathological shapes (very deep or very long expressions, long `else if` chains).

use proptest::prelude::*;
use sinew::nmodl::parse::{ParseOptions, parse};
use sinew::nmodl::print::print;
use sinew::nmodl::source::SourceMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The corpus: our own test files, plus NEURON's shipped files when they have been fetched.
fn corpus() -> Vec<String> {
    let mut texts = Vec::new();
    for dir in ["tests/data/mod", "target/neuron-mods", "mechanisms"] {
        let Ok(entries) = std::fs::read_dir(root().join(dir)) else {
            continue;
        };
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for p in paths {
            if p.extension().is_some_and(|e| e == "mod")
                && let Ok(t) = std::fs::read_to_string(&p)
            {
                texts.push(t);
            }
        }
    }
    assert!(
        !texts.is_empty(),
        "no .mod files found under tests/data/mod"
    );
    texts
}

/// Parses `text`; if it parses, printing and re-parsing must give the same module.
fn check(text: &str) {
    let start = Instant::now();
    let mut sources = SourceMap::new();
    let file = sources.add(Path::new("fuzz.mod"), text);
    let result = parse(&mut sources, file, &ParseOptions::default());
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "parsing took {:?}",
        start.elapsed()
    );
    match result {
        Ok(module) => {
            let printed = print(&module);
            let mut again_sources = SourceMap::new();
            let again_file = again_sources.add("printed.mod", printed.as_str());
            match parse(&mut again_sources, again_file, &ParseOptions::default()) {
                Ok(again) => assert!(
                    again == module,
                    "print → parse changed the module; printed:\n{printed}"
                ),
                Err(d) => panic!("printed module does not parse: {d:?}\n{printed}"),
            }
        }
        Err(diags) => {
            assert!(!diags.is_empty());
            for d in &diags {
                assert!(!d.message.is_empty());
                for l in &d.labels {
                    let f = sources.file(l.span.file);
                    assert!(l.span.start <= l.span.end && l.span.end as usize <= f.text.len());
                }
            }
        }
    }
}

const SALT: &[&str] = &[
    "{",
    "}",
    "(",
    ")",
    "[",
    "]",
    "COMMENT",
    "\nENDCOMMENT\n",
    "VERBATIM",
    "\nENDVERBATIM\n",
    ":",
    "?",
    "~",
    "<->",
    "->",
    "<<",
    "'",
    "\"",
    "=",
    "==",
    "FROM",
    "TO",
    "-",
    "^",
    "!",
    "1e",
    ".5",
    "(mV)",
    "<0,1>",
    "\n",
    "\r\n",
    "INCLUDE \"x.inc\"",
    "DEFINE N 3",
    "x[N]",
    "if",
    "else",
    "\u{b5}",
    "\u{0}",
    "\\",
    "SOLVE",
    "TABLE",
];

fn mutated() -> impl Strategy<Value = String> {
    let texts = corpus();
    let n = texts.len();
    (
        0..n,
        any::<u32>(),
        any::<u32>(),
        0..4u8,
        0..SALT.len(),
        1usize..40,
    )
        .prop_map(move |(i, a, b, how, salt, width)| {
            let t = &texts[i];
            let at = |x: u32| {
                let mut p = x as usize % (t.len() + 1);
                while !t.is_char_boundary(p) {
                    p -= 1;
                }
                p
            };
            let (p, q) = (at(a), at(b));
            let (lo, hi) = (p.min(q), p.max(q));
            match how {
                0 => t[..p].to_string(), // truncation
                1 => {
                    // deletion of up to 8 × width bytes
                    let mut end = hi.min(lo + width * 8);
                    while !t.is_char_boundary(end) {
                        end -= 1;
                    }
                    format!("{}{}", &t[..lo], &t[end..])
                }
                2 => format!("{}{}{}", &t[..p], SALT[salt], &t[p..]), // insertion of a token
                _ => format!("{}{}", &t[..lo], &t[lo..hi].repeat(2)) + &t[hi..], // duplication of a slice
            }
        })
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300)
}

proptest! {
    // PROPTEST_CASES overrides the default number of cases (e.g. for a long local run).
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn mutated_real_files_never_panic(text in mutated()) {
        check(&text);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        check(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn token_soup_never_panics(tokens in proptest::collection::vec(0..SALT.len(), 0..60)) {
        let text: String = tokens.iter().map(|&i| SALT[i]).collect::<Vec<_>>().join(" ");
        check(&format!("NEURON {{ SUFFIX s }}\nBREAKPOINT {{ {text} }}\n"));
    }
}

fn wrap(body: &str) -> String {
    format!("NEURON {{ SUFFIX deep }}\nASSIGNED {{ x }}\nBREAKPOINT {{\n{body}\n}}\n")
}

#[test]
fn very_deep_parentheses_are_refused_cleanly() {
    let n = 20_000;
    let text = wrap(&format!("x = {}1{}", "(".repeat(n), ")".repeat(n)));
    let mut sources = SourceMap::new();
    let file = sources.add("deep.mod", text);
    let err = parse(&mut sources, file, &ParseOptions::default()).expect_err("too deep to accept");
    assert!(err[0].message.contains("nested"), "{err:?}");
}

#[test]
fn moderately_deep_parentheses_parse() {
    let n = 60;
    check(&wrap(&format!("x = {}1{}", "(".repeat(n), ")".repeat(n))));
}

#[test]
fn very_long_expressions_finish() {
    for op in ["+", "-", "*", "/", "^", "&&", "<"] {
        let terms = vec!["x"; 50_000].join(op);
        check(&wrap(&format!("x = {terms}")));
    }
    check(&wrap(&format!("x = {}x", "-".repeat(50_000))));
    check(&wrap(&format!("x = {}x", "!-".repeat(20_000))));
    check(&wrap(&format!(
        "x = {}",
        vec!["(x + 1)"; 20_000].join(" * ")
    )));
}

#[test]
fn long_expressions_that_fit_parse_and_round_trip() {
    let terms = vec!["x"; 300].join(" + ");
    let text = wrap(&format!("x = {terms}"));
    let mut sources = SourceMap::new();
    let file = sources.add("long.mod", text.as_str());
    assert!(parse(&mut sources, file, &ParseOptions::default()).is_ok());
    check(&text);
}

#[test]
fn long_else_if_chains_finish() {
    for n in [50, 300, 5_000] {
        let mut body = String::from("if (x < 0) { x = 0 }");
        for i in 0..n {
            body.push_str(&format!(" else if (x < {i}) {{ x = {i} }}"));
        }
        body.push_str(" else { x = 1 }");
        if n <= 300 {
            // Real files have chains this long (70+ branches): they must parse.
            let mut sources = SourceMap::new();
            let file = sources.add("chain.mod", wrap(&body));
            assert!(
                parse(&mut sources, file, &ParseOptions::default()).is_ok(),
                "chain of {n}"
            );
        }
        check(&wrap(&body));
    }
}

#[test]
fn deeply_nested_blocks_finish() {
    let n = 10_000;
    check(&wrap(&format!("{}x = 1{}", "{ ".repeat(n), " }".repeat(n))));
    check(&wrap(&format!(
        "{}x = 1{}",
        "if (x) { ".repeat(n),
        " }".repeat(n)
    )));
}

#[test]
fn unterminated_everything_finishes() {
    for s in [
        "COMMENT",
        "VERBATIM",
        "\"",
        "(",
        "[",
        "{",
        "TITLE",
        "~ a <->",
        "FROM i = 0 TO",
    ] {
        check(&format!("NEURON {{ SUFFIX u }}\n{s}"));
        check(&wrap(s));
    }
}
