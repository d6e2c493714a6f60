//! Every .mod file the project knows parses, and print → re-parse gives the same AST.
//! Files: NEURON 9.0.2's shipped .mod files (fetched by scripts/fetch-neuron-mods.sh into
//! target/neuron-mods/), tests/data/mod/, tests/data/realworld/, mechanisms/ and models/ (recursively).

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
