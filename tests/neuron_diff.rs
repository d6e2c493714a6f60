//! Differential test against NEURON 9.0.2: every model in `models/validation/` and `models/golden/`
//! is run by `tests/neuron/harness.py` in NEURON and in this crate's `sinew` binary, and every
//! recorded membrane potential must agree to 1e-6 mV (other variables to 1e-6 relative, spike times
//! to 1e-6 ms).
//!
//! Needs the Python venv with NEURON (`scripts/setup-python.sh` makes `.venv/`); without it the test
//! fails and says so, because a differential test that silently skips proves nothing.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Largest allowed |difference| of a membrane potential (mV).
const TOLERANCE_MV: &str = "1e-6";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The model folders (those holding a model.toml) under `dir`, sorted; none if `dir` is absent.
fn model_folders(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut folders: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("model.toml").is_file())
        .collect();
    folders.sort();
    folders
}

#[test]
fn models_agree_with_neuron() {
    let root = repo();
    let python = root.join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} is missing: run scripts/setup-python.sh to create the venv with NEURON 9.0.2 \
         (this test compares sinew against NEURON and cannot run without it)",
        python.display()
    );
    let harness = root.join("tests/neuron/harness.py");
    let sinew = env!("CARGO_BIN_EXE_sinew");

    let mut models = model_folders(&root.join("models/validation"));
    models.extend(model_folders(&root.join("models/golden")));
    assert!(
        models.len() >= 6,
        "expected at least six models in models/validation and models/golden, found {}",
        models.len()
    );

    let mut failures = Vec::new();
    for model in &models {
        let output = Command::new(&python)
            .arg(&harness)
            .arg(model)
            .args(["--sinew", sinew, "--tolerance", TOLERANCE_MV])
            .env("NEURON_MODULE_OPTIONS", "-nogui")
            .output()
            .unwrap_or_else(|e| panic!("could not start {}: {e}", python.display()));
        let report = format!(
            "{}{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
        println!("=== {}\n{report}", model.display());
        if !output.status.success() {
            failures.push(format!(
                "{} (harness exit status {:?}):\n{report}",
                model.display(),
                output.status.code()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} models differ from NEURON or failed to run:\n\n{}",
        failures.len(),
        models.len(),
        failures.join("\n")
    );
}

/// The validation models' own mechanisms get through sinew's front end (parse, check, lower), so a
/// failure of the differential test above is about numbers, not about a file sinew cannot read.
#[test]
fn validation_mechanisms_lower() {
    let mut mods = Vec::new();
    for model in model_folders(&repo().join("models/validation")) {
        let entries = std::fs::read_dir(&model)
            .unwrap_or_else(|e| panic!("cannot list {}: {e}", model.display()));
        mods.extend(
            entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "mod")),
        );
    }
    mods.sort();
    assert!(
        mods.len() >= 7,
        "expected the validation models' .mod files, found {}",
        mods.len()
    );
    let failures: Vec<String> = mods
        .iter()
        .filter_map(|path| {
            sinew::mech::compile::load_mechanism(path, &[])
                .err()
                .map(|f| sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false))
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
