//! `sinew run` on a plain model: the output files, their headers and the summary.

use std::path::Path;
use std::process::Command;

#[test]
fn run_writes_traces_spikes_summary_and_figure() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/golden/pas_expsyn");
    let out = tempfile::tempdir().unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["run", "--quiet", "--out"])
        .arg(out.path())
        .arg(&model)
        .status()
        .unwrap();
    assert!(status.success());
    for f in [
        "traces.csv",
        "traces.npy",
        "spikes.csv",
        "summary.json",
        "figure.svg",
        "figure.png",
    ] {
        assert!(out.path().join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.path().join("traces.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,v,g"));
    assert_eq!(lines.next(), Some("0,-65,0"));
    assert_eq!(csv.lines().count(), 1 + 1601);
    let spikes = std::fs::read_to_string(out.path().join("spikes.csv")).unwrap();
    assert_eq!(spikes, "source,t\nns,5\nns,15\nns,25\n");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["steps"], 1600);
    assert_eq!(summary["spike_counts"]["ns"], 3);
}

#[test]
fn run_reports_model_errors() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("model.toml");
    std::fs::write(
        &file,
        "[simulation]\ntstop = 1\n[[section]]\nname = \"soma\"\n[section.insert.hhx]\n",
    )
    .unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["run", "--quiet", "--out"])
        .arg(dir.path().join("out"))
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("model.toml") && stderr.contains("section[0].insert.hhx"),
        "{stderr}"
    );
    assert!(stderr.contains("did you mean `hh`"), "{stderr}");
    assert!(!dir.path().join("out").exists(), "no output on error");
}
