//! The simulator's side of FUNCTION_TABLE, FOR_NETCONS and LONGITUDINAL_DIFFUSION, on the models of
//! `models/validation/{function_table,fornetcons,long_diffusion}` (which tests/neuron_diff.rs
//! compares with NEURON): model-file errors, and properties that hold whatever the numbers are.

use sinew::sim::{SimOptions, Simulation, model};
use std::path::{Path, PathBuf};

fn folder(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/validation")
        .join(name)
}

fn model_text(name: &str) -> String {
    std::fs::read_to_string(folder(name).join("model.toml")).expect("validation model exists")
}

/// Builds a simulation from model text placed in the folder of validation model `name`.
fn build(name: &str, text: &str) -> Result<Simulation, String> {
    build_result(name, text)
}

/// The build error (the test fails if the model builds).
fn build_error(name: &str, text: &str) -> String {
    match build_result(name, text) {
        Ok(_) => panic!("the model was expected to be refused"),
        Err(e) => e,
    }
}

fn build_result(name: &str, text: &str) -> Result<Simulation, String> {
    let file = folder(name).join("model.toml");
    let m = model::parse(&file, text).map_err(|e| e.to_string())?;
    Simulation::from_model(&file, &m, SimOptions::default()).map_err(|e| e.to_string())
}

/// The model text with the `[function_tables.tabgate.<f>]` table replaced by `replacement`.
fn with_table(f: &str, replacement: &str) -> String {
    let text = model_text("function_table");
    let header = format!("[function_tables.tabgate.{f}]\n");
    let start = text.find(&header).expect("table in the model");
    let rest = &text[start + header.len()..];
    let end = rest
        .find("\n\n")
        .map_or(text.len(), |e| start + header.len() + e);
    format!("{}{}{}", &text[..start], replacement, &text[end..])
}

#[test]
fn function_tables_fill_before_initial() {
    let mut sim = build("function_table", &model_text("function_table")).unwrap();
    sim.finitialize().unwrap();
    // INITIAL sets m = minf(-65): halfway between (-70, 0.05) and (-60, 0.2).
    let m = sim.get(sim.resolve("soma(0.5).tabgate.m").unwrap());
    assert!((m - 0.125).abs() < 1e-15, "m = {m}");
    sim.run().unwrap();
}

#[test]
fn a_table_never_supplied_is_a_build_error() {
    let err = build_error("function_table", &with_table("tau", ""));
    assert!(
        err.contains("FUNCTION_TABLE tau of mechanism tabgate has no values")
            && err.contains("[function_tables.tabgate.tau]"),
        "{err}"
    );
}

#[test]
fn table_mistakes_name_the_key() {
    let cases = [
        (
            "minf",
            "[function_tables.tabgate.minf]\nx = [1, 2, 3]\ny = [1, 2]",
            "function_tables.tabgate.minf.y",
            "2 values for 3 x points",
        ),
        (
            "minf",
            "[function_tables.tabgate.minf]\nx = [1, 3, 2]\ny = [1, 2, 3]",
            "function_tables.tabgate.minf.x",
            "increase strictly",
        ),
        (
            "minf",
            "[function_tables.tabgate.minf]\nvalue = 1\nx = [1]",
            "function_tables.tabgate.minf",
            "cannot be combined",
        ),
        (
            "minf",
            "[function_tables.tabgate.minf]\nx1 = [1]\nx2 = [1]\ny = [[1]]",
            "function_tables.tabgate.minf",
            "one argument",
        ),
        (
            "tau",
            "[function_tables.tabgate.tau]\ncsv = \"missing.csv\"",
            "function_tables.tabgate.tau.csv",
            "cannot read",
        ),
        (
            "scale",
            "[function_tables.tabgate.scale]\nvalue = 1\n[function_tables.tabgate.tua]\nvalue = 2",
            "function_tables.tabgate.tua",
            "did you mean `tau`",
        ),
        (
            "scale",
            "[function_tables.tabgate.scale]\nvalue = 1\n[function_tables.hh.tau]\nvalue = 2",
            "function_tables.hh",
            "unknown mechanism with a FUNCTION_TABLE `hh`",
        ),
    ];
    for (f, table, key, message) in cases {
        let err = build_error("function_table", &with_table(f, table));
        assert!(
            err.contains(&format!("`{key}`")) && err.contains(message),
            "expected `{key}` and {message:?} in: {err}"
        );
    }
    let many: Vec<String> = (0..1001).map(|i| i.to_string()).collect();
    let list = many.join(", ");
    let err = build_error(
        "function_table",
        &with_table(
            "minf",
            &format!("[function_tables.tabgate.minf]\nx = [{list}]\ny = [{list}]"),
        ),
    );
    assert!(
        err.contains("1001 points") && err.contains("at most 1000"),
        "{err}"
    );
}

#[test]
fn tables_change_the_result() {
    // The same model with a different constant scale: the gated current, and so v, differ.
    let run = |scale: &str| {
        let text = with_table(
            "scale",
            &format!("[function_tables.tabgate.scale]\nvalue = {scale}"),
        );
        let mut sim = build("function_table", &text).unwrap();
        sim.run().unwrap();
        let traces = sim.traces();
        let v = traces.names.iter().position(|c| c == "v").unwrap();
        *traces.columns[v].last().unwrap()
    };
    let (a, b) = (run("0.75"), run("0.25"));
    assert!((a - b).abs() > 1e-3, "v at tstop: {a} vs {b}");
}

/// g of the stdpsyn model sampled at every step, with the synapse's dw set before the run.
fn synapse_g(dw: f64) -> (Vec<f64>, Vec<f64>) {
    let mut sim = build("fornetcons", &model_text("fornetcons")).unwrap();
    sim.finitialize().unwrap();
    sim.set(sim.resolve("syn.dw").unwrap(), dw);
    let g = sim.resolve("syn.g").unwrap();
    let (mut ts, mut gs) = (Vec::new(), Vec::new());
    while sim.t() < sim.tstop() - 0.5 * sim.dt() {
        sim.step().unwrap();
        ts.push(sim.t());
        gs.push(sim.get(g));
    }
    (ts, gs)
}

#[test]
fn for_netcons_updates_every_netcon_of_the_target() {
    let (ts, with) = synapse_g(0.0005);
    let (_, without) = synapse_g(0.0);
    // Events: ns1 → t = 6, 16, …; ns2 → t = 14, 21, …. Up to the second event the weights are the
    // model file's; the event at 6 adds dw to both NetCons, so ns2's first event (weight 0.002)
    // arrives with 0.0025.
    for (k, &t) in ts.iter().enumerate() {
        if t < 13.9 {
            assert_eq!(with[k], without[k], "t = {t}");
        }
    }
    let k = ts.iter().position(|&t| t > 14.4).unwrap();
    let extra = with[k] - without[k];
    let expected = 0.0005 * (-(ts[k] - 14.0) / 3.0f64).exp();
    assert!(
        (extra - expected).abs() < 0.05 * expected,
        "extra g {extra} at t = {}, expected about {expected}",
        ts[k]
    );
    // By the end every event has strengthened both inputs: 9 events, so the last (ns2's at 42)
    // carries 0.002 + 8 dw.
    assert!(with.last().unwrap() > without.last().unwrap());
}

/// Σ (c + b) · volume over all segments of the cdiff model (volume ∝ diam² · segment length).
fn total_amount(sim: &Simulation, sections: &[(&str, u32, f64, f64)]) -> f64 {
    let mut total = 0.0;
    for &(name, nseg, length, diam) in sections {
        for j in 0..nseg {
            let x = (j as f64 + 0.5) / nseg as f64;
            let c = sim.get(sim.resolve(&format!("{name}({x}).cdiff.c")).unwrap());
            let b = sim.get(sim.resolve(&format!("{name}({x}).cdiff.b")).unwrap());
            total += (c + b) * diam * diam * length / nseg as f64;
        }
    }
    total
}

#[test]
fn longitudinal_diffusion_conserves_and_spreads() {
    let sections = [
        ("soma", 3, 30.0, 4.0),
        ("dend", 5, 40.0, 2.0),
        ("back", 2, 10.0, 1.0),
        ("side", 2, 12.0, 1.5),
    ];
    let mut sim = build("long_diffusion", &model_text("long_diffusion")).unwrap();
    sim.finitialize().unwrap();
    let before = total_amount(&sim, &sections);
    let dend_tip = sim.resolve("dend(0.9).cdiff.c").unwrap();
    let back = sim.resolve("back(0.75).cdiff.c").unwrap();
    assert_eq!(sim.get(dend_tip), 0.0);
    sim.run_until(20.0).unwrap();
    let after = total_amount(&sim, &sections);
    assert!(
        (after - before).abs() < 1e-12 * before,
        "amount {before} → {after}"
    );
    // It reached the far end of the dendrite at soma(1) and the section at soma(0).
    assert!(sim.get(dend_tip) > 0.0 && sim.get(back) > 0.01);
}

#[test]
fn diffusion_acts_only_through_gradients() {
    let text = model_text("long_diffusion")
        .replace("cstart = 1.0", "cstart = 0.3")
        .replace("cstart = 0.5", "cstart = 0.3")
        .replace(
            "[section.insert.cdiff]\n\n",
            "[section.insert.cdiff]\ncstart = 0.3\n\n",
        )
        .replace(
            "[section.insert.cdiff]\nD = 0.8",
            "[section.insert.cdiff]\nD = 0.8\ncstart = 0.3",
        );
    let mut sim = build("long_diffusion", &text).unwrap();
    sim.finitialize().unwrap();
    for r in ["soma(0.1)", "dend(0.9)", "back(0.75)", "side(0.25)"] {
        assert_eq!(
            sim.get(sim.resolve(&format!("{r}.cdiff.c")).unwrap()),
            0.3,
            "{r}"
        );
    }
    sim.run_until(10.0).unwrap();
    // Binding makes c fall faster in thin sections (its rate is per volume), but along each
    // section c stays uniform within rounding: no gradient, no flux. Across sections with different
    // diameters it is not uniform, which is what the flux then evens out, so compare within each.
    let mut none = build(
        "long_diffusion",
        &text.replace("D = 0.8\n", "").replace(
            "[section.insert.cdiff]\n",
            "[section.insert.cdiff]\nD = 0\n",
        ),
    )
    .unwrap();
    none.run_until(10.0).unwrap();
    let mut moved = 0.0f64;
    for r in [
        "soma(0.1)",
        "soma(0.5)",
        "dend(0.9)",
        "back(0.75)",
        "side(0.25)",
    ] {
        let c = |s: &Simulation| s.get(s.resolve(&format!("{r}.cdiff.c")).unwrap());
        assert!(c(&sim) < 0.3, "{r}: binding lowers c");
        moved = moved.max((c(&sim) - c(&none)).abs());
    }
    // With D = 0 nothing couples the sections; with diffusion the thick soma's c (falling
    // slowest) flows out, so the two runs differ.
    assert!(moved > 1e-6, "diffusion had no effect: {moved}");
    let along = |s: &Simulation, a: &str, b: &str| {
        let c = |r: &str| s.get(s.resolve(&format!("{r}.cdiff.c")).unwrap());
        (c(a) - c(b)).abs()
    };
    assert!(along(&none, "dend(0.1)", "dend(0.9)") < 1e-15);
    assert!(along(&none, "soma(0.1)", "soma(0.9)") < 1e-15);
}

#[test]
fn two_argument_tables_from_rows_and_csv() {
    let dir = std::env::temp_dir().join(format!("sinew_ft2_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("ft2.mod"),
        "NEURON { SUFFIX ft2 RANGE a, b, y }\nFUNCTION_TABLE tab2(a, b)\n\
         PARAMETER { a = 0.5 b = 1.5 }\nASSIGNED { y }\nINITIAL { y = tab2(a, b) }\n",
    )
    .unwrap();
    // f(a, b) = 1 + 2a − b + ab/2 is bilinear, so interpolation on any grid reproduces it.
    let f = |a: f64, b: f64| 1.0 + 2.0 * a - b + 0.5 * a * b;
    let (x1, x2) = ([0.0, 1.0, 3.0], [-1.0, 2.0]);
    let rows: Vec<String> = x1
        .iter()
        .map(|&a| format!("[{}, {}]", f(a, x2[0]), f(a, x2[1])))
        .collect();
    let mut csv = String::from("a\\b,-1,2\n");
    for &a in &x1 {
        csv.push_str(&format!("{a},{},{}\n", f(a, x2[0]), f(a, x2[1])));
    }
    std::fs::write(dir.join("grid.csv"), csv).unwrap();
    let base =
        "[simulation]\nmechanisms = [\".\"]\n[[section]]\nname = \"s\"\n[section.insert.ft2]\n";
    let inline = format!(
        "{base}[function_tables.ft2.tab2]\nx1 = [0, 1, 3]\nx2 = [-1, 2]\ny = [{}]\n",
        rows.join(", ")
    );
    let from_csv = format!("{base}[function_tables.ft2.tab2]\ncsv = \"grid.csv\"\n");
    let file = dir.join("model.toml");
    for text in [inline, from_csv] {
        let m = model::parse(&file, &text).unwrap();
        let mut sim = Simulation::from_model(&file, &m, SimOptions::default()).unwrap();
        sim.finitialize().unwrap();
        let y = sim.get(sim.resolve("s(0.5).ft2.y").unwrap());
        assert!((y - f(0.5, 1.5)).abs() < 1e-12, "y = {y}");
    }
    let wrong =
        format!("{base}[function_tables.ft2.tab2]\nx1 = [0, 1]\nx2 = [-1, 2]\ny = [[1, 2]]\n");
    let m = model::parse(&file, &wrong).unwrap();
    let err = match Simulation::from_model(&file, &m, SimOptions::default()) {
        Ok(_) => panic!("a table with a missing row was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("expected 2 rows"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
