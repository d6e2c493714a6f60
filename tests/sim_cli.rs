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
    // traces.npy has no header: summary.json names its columns, in traces.csv's order, and units
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(summary["columns"], serde_json::json!(header));
    assert_eq!(
        summary["units"],
        serde_json::json!({"t": "ms", "v": "mV", "g": "uS"})
    );
}

/// summary.json's `units` of a model without a body: NEURON's for `t`, voltages, ion variables and
/// currents, the .mod file's declaration for other variables of mechanisms, null without one.
#[test]
fn summary_gives_each_columns_unit() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("model.toml");
    let records = [
        ("v", "soma(0.5).v"),
        ("time", "t"),
        ("syn_i", "syn.i"),
        ("stim_i", "stim.i"),
        ("stim_amp", "stim.amp"),
        ("ina_hh", "soma(0.5).hh.ina"),
        ("il_hh", "soma(0.5).hh.il"),
        ("pas_i", "soma(0.5).pas.i"),
        ("ina", "soma(0.5).ina"),
        ("ena", "soma(0.5).ena"),
        ("nai", "soma(0.5).nai"),
        ("gnabar", "soma(0.5).hh.gnabar"),
        ("m", "soma(0.5).hh.m"),
    ];
    let mut text = String::from(
        "[simulation]\ntstop = 1\n[[section]]\nname = \"soma\"\n[section.insert.hh]\n[section.insert.pas]\n\
         [[point]]\nname = \"syn\"\nmechanism = \"ExpSyn\"\nat = \"soma(0.5)\"\n\
         [[point]]\nname = \"stim\"\nmechanism = \"IClamp\"\nat = \"soma(0.5)\"\n",
    );
    for (name, var) in records {
        text += &format!("[[record]]\nname = \"{name}\"\nvar = \"{var}\"\n");
    }
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("out");
    let output = sinew_run(&file, &out, &["--quiet"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let csv = std::fs::read_to_string(out.join("traces.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(summary["columns"], serde_json::json!(header));
    assert_eq!(header.len(), 1 + records.len());
    let units = &summary["units"];
    for (name, unit) in [
        ("t", "ms"),
        ("v", "mV"),
        ("time", "ms"),
        // a point process's currents are in nA (ExpSyn declares `i (nanoamp)`)
        ("syn_i", "nA"),
        ("stim_i", "nA"),
        ("stim_amp", "nA"),
        // a density mechanism's in mA/cm2
        ("ina_hh", "mA/cm2"),
        ("il_hh", "mA/cm2"),
        ("pas_i", "mA/cm2"),
        ("ina", "mA/cm2"),
        ("ena", "mV"),
        ("nai", "mM"),
        ("gnabar", "S/cm2"),
    ] {
        assert_eq!(units[name], unit, "unit of `{name}`: {units}");
    }
    // hh declares no unit for its gates
    assert!(units["m"].is_null(), "{units}");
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

#[test]
fn an_array_parameter_takes_a_list_of_its_elements() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("arrp.mod"),
        "NEURON { SUFFIX arrp RANGE w, s }\nPARAMETER { w[3] }\nASSIGNED { s }\n\
         BREAKPOINT { s = w[0] + 10 * w[1] + 100 * w[2] }\n",
    )
    .unwrap();
    let model = dir.path().join("model.toml");
    let write = |w: &str| {
        let text = format!(
            "[simulation]\ntstop = 0.05\nmechanisms = [\".\"]\n[[section]]\nname = \"soma\"\n\
             nseg = 2\n[section.insert.arrp]\nw = {w}\n[[record]]\nname = \"s\"\n\
             var = \"soma(0.75).arrp.s\"\n"
        );
        std::fs::write(&model, text).unwrap();
    };
    // one number is not an array (it used to set the first element only)
    write("2");
    let output = sinew_run(&model, &dir.path().join("out"), &["--quiet"]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("model.toml:8:5: `section[0].insert.arrp.w`")
            && stderr.contains("is an array of 3 in `arrp`: expected a list of 3 numbers")
            && stderr.contains("got the number 2"),
        "{stderr}"
    );
    // a list as long as the array is its elements, in every segment (even when nseg = 2 …)
    write("[1, 2, 3]");
    let out = dir.path().join("out");
    let output = sinew_run(&model, &out, &["--quiet"]);
    assert!(output.status.success(), "{output:?}");
    let traces = std::fs::read_to_string(out.join("traces.csv")).unwrap();
    assert_eq!(traces.lines().last(), Some("0.05,321"), "{traces}");
    // … and a list of another length is refused
    write("[1, 2]");
    let output = sinew_run(&model, &dir.path().join("out2"), &["--quiet"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("got 2 numbers"), "{stderr}");
    // an element is not set on its own: the whole array is
    write("[1, 2, 3]\n\"w[1]\" = 3");
    let output = sinew_run(&model, &dir.path().join("out4"), &["--quiet"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("`section[0].insert.arrp.w[1]`")
            && stderr.contains("set the whole array `w` with a list"),
        "{stderr}"
    );
    // an array of one is an array too
    std::fs::write(
        dir.path().join("arrp.mod"),
        "NEURON { SUFFIX arrp RANGE w, s }\nPARAMETER { w[1] }\nASSIGNED { s }\n\
         BREAKPOINT { s = 7 * w[0] }\n",
    )
    .unwrap();
    write("[3]");
    let out = dir.path().join("out3");
    let output = sinew_run(&model, &out, &["--quiet"]);
    assert!(output.status.success(), "{output:?}");
    let traces = std::fs::read_to_string(out.join("traces.csv")).unwrap();
    assert_eq!(traces.lines().last(), Some("0.05,21"), "{traces}");
}

#[test]
fn a_point_process_needing_a_segment_is_refused_at_a_section_end() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("ppd.mod"),
        "NEURON { POINT_PROCESS ppd RANGE d }\nASSIGNED { d diam }\nBREAKPOINT { d = diam }\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("ppi.mod"),
        "NEURON { POINT_PROCESS ppi USEION na READ ena RANGE e }\nASSIGNED { e ena (mV) }\n\
         BREAKPOINT { e = ena }\n",
    )
    .unwrap();
    let model = dir.path().join("model.toml");
    for (mech, at, needs) in [
        ("ppd", "soma(1)", Some("reads diam")),
        ("ppi", "soma(0)", Some("uses the ion na")),
        ("ppd", "soma(0.9)", None),
        ("IClamp", "soma(1)", None),
    ] {
        std::fs::write(
            &model,
            format!(
                "[simulation]\ntstop = 0.05\nmechanisms = [\".\"]\n[[section]]\nname = \"soma\"\n\
                 [[point]]\nname = \"p\"\nmechanism = \"{mech}\"\nat = \"{at}\"\n"
            ),
        )
        .unwrap();
        let out = dir.path().join(format!("out_{mech}_{}", at.len()));
        let output = sinew_run(&model, &out, &["--quiet"]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        match needs {
            Some(needs) => assert!(
                stderr.contains("model.toml:9:6: `point[0].at`") && stderr.contains(needs),
                "{mech} at {at}: {stderr}"
            ),
            None => assert!(output.status.success(), "{mech} at {at}: {stderr}"),
        }
    }
}

fn sinew_run(model: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["run", "--out"])
        .arg(out)
        .arg(model)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_linked_run_needs_a_stop_time_too() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/openloop_hh");
    let dir = tempfile::tempdir().unwrap();
    for bad in ["0", "-5", "nan", "inf"] {
        let out = dir.path().join(format!("out{bad}"));
        let output = sinew_run(&model, &out, &["--quiet", &format!("--tstop={bad}")]);
        assert_eq!(output.status.code(), Some(1), "--tstop {bad}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.contains("--tstop") && stderr.contains("expected a finite stop time > 0 ms"),
            "{stderr}"
        );
        assert!(!out.exists(), "no output for --tstop {bad}");
    }
}

#[test]
fn a_stop_time_of_0_in_the_model_file_is_refused_at_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("model.toml");
    std::fs::write(
        &file,
        "[simulation]\ntstop = 0\n[[section]]\nname = \"soma\"\n[section.insert.hh]\n",
    )
    .unwrap();
    let output = sinew_run(&file, &dir.path().join("out"), &["--quiet"]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("model.toml:2:9: `simulation.tstop`: expected a finite stop time > 0 ms"),
        "{stderr}"
    );
}

#[test]
fn an_output_folder_that_cannot_be_written_is_refused_before_the_run() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/closedloop_cpg");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("afile");
    std::fs::write(&file, "keep me").unwrap();
    for out in [file.clone(), file.join("sub/folder")] {
        let output = sinew_run(&model, &out, &[]);
        assert_eq!(output.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.contains("--out") && stderr.contains("afile is not a folder"),
            "{stderr}"
        );
        // refused before the run, which would have printed its time split: the error alone
        assert!(!stderr.contains("MuJoCo"), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_model_file_of_another_name_is_linked_only_with_link() {
    let dir = tempfile::tempdir().unwrap();
    let variant = dir.path().join("variant.toml");
    std::fs::write(
        &variant,
        "[simulation]\ntstop = 1\n[[section]]\nname = \"soma\"\n[section.insert.hh]\n",
    )
    .unwrap();
    let leg = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/rat_hindlimb/rat_hindlimb_closedloop.xml");
    let link = dir.path().join("link.toml");
    std::fs::write(&link, format!("mjcf = {:?}\n", leg.display().to_string())).unwrap();
    let header = |out: &Path| {
        let csv = std::fs::read_to_string(out.join("traces.csv")).unwrap();
        csv.lines().next().unwrap().to_string()
    };
    // beside variant.toml, link.toml is not used: a note says how to use it
    let out = dir.path().join("neural");
    let output = sinew_run(&variant, &out, &[]);
    assert!(output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("link.toml is not used") && stderr.contains("--link"),
        "{stderr}"
    );
    assert!(!header(&out).contains("hip"), "{}", header(&out));
    // with --link: the body's default records (every joint, every tendon length)
    let out = dir.path().join("linked");
    let link_arg = format!("--link={}", link.display());
    let output = sinew_run(&variant, &out, &["--quiet", &link_arg]);
    assert!(output.status.success(), "{output:?}");
    assert!(header(&out).contains(",hip,"), "{}", header(&out));
    // a --link that does not exist
    let output = sinew_run(&variant, &dir.path().join("x"), &["--link=nope.toml"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("--link nope.toml: no such file"));
}

/// `--tstop` shorter than one step (the model file's tstop is checked so too) is refused.
#[test]
fn a_tstop_shorter_than_one_step_is_refused() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/validation/hh_soma");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let output = sinew_run(&model, &out, &["--quiet", "--tstop=0.01"]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("--tstop 0.01: tstop 0.01 ms is shorter than one step of dt = 0.025 ms"),
        "{stderr}"
    );
    assert!(!out.exists());
    // in model.toml: its place; no step at all, or one past tstop
    let text = std::fs::read_to_string(model.join("model.toml")).unwrap();
    let (head, tail) = text.split_once("tstop = ").unwrap();
    let rest = tail.split_once('\n').unwrap().1;
    let line = head.lines().count() + 1;
    let short = dir.path().join("model.toml");
    for (tstop, why) in [
        ("0.01", "take no step at all"),
        ("0.02", "end at t = dt, past tstop"),
    ] {
        let edited = format!("{head}tstop = {tstop}\n{rest}").replace(
            "mechanisms = [\"",
            &format!("mechanisms = [\"{}/", model.display()),
        );
        std::fs::write(&short, edited).unwrap();
        let output = sinew_run(&short, &out, &["--quiet"]);
        assert_eq!(output.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&output.stderr);
        let place = format!("model.toml:{line}:9: `simulation.tstop`: tstop {tstop} ms is shorter");
        assert!(stderr.contains(&place) && stderr.contains(why), "{stderr}");
        assert!(!out.exists());
        // --tstop replaces it
        let output = sinew_run(&short, &out, &["--quiet", "--tstop=1"]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(0), "{stderr}");
        std::fs::remove_dir_all(&out).unwrap();
    }
}
