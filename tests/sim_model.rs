//! The model file and the public API: errors that name the file and key and suggest the closest name,
//! references, get/set, POINTER bindings, sampling intervals, NaN detection.

mod sim_support;

use sinew::sim::model;
use sinew::sim::{SimOptions, Simulation, VarRef};
use std::path::{Path, PathBuf};

const BASE: &str = r#"
[simulation]
tstop = 5

[[section]]
name = "soma"
L = 10
diam = 10
[section.insert.hh]

[[point]]
name = "stim"
mechanism = "IClamp"
at = "soma(0.5)"
params = { del = 1, dur = 1, amp = 0.2 }
"#;

fn file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sim/inline.toml")
}

fn build(text: &str) -> Result<Simulation, String> {
    let f = file();
    let m = model::parse(&f, text).map_err(|e| e.to_string())?;
    let options = SimOptions {
        library: sim_support::library(),
        ..SimOptions::default()
    };
    // as Simulation::from_model_file does: the key's line and column in the text
    Simulation::from_model(&f, &m, options).map_err(|e| e.at_key_in(text).to_string())
}

fn error(text: &str) -> String {
    match build(text) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => {
            assert!(e.contains("inline.toml"), "the error names the file: {e}");
            e
        }
    }
}

#[test]
fn unknown_mechanism_suggests_and_lists() {
    let e = error(&BASE.replace("[section.insert.hh]", "[section.insert.hhh]"));
    assert!(
        e.contains("inline.toml:9:17: `section[0].insert.hhh`"),
        "{e}"
    );
    assert!(e.contains("did you mean `hh`"), "{e}");
    assert!(
        e.contains("pas") && e.contains("ExpSyn"),
        "lists what exists: {e}"
    );
}

#[test]
fn a_parameter_list_needs_one_value_per_segment() {
    let e = error(&BASE.replace(
        "[section.insert.hh]",
        "nseg = 3\n[section.insert.hh]\ngnabar = [0.12, 0.1]",
    ));
    assert!(
        e.contains("inline.toml:11:10: `section[0].insert.hh.gnabar`")
            && e.contains("expected one value per segment (3 for nseg = 3), got 2"),
        "{e}"
    );
    let e = error(&BASE.replace("amp = 0.2", "amp = [0.2, 0.3]"));
    assert!(
        e.contains("`point[0].params.amp`") && e.contains("`amp` of `IClamp` is one number"),
        "{e}"
    );
}

#[test]
fn parameters_per_segment_reach_their_segments() {
    let text = BASE.replace(
        "[section.insert.hh]",
        "nseg = 3\n[section.insert.hh]\ngnabar = [0.12, 0.1, 0.08]\ngl = 2e-4",
    );
    let sim = build(&text).unwrap();
    for (x, gnabar) in [(0.1, 0.12), (0.5, 0.1), (0.9, 0.08)] {
        let at = |var: &str| {
            let r = sim.resolve(&format!("soma({x}).hh.{var}")).unwrap();
            sim.get(r)
        };
        assert_eq!(at("gnabar"), gnabar, "soma({x})");
        assert_eq!(at("gl"), 2e-4, "soma({x})");
    }
}

#[test]
fn unknown_parameter_suggests_and_lists() {
    let e = error(&BASE.replace("[section.insert.hh]", "[section.insert.hh]\ngnbar = 0.2"));
    assert!(
        e.contains("inline.toml:10:9: `section[0].insert.hh.gnbar`"),
        "{e}"
    );
    assert!(e.contains("did you mean `gnabar`"), "{e}");
    assert!(e.contains("gkbar"), "{e}");
}

#[test]
fn unknown_section_and_bad_location() {
    let e = error(&BASE.replace("at = \"soma(0.5)\"", "at = \"som(0.5)\""));
    assert!(
        e.contains("inline.toml:14:6: `point[0].at`") && e.contains("did you mean `soma`"),
        "{e}"
    );
    let e = error(&BASE.replace("at = \"soma(0.5)\"", "at = \"soma(1.5)\""));
    assert!(e.contains("outside [0, 1]"), "{e}");
}

#[test]
fn unknown_keys_name_the_line() {
    let e = error(&BASE.replace("tstop = 5", "tstop = 5\ntsop = 3"));
    assert!(e.contains("inline.toml:4:1: ") && e.contains("tsop"), "{e}");
    let e = error(&BASE.replace("tstop = 5", "tstop = \"five\""));
    assert!(e.contains("inline.toml:3:9: "), "{e}");
    // in the file's words, not Rust's (`expected f64`)
    assert!(e.contains("expected a number"), "{e}");
}

#[test]
fn mechanism_of_the_wrong_kind() {
    let e = error(&BASE.replace("mechanism = \"IClamp\"", "mechanism = \"pas\""));
    assert!(
        e.contains("`point[0].mechanism`") && e.contains("density mechanism"),
        "{e}"
    );
    // hh is inserted in soma, so the check of its first use passes: every use is checked
    let e = error(&BASE.replace("mechanism = \"IClamp\"", "mechanism = \"hh\""));
    assert!(
        e.contains("`point[0].mechanism`: `hh` is a density mechanism"),
        "{e}"
    );
    let e = error(&format!(
        "{BASE}\n[[artificial]]\nname = \"x\"\nmechanism = \"IClamp\"\n"
    ));
    assert!(
        e.contains("`IClamp` is a point process") && e.contains("here an artificial cell"),
        "{e}"
    );
}

#[test]
fn bad_values() {
    let e = error(&BASE.replace("tstop = 5", "tstop = 5\nsecondorder = 1"));
    assert!(
        e.contains("inline.toml:4:15: `simulation.secondorder`"),
        "{e}"
    );
    assert!(error(&BASE.replace("diam = 10", "diam = -1")).contains("section[0].diam"));
    assert!(
        error(&BASE.replace("tstop = 5", "tstop = 5\nrecord_interval = 0.03"))
            .contains("multiple of dt")
    );
    let dup = format!("{BASE}\n[[artificial]]\nname = \"stim\"\nmechanism = \"NetStim\"\n");
    assert!(error(&dup).contains("already used"));
    let e = error(&format!("{BASE}\n[globals]\nusetable_hhx = 0\n"));
    assert!(
        e.contains("globals.usetable_hhx") && e.contains("usetable_hh"),
        "{e}"
    );
}

#[test]
fn record_and_spike_names_must_fit_a_csv_header() {
    for bad in ["", "v,soma", "v\"", "a\tb"] {
        let e = error(&format!(
            "{BASE}\n[[record]]\nname = {bad:?}\nvar = \"soma(0.5).v\"\n"
        ));
        assert!(e.contains("`record[0].name`"), "{bad:?}: {e}");
        let e = error(&format!(
            "{BASE}\n[[spikes]]\nname = {bad:?}\nsource = \"soma(0.5)\"\n"
        ));
        assert!(e.contains("`spikes[0].name`"), "{bad:?}: {e}");
    }
}

#[test]
fn a_netcon_weight_may_be_one_number() {
    let with = |w: &str| {
        format!(
            "{BASE}\n[[point]]\nname = \"syn\"\nmechanism = \"ExpSyn\"\nat = \"soma(0.5)\"\n[[netcon]]\nsource = \"soma(0.5)\"\ntarget = \"syn\"\nweight = {w}\n"
        )
    };
    let g = |w: &str| {
        let text = format!("{}[[record]]\nname = \"g\"\nvar = \"syn.g\"\n", with(w));
        let mut sim = build(&text).unwrap_or_else(|e| panic!("weight = {w}: {e}"));
        sim.finitialize().unwrap();
        sim.run().unwrap();
        sim.traces().column("g").unwrap().to_vec()
    };
    let one = g("0.01");
    assert!(one.iter().any(|&x| x > 0.0), "the synapse got no event");
    assert_eq!(one, g("[0.01]"));
    assert_eq!(g("1"), g("[1.0]"));
    let e = error(&with("\"x\""));
    assert!(
        e.contains("inline.toml:") && e.contains("expected a number or a list of numbers"),
        "{e}"
    );
}

#[test]
fn records_and_netcons_are_checked() {
    let e = error(&format!(
        "{BASE}\n[[record]]\nname = \"m\"\nvar = \"soma(0.5).hh.mm\"\n"
    ));
    assert!(
        e.contains("`record[0].var`") && e.contains("did you mean `m`"),
        "{e}"
    );
    let e = error(&format!(
        "{BASE}\n[[netcon]]\nsource = \"soma(0.5)\"\ntarget = \"stim\"\n"
    ));
    assert!(
        e.contains("netcon[0].target") && e.contains("NET_RECEIVE"),
        "{e}"
    );
}

#[test]
fn references_get_and_set() {
    let mut sim = build(BASE).unwrap();
    sim.finitialize().unwrap();
    let m = sim.resolve("soma(0.5).hh.m").unwrap();
    assert!((sim.get(m) - 0.0529324853).abs() < 1e-10);
    assert_eq!(
        sim.resolve("soma(0.5).m_hh").unwrap(),
        m,
        "NEURON's var_mech spelling"
    );
    let ena = sim.resolve("soma(0.5).ena").unwrap();
    assert_eq!(sim.get(ena), 50.0);
    let amp = sim.resolve("stim.amp").unwrap();
    assert_eq!(sim.get(amp), 0.2);
    assert_eq!(sim.resolve("t").unwrap(), VarRef::Time);
    let ut = sim.resolve("usetable_hh").unwrap();
    assert_eq!(sim.get(ut), 1.0);
    let e = sim.resolve("soma(0.5).hh.gnabarr").unwrap_err();
    assert!(e.contains("did you mean `gnabar`"), "{e}");
    let e = sim.resolve("stm.amp").unwrap_err();
    assert!(e.contains("did you mean `stim`"), "{e}");
    // The stimulus set through the API changes the run: none keeps v near rest, 1 nA fires.
    let v = sim.resolve("soma(0.5).v").unwrap();
    let mut vmax = |amplitude: f64| {
        sim.finitialize().unwrap();
        sim.set(amp, amplitude);
        let mut vmax = f64::MIN;
        while sim.t() < 3.0 {
            sim.step().unwrap();
            vmax = vmax.max(sim.get(v));
        }
        vmax
    };
    let quiet = vmax(0.0);
    assert!(quiet < -64.0, "no stimulus: v stays near rest, got {quiet}");
    let fired = vmax(1.0);
    assert!(fired > 20.0, "1 nA fires a spike, vmax {fired}");
}

#[test]
fn record_interval_samples_every_k_steps() {
    let text = BASE.replace("tstop = 5", "tstop = 5\nrecord_interval = 0.1")
        + "\n[[record]]\nname = \"v\"\nvar = \"soma(0.5).v\"\n";
    let mut sim = build(&text).unwrap();
    sim.run().unwrap();
    let tr = sim.traces();
    assert_eq!(tr.t.len(), 51);
    assert!((tr.t[10] - 1.0).abs() < 1e-9);
}

#[test]
fn nan_stops_the_run_with_the_place_and_time() {
    // (an infinite number in the model file is refused: set it after the build)
    let mut sim = build(BASE).unwrap();
    let g = sim.resolve("soma(0.5).hh.gnabar").unwrap();
    sim.set(g, f64::INFINITY);
    let e = sim.run().unwrap_err().to_string();
    assert!(e.contains("soma") && e.contains("t = "), "{e}");
}

#[test]
fn pointer_bound_to_a_voltage() {
    let text = r#"
[simulation]
tstop = 3
mechanisms = ["."]

[[section]]
name = "soma"
L = 10
diam = 10
[section.insert.hh]
[section.insert.ptrcopy]

[[point]]
name = "stim"
mechanism = "IClamp"
at = "soma(0.5)"
params = { del = 1, dur = 1, amp = 0.2 }

[[pointer]]
owner = "soma(0.5).ptrcopy"
pointer = "src"
target = "soma(0.5).v"

[[record]]
name = "v"
var = "soma(0.5).v"
[[record]]
name = "copy"
var = "soma(0.5).ptrcopy.copy"
"#;
    let f = file();
    let m = model::parse(&f, text).unwrap();
    let mut sim =
        Simulation::from_model(&f, &m, SimOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap();
    let tr = sim.traces();
    let (v, copy) = (tr.column("v").unwrap(), tr.column("copy").unwrap());
    for i in 1..v.len() {
        assert_eq!(copy[i], 2.0 * v[i], "step {i}");
    }
    let e = error(&text.replace("pointer = \"src\"", "pointer = \"srcc\""));
    assert!(
        e.contains("pointer[0].pointer") && e.contains("did you mean `src`"),
        "{e}"
    );
}

/// x' = -x from 1 by derivimplicit, one step of 0.5 ms under secondorder = 2: NEURON halves dt for
/// the solve (backward Euler over 0.25 ms: x = 1/1.25 = 0.8) and then moves on by dt/2 · x'
/// (0.8 - 0.25 · 0.8 = 0.6), as nocmodl's nrn_state does; secondorder = 0 gives backward Euler over
/// 0.5 ms (1/1.5). The full comparison with NEURON is models/validation/secondorder_solvers.
#[test]
fn secondorder_2_extrapolates_after_derivimplicit_as_neuron() {
    let dir = tempfile::tempdir().unwrap();
    let text = "NEURON { SUFFIX decay }\nSTATE { x }\nINITIAL { x = 1 }\nBREAKPOINT { SOLVE s METHOD derivimplicit }\nDERIVATIVE s { x' = -x }\n";
    std::fs::write(dir.path().join("decay.mod"), text).unwrap();
    let model = |order: u32| {
        format!(
            "[simulation]\ntstop = 0.5\ndt = 0.5\nsecondorder = {order}\nmechanisms = [\".\"]\n\n[[section]]\nname = \"soma\"\n[section.insert.decay]\n\n[[record]]\nname = \"x\"\nvar = \"soma(0.5).decay.x\"\n"
        )
    };
    let file = dir.path().join("model.toml");
    let x_after_one_step = |order: u32| {
        std::fs::write(&file, model(order)).unwrap();
        let mut sim = Simulation::from_model_file(&file).unwrap();
        sim.run().unwrap();
        let traces = sim.traces();
        let x = traces.column("x").unwrap();
        assert_eq!(x.len(), 2, "t = 0 and one step");
        x[1]
    };
    let x2 = x_after_one_step(2);
    assert!((x2 - 0.6).abs() < 1e-9, "secondorder 2: x = {x2}");
    let x0 = x_after_one_step(0);
    assert!((x0 - 1.0 / 1.5).abs() < 1e-9, "secondorder 0: x = {x0}");

    // A mechanism compiled beforehand (without the extrapolation) cannot run under secondorder 2.
    let loaded = sinew::mech::compile::compile_str_with("decay", text, &Default::default())
        .unwrap_or_else(|_| panic!("decay.mod compiles"));
    let mut library = sinew::sim::Library::new();
    library.insert(Box::new(
        sinew::jit::compile(&loaded.mechanism, &Default::default()).unwrap(),
    ));
    let m = model::parse(&file, &model(2)).unwrap();
    let options = SimOptions {
        library,
        ..SimOptions::default()
    };
    let e = match Simulation::from_model(&file, &m, options) {
        Err(e) => e.at_key_in(&model(2)).to_string(),
        Ok(_) => panic!("a mechanism compiled for secondorder 0 ran under secondorder 2"),
    };
    assert!(
        e.contains("model.toml:4:15: `simulation.secondorder`")
            && e.contains(
                "mechanism `decay` (SOLVE s METHOD derivimplicit) was compiled for secondorder = 0"
            ),
        "{e}"
    );
}

#[test]
fn two_mod_files_of_one_mechanism_in_one_folder_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let leak = |g: &str| {
        format!(
            "NEURON {{ SUFFIX twin NONSPECIFIC_CURRENT i }}\nPARAMETER {{ g = {g} }}\nASSIGNED {{ v i }}\nBREAKPOINT {{ i = g * (v + 65) }}\n"
        )
    };
    std::fs::write(dir.path().join("a.mod"), leak("0.001")).unwrap();
    std::fs::write(dir.path().join("b.mod"), leak("0.002")).unwrap();
    let file = dir.path().join("model.toml");
    std::fs::write(
        &file,
        "[simulation]\ntstop = 1\nmechanisms = [\".\"]\n[[section]]\nname = \"soma\"\n[section.insert.twin]\n",
    )
    .unwrap();
    let e = match Simulation::from_model_file(&file) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("two files of one mechanism ran"),
    };
    assert!(
        e.contains("mechanism `twin` is declared by two files")
            && e.contains("a.mod")
            && e.contains("b.mod"),
        "{e}"
    );
}

/// `sinew run` shows the warnings of compiling the model's mechanisms, as `sinew compile` does.
#[test]
fn run_shows_the_mechanisms_warnings() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("sq.mod"),
        "NEURON { SUFFIX sq }\nSTATE { x }\nINITIAL { x = 1 }\nBREAKPOINT { SOLVE s METHOD cnexp }\nDERIVATIVE s { x' = -x*x }\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("model.toml"),
        "[simulation]\ntstop = 1\nmechanisms = [\".\"]\n\n[[section]]\nname = \"soma\"\n[section.insert.sq]\n",
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sinew"))
        .arg("run")
        .arg(dir.path())
        .arg("--out")
        .arg(dir.path().join("out"))
        .arg("--quiet")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("could not translate `s` using cnexp; using derivimplicit")
            && stderr.contains("sq.mod:4:"),
        "{stderr}"
    );
}

/// A .mod file with a Latin-1 byte (an author's name in a comment) is found by its SUFFIX like any
/// other (it used to be skipped: "unknown mechanism").
#[test]
fn a_latin1_mod_file_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = b"COMMENT\nwritten by Ren".to_vec();
    text.push(0xe9); // é in Latin-1
    text.extend_from_slice(b"\nENDCOMMENT\nNEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g }\nPARAMETER { g = 0.001 }\nASSIGNED { v i }\nBREAKPOINT { i = g*(v + 70) }\n");
    std::fs::write(dir.path().join("leak.mod"), text).unwrap();
    let file = dir.path().join("model.toml");
    std::fs::write(
        &file,
        "[simulation]\ntstop = 1\nmechanisms = [\".\"]\n\n[[section]]\nname = \"soma\"\n[section.insert.leak]\n",
    )
    .unwrap();
    let mut sim = Simulation::from_model_file(&file).unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap();
}

/// An array variable is named by element (`a[0]`, `a[2]`); its bare name and a POINTER (which has
/// no value of its own) get errors that say so.
#[test]
fn arrays_by_element_and_pointers_are_explained() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("arr.mod"),
        "NEURON { SUFFIX arr RANGE a POINTER p }\nASSIGNED { a[3] p }\nINITIAL { a[0] = 1 a[2] = 3 }\n",
    )
    .unwrap();
    let model = |var: &str| {
        format!(
            "[simulation]\ntstop = 0.1\nmechanisms = [\".\"]\n\n[[section]]\nname = \"soma\"\n[section.insert.arr]\n\n[[record]]\nname = \"x\"\nvar = \"soma(0.5).arr.{var}\"\n"
        )
    };
    let file = dir.path().join("model.toml");
    let first = |var: &str| {
        std::fs::write(&file, model(var)).unwrap();
        let mut sim = Simulation::from_model_file(&file).map_err(|e| e.to_string())?;
        sim.run().unwrap();
        Ok::<f64, String>(sim.traces().column("x").unwrap()[0])
    };
    assert_eq!(first("a[0]"), Ok(1.0));
    assert_eq!(first("a[2]"), Ok(3.0));
    let e = first("a").unwrap_err();
    assert!(
        e.contains("`a` is an array of 3 elements in `arr`: name one, `a[0]` to `a[2]`"),
        "{e}"
    );
    let e = first("p").unwrap_err();
    assert!(e.contains("`p` is a POINTER of `arr`"), "{e}");
}
