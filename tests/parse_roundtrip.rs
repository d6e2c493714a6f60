//! Every .mod file the project knows parses, and print → re-parse gives the same AST.
//! Files: NEURON 9.0.2's shipped .mod files (fetched by scripts/fetch-neuron-mods.sh into
//! target/neuron-mods/), tests/data/mod/, tests/data/sim/, tests/data/realworld/, mechanisms/ and models/
//! (recursively).

use sinew::nmodl::ast::Module;
use sinew::nmodl::diag::render;
use sinew::nmodl::parse::{ParseOptions, parse};
use sinew::nmodl::print::print;
use sinew::nmodl::source::SourceMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn neuron_mods() -> PathBuf {
    static FETCH: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = FETCH.lock().unwrap_or_else(|e| e.into_inner());
    let dir = root().join("target/neuron-mods");
    let has_files = std::fs::read_dir(&dir)
        .map(|mut d| d.next().is_some())
        .unwrap_or(false);
    if !has_files {
        let status = Command::new("bash")
            .arg(root().join("scripts/fetch-neuron-mods.sh"))
            .status();
        assert!(
            status.is_ok_and(|s| s.success()),
            "scripts/fetch-neuron-mods.sh failed"
        );
    }
    dir
}

fn mod_files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            mod_files_under(&p, out);
        } else if p.extension().is_some_and(|e| e == "mod") {
            out.push(p);
        }
    }
}

fn all_mod_files() -> Vec<PathBuf> {
    let mut files = Vec::new();
    mod_files_under(&neuron_mods(), &mut files);
    for dir in [
        "tests/data/mod",
        "tests/data/sim",
        "tests/data/realworld",
        "mechanisms",
        "models",
    ] {
        mod_files_under(&root().join(dir), &mut files);
    }
    files
}

fn parse_file(path: &Path) -> Result<Module, String> {
    let mut sources = SourceMap::new();
    let id = sources.load(path)?;
    parse(&mut sources, id, &ParseOptions::default()).map_err(|d| render(&sources, &d, false))
}

fn parse_text(name: &str, text: &str) -> Result<Module, String> {
    let mut sources = SourceMap::new();
    let id = sources.add(name, text);
    parse(&mut sources, id, &ParseOptions::default()).map_err(|d| render(&sources, &d, false))
}

#[test]
fn neuron_wheel_has_22_mod_files() {
    let mut files = Vec::new();
    mod_files_under(&neuron_mods(), &mut files);
    assert_eq!(files.len(), 22, "{files:?}");
}

#[test]
fn every_mod_file_parses_and_round_trips() {
    let files = all_mod_files();
    assert!(files.len() >= 22);
    let mut failures = Vec::new();
    for path in &files {
        let module = match parse_file(path) {
            Ok(m) => m,
            Err(e) => {
                failures.push(format!("{}: does not parse:\n{e}", path.display()));
                continue;
            }
        };
        let printed = print(&module);
        match parse_text(&format!("{} (printed)", path.display()), &printed) {
            Ok(again) if again == module => {
                // Printing is stable: printing the re-parsed module gives the same text.
                if print(&again) != printed {
                    failures.push(format!("{}: printing is not stable", path.display()));
                }
            }
            Ok(_) => failures.push(format!(
                "{}: re-parsed AST differs; printed:\n{printed}",
                path.display()
            )),
            Err(e) => failures.push(format!(
                "{}: printed text does not parse:\n{e}\n{printed}",
                path.display()
            )),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} files failed:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------------
// Snapshots of the AST (spans removed so they stay reviewable)

fn without_spans(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(map) => serde_json::Value::Object(
            map.into_iter()
                .filter(|(k, _)| k != "span")
                .map(|(k, v)| (k, without_spans(v)))
                .collect(),
        ),
        serde_json::Value::Array(items) => {
            serde_json::Value::Array(items.into_iter().map(without_spans).collect())
        }
        other => other,
    }
}

fn snapshot_of(path: &Path) -> serde_json::Value {
    let module = parse_file(path).unwrap_or_else(|e| panic!("{e}"));
    without_spans(serde_json::to_value(&module).expect("AST serialises"))
}

#[test]
fn snapshot_hh() {
    insta::assert_yaml_snapshot!("hh", snapshot_of(&neuron_mods().join("hh.mod")));
}

#[test]
fn snapshot_expsyn_net_receive() {
    insta::assert_yaml_snapshot!("expsyn", snapshot_of(&neuron_mods().join("expsyn.mod")));
}

#[test]
fn snapshot_kinetic() {
    insta::assert_yaml_snapshot!(
        "markov_channel",
        snapshot_of(&root().join("tests/data/mod/markov_channel.mod"))
    );
}

#[test]
fn snapshot_tables() {
    insta::assert_yaml_snapshot!(
        "tables",
        snapshot_of(&root().join("tests/data/mod/tables.mod"))
    );
}

// ---------------------------------------------------------------------------------------------------
// What the parser builds

use sinew::nmodl::ast::{ExprKind, ItemKind, StmtKind, UnaryOp};
use sinew::nmodl::print::print_expr;

/// The right-hand side of the first assignment in BREAKPOINT of `x = <expr>`.
fn expr_of(src: &str) -> sinew::nmodl::ast::Expr {
    let text =
        format!("NEURON {{ SUFFIX t }}\nASSIGNED {{ x }}\nBREAKPOINT {{\n    x = {src}\n}}\n");
    let module = parse_text("expr.mod", &text).unwrap_or_else(|e| panic!("{e}"));
    for item in &module.items {
        if let ItemKind::Breakpoint { body, .. } = &item.kind
            && let StmtKind::Assign { value, .. } = &body.stmts[0].kind
        {
            return value.clone();
        }
    }
    panic!("no assignment")
}

/// Fully parenthesised form, to check the tree's shape.
fn shape(e: &sinew::nmodl::ast::Expr) -> String {
    match &e.kind {
        ExprKind::Binary { op, lhs, rhs } => {
            format!("({} {} {})", shape(lhs), op.symbol(), shape(rhs))
        }
        ExprKind::Unary {
            op: UnaryOp::Neg,
            operand,
        } => format!("(-{})", shape(operand)),
        ExprKind::Unary {
            op: UnaryOp::Not,
            operand,
        } => format!("(!{})", shape(operand)),
        _ => print_expr(e),
    }
}

#[test]
fn operator_precedence_and_associativity() {
    let cases = [
        ("-2^2", "(-(2 ^ 2))"),
        ("2^3^2", "(2 ^ (3 ^ 2))"),
        ("a - b - c", "((a - b) - c)"),
        ("a / b * c", "((a / b) * c)"),
        ("a || b && c", "(a || (b && c))"),
        ("a < b + c * d", "(a < (b + (c * d)))"),
        ("!a == b", "((!a) == b)"),
        ("-a * b", "((-a) * b)"),
        ("a * -b ^ c", "(a * (-(b ^ c)))"),
        ("a ^ -b", "(a ^ (-b))"),
        ("(a + b) * c", "((a + b) * c)"),
        ("a >= b != c <= d", "(((a >= b) != c) <= d)"),
        ("+a", "a"),
    ];
    for (src, want) in cases {
        assert_eq!(shape(&expr_of(src)), want, "{src}");
    }
}

#[test]
fn printer_parenthesises_only_where_needed() {
    for (src, printed) in [
        ("a - (b - c)", "a - (b - c)"),
        ("(a - b) - c", "a - b - c"),
        ("(-a)^2", "(-a) ^ 2"),
        ("-(a^2)", "-a ^ 2"),
        ("a^(b^c)", "a ^ b ^ c"),
        ("(a^b)^c", "(a ^ b) ^ c"),
        ("-(a*b)", "-(a * b)"),
        ("!(a && b)", "!(a && b)"),
        ("a * (b + c)", "a * (b + c)"),
        ("2 (mV) * exp(-v/10 (mV))", "2 (mV) * exp(-v / 10 (mV))"),
    ] {
        assert_eq!(print_expr(&expr_of(src)), printed, "{src}");
    }
}

#[test]
fn numbers_keep_their_text_and_units() {
    let e = expr_of(".12 (S/cm2)");
    let ExprKind::Number { value, unit } = &e.kind else {
        panic!("{e:?}")
    };
    assert_eq!(value.text, ".12");
    assert_eq!(value.value, 0.12);
    assert_eq!(unit.as_ref().map(|u| u.text.as_str()), Some("S/cm2"));
    let e = expr_of("1.e3");
    let ExprKind::Number { value, .. } = &e.kind else {
        panic!("{e:?}")
    };
    assert_eq!(value.value, 1000.0);
}

#[test]
fn define_is_substituted_in_sizes_and_expressions() {
    let text = "DEFINE N 12\nNEURON { SUFFIX d }\nASSIGNED { a[N] x }\nBREAKPOINT { x = N - 1 }\n";
    let module = parse_text("define.mod", text).unwrap_or_else(|e| panic!("{e}"));
    let mut saw_array = false;
    let mut saw_expr = false;
    for item in &module.items {
        match &item.kind {
            ItemKind::Assigned(decls) => {
                assert_eq!(decls[0].array.as_ref().map(|n| n.value), Some(12.0));
                saw_array = true;
            }
            ItemKind::Breakpoint { body, .. } => {
                let StmtKind::Assign { value, .. } = &body.stmts[0].kind else {
                    panic!()
                };
                assert_eq!(print_expr(value), "12 - 1");
                saw_expr = true;
            }
            _ => {}
        }
    }
    assert!(saw_array && saw_expr);
    let err = parse_text("nodefine.mod", "NEURON { SUFFIX d }\nASSIGNED { a[M] }\n").unwrap_err();
    assert!(err.contains("array size `M` is not a number"), "{err}");
}

#[test]
fn include_is_resolved_and_printed_as_include() {
    let path = root().join("tests/data/mod/include_user.mod");
    let module = parse_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let include = module
        .items
        .iter()
        .find_map(|i| match &i.kind {
            ItemKind::Include { file, items } => Some((file.clone(), items.clone())),
            _ => None,
        })
        .expect("an Include item");
    assert_eq!(include.0, "inc/shared_rates.inc");
    assert!(
        include
            .1
            .iter()
            .any(|i| matches!(&i.kind, ItemKind::Function(f) if f.name.name == "alpha"))
    );
    // Consumers flatten: the function is reachable through flat_items, and is not duplicated.
    let functions = module
        .flat_items()
        .iter()
        .filter(|i| matches!(i.kind, ItemKind::Function(_)))
        .count();
    assert_eq!(functions, 1);
    let printed = print(&module);
    assert!(
        printed.contains("INCLUDE \"inc/shared_rates.inc\""),
        "{printed}"
    );
    assert!(!printed.contains("FUNCTION alpha"), "{printed}");
}

#[test]
fn include_search_path_missing_file_and_cycles() {
    let dir = tempfile::tempdir().expect("temp dir");
    let lib = dir.path().join("lib");
    std::fs::create_dir(&lib).expect("lib dir");
    std::fs::write(lib.join("common.inc"), "PARAMETER { p = 1 }\n").expect("write");
    let main = dir.path().join("main.mod");
    std::fs::write(&main, "NEURON { SUFFIX m }\nINCLUDE \"common.inc\"\n").expect("write");

    // Not next to the file, not on the search path: a diagnostic naming where it looked.
    let mut sources = SourceMap::new();
    let id = sources.load(&main).expect("load");
    let err = parse(&mut sources, id, &ParseOptions::default()).expect_err("missing include");
    assert_eq!(err[0].code, "include-not-found");
    assert!(
        err[0]
            .help
            .iter()
            .any(|h| h.contains("looked in") && h.contains("common.inc")),
        "{err:?}"
    );
    assert_eq!(
        sources.snippet(err[0].labels[0].span),
        "INCLUDE \"common.inc\""
    );

    // Found through the include path (as MODL_INCLUDES would give it).
    let options = ParseOptions::from_modl_includes(&format!("/nonexistent:{}", lib.display()));
    let mut sources = SourceMap::new();
    let id = sources.load(&main).expect("load");
    let module = parse(&mut sources, id, &options).expect("include found");
    assert!(matches!(&module.items[1].kind, ItemKind::Include { items, .. } if items.len() == 1));
    assert_eq!(sources.files().len(), 2);

    // A cycle is reported, not followed forever.
    std::fs::write(dir.path().join("a.inc"), "INCLUDE \"b.inc\"\n").expect("write");
    std::fs::write(dir.path().join("b.inc"), "INCLUDE \"a.inc\"\n").expect("write");
    let cyc = dir.path().join("cycle.mod");
    std::fs::write(&cyc, "NEURON { SUFFIX c }\nINCLUDE \"a.inc\"\n").expect("write");
    let mut sources = SourceMap::new();
    let id = sources.load(&cyc).expect("load");
    let err = parse(&mut sources, id, &ParseOptions::default()).expect_err("cycle");
    assert!(err.iter().any(|d| d.code == "include-cycle"), "{err:?}");
}

fn first_error(text: &str) -> (sinew::nmodl::diag::Diagnostic, SourceMap) {
    let mut sources = SourceMap::new();
    let id = sources.add("err.mod", text);
    let err = parse(&mut sources, id, &ParseOptions::default()).expect_err("should not parse");
    (err[0].clone(), sources)
}

#[test]
fn syntax_errors_point_at_the_token_and_say_what_was_expected() {
    let (d, s) = first_error("NEURON { SUFFIX x }\nBREAKPOINT {\n    x = 1 +\n}\n");
    assert_eq!(d.code, "syntax");
    assert_eq!(d.message, "expected an expression, found `}`");
    assert_eq!(
        s.file(d.labels[0].span.file)
            .line_col(d.labels[0].span.start as usize),
        (4, 1)
    );

    let (d, s) = first_error("NEURON { SUFFIX x }\nPARAMETER { x = }\n");
    assert!(d.message.starts_with("expected a number"), "{}", d.message);
    assert_eq!(s.snippet(d.labels[0].span), "}");

    let (d, _) = first_error("NEURON { SUFFIX x RANGE }\n");
    assert_eq!(d.message, "expected a name, found `}`");
}

#[test]
fn unterminated_comment_and_missing_brace_get_hints() {
    let (d, s) = first_error("NEURON { SUFFIX x }\nCOMMENT\nnever closed\nPARAMETER { x = 1 }\n");
    assert_eq!(s.snippet(d.labels[0].span), "COMMENT");
    assert!(
        d.labels[0].message.contains("never closed by ENDCOMMENT"),
        "{d:?}"
    );

    let (d, s) = first_error("NEURON { SUFFIX x }\nVERBATIM\nint x;\n");
    assert_eq!(s.snippet(d.labels[0].span), "VERBATIM");

    let text = "NEURON { SUFFIX x }\nBREAKPOINT {\n    if (x > 1) {\n        x = 2\n\nDERIVATIVE states {\n    m' = 1\n}\n";
    let (d, s) = first_error(text);
    assert_eq!(s.snippet(d.labels[0].span), "DERIVATIVE");
    assert_eq!(s.snippet(d.labels[1].span), "if (x > 1) {");
    assert!(d.help.iter().any(|h| h.contains("missing `}`")), "{d:?}");

    let (d, s) = first_error("NEURON { SUFFIX x }\nPARAMETER { x = 1\n");
    assert_eq!(s.snippet(d.labels[1].span), "PARAMETER {");

    let (d, _) = first_error("NEURON { SUFFIX x }\nPARAMETER { x = 1 }\n}\n");
    assert!(d.help.iter().any(|h| h.contains("extra `}`")), "{d:?}");
}

#[test]
fn comments_top_level_local_strings_and_line_endings() {
    let module =
        parse_file(&root().join("tests/data/mod/quirks.mod")).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        matches!(&module.items[1].kind, ItemKind::Comment(t) if t.contains("may start on a line"))
    );
    let module = parse_file(&root().join("tests/data/mod/kinetic_diffusion.mod"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        module
            .items
            .iter()
            .any(|i| matches!(&i.kind, ItemKind::Local(d) if d.len() == 2))
    );
    let module = parse_file(&root().join("tests/data/mod/events_netreceive.mod"))
        .unwrap_or_else(|e| panic!("{e}"));
    let printed = print(&module);
    assert!(
        printed.contains("printf(\"EventTest: g = %g is very large at t = %g\\n\", g, t)"),
        "{printed}"
    );
    let module = parse_file(&root().join("tests/data/mod/crlf_endings.mod"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(module.items.len(), 4);
}

/// nocmodl from the project's Python venv (NEURON 9.0.2), if it is installed.
fn nocmodl() -> Option<(PathBuf, PathBuf)> {
    let home = root().join(".venv/lib/python3.11/site-packages/neuron/.data");
    let bin = home.join("bin/nocmodl");
    bin.is_file().then_some((bin, home))
}

/// The printer writes NMODL that NEURON's own translator accepts. NEURON comes from the venv of
/// scripts/setup-python.sh; without it the test fails rather than proving nothing.
#[test]
fn printed_files_are_accepted_by_nocmodl() {
    let (bin, home) = nocmodl().expect(
        "nocmodl not found in .venv: run scripts/setup-python.sh (the README's test command does)",
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let inc = root().join("tests/data/mod/inc");
    std::fs::create_dir(dir.path().join("inc")).expect("inc dir");
    for e in std::fs::read_dir(&inc).expect("inc files").flatten() {
        std::fs::copy(e.path(), dir.path().join("inc").join(e.file_name())).expect("copy");
    }
    let mut failures = Vec::new();
    for path in all_mod_files() {
        let module = parse_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let name = path.file_name().expect("file name");
        let out = dir.path().join(name);
        std::fs::write(&out, print(&module)).expect("write");
        let result = Command::new(&bin)
            .arg(name)
            .current_dir(dir.path())
            .env("NRNHOME", &home)
            .output()
            .expect("run nocmodl");
        if !result.status.success() {
            failures.push(format!(
                "{}: {}{}",
                path.display(),
                String::from_utf8_lossy(&result.stdout),
                String::from_utf8_lossy(&result.stderr)
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
