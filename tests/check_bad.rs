//! Bad-input cases: every tests/data/bad/*.mod is parsed and checked, its rendered diagnostics
//! (colourless) are snapshotted, and the verdict is compared with the file's `: expect:` line. The first
//! line of each file records what nocmodl 9.0.2 says about it.

use sinew::nmodl::check::{CheckOptions, check};
use sinew::nmodl::diag::{self, Diagnostic};
use sinew::nmodl::parse::{ParseOptions, parse};
use sinew::nmodl::source::SourceMap;
use std::path::Path;

fn diagnose(path: &Path) -> (SourceMap, Vec<Diagnostic>) {
    let text = std::fs::read_to_string(path).expect("readable test file");
    let mut sources = SourceMap::new();
    // A relative name keeps the snapshots independent of the checkout's location.
    let name = format!(
        "tests/data/bad/{}",
        path.file_name().unwrap().to_string_lossy()
    );
    let id = sources.add(name, text);
    let diags = match parse(&mut sources, id, &ParseOptions::default()) {
        Ok(module) => {
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            check(
                &sources,
                &module,
                &CheckOptions {
                    units: false,
                    default_name: Some(stem),
                },
            )
            .diagnostics
        }
        Err(d) => d,
    };
    (sources, diags)
}

#[test]
fn bad_inputs() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mod"))
        .collect();
    files.sort();
    assert!(files.len() >= 30, "only {} bad-input cases", files.len());
    let mut wrong = vec![];
    for path in &files {
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(path).unwrap();
        let expect_error = text.lines().any(|l| l.trim() == ": expect: error");
        let (sources, diags) = diagnose(path);
        let rendered = diag::render(&sources, &diags, false);
        insta::assert_snapshot!(stem.clone(), rendered);
        let has_error = diags.iter().any(|d| d.is_error());
        if has_error != expect_error {
            wrong.push(format!(
                "{stem}: expected error = {expect_error}, got {has_error}"
            ));
        }
        if !expect_error {
            assert!(
                !diags.is_empty(),
                "{stem}: expected at least a warning or note"
            );
        }
    }
    assert!(wrong.is_empty(), "verdicts differ:\n{}", wrong.join("\n"));
}

/// The good test files (tests/data/mod/, all accepted by nocmodl 9.0.2) pass `check` with no error:
/// the other side of the bad-input cases, e.g. LOCAL placement that nocmodl allows.
#[test]
fn good_inputs_have_no_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mod");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mod"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "only {} good test files", files.len());
    let mut wrong = vec![];
    for path in &files {
        let mut sources = SourceMap::new();
        let id = sources.load(path).unwrap();
        let diags = match parse(&mut sources, id, &ParseOptions::default()) {
            Ok(module) => {
                let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
                let options = CheckOptions {
                    units: false,
                    default_name: Some(stem),
                };
                check(&sources, &module, &options).diagnostics
            }
            Err(d) => d,
        };
        if diags.iter().any(|d| d.is_error()) {
            wrong.push(diag::render(&sources, &diags, false));
        }
    }
    assert!(
        wrong.is_empty(),
        "errors in good files:\n{}",
        wrong.join("\n")
    );
}
