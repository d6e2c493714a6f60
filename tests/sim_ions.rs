//! Ions against NEURON 9.0.2: a mechanism that writes cai makes eca follow Nernst every step; the
//! concentration starts from cai0; ion currents are summed and zeroed each step. Expected values
//! printed by tests/data/neuron/ca_nernst.py (tests/data/neuron/ca_nernst.out) with the .mod files in
//! tests/data/sim/ (and their hand-written equivalents in `sim_support`, which test the simulator's ion
//! handling on its own).

mod sim_support;

use sinew::sim::{Backend, SimOptions, Simulation};
use std::path::Path;

/// ca_nernst.out: t, v, cai, eca, ica.
const NEURON: [(f64, f64, f64, f64, f64); 7] = [
    (
        0.0,
        -65.0000000000,
        5.0000000000e-05,
        132.1552472652,
        -3.9431049453e-02,
    ),
    (
        0.025,
        -64.0346373682,
        5.6052356308e-04,
        132.1552472652,
        -3.9431049453e-02,
    ),
    (
        1.0,
        26.5846579886,
        1.1075620678e-02,
        64.8919893011,
        -7.1026715106e-03,
    ),
    (
        3.0,
        -63.4710396695,
        3.1540887549e-02,
        51.8550003835,
        -2.3110035011e-02,
    ),
    (
        6.0,
        -69.6030756209,
        5.4160152422e-02,
        45.0618399342,
        -2.2926432625e-02,
    ),
    (
        10.0,
        9.6335932329,
        8.1352052364e-02,
        39.9317657564,
        -6.2226840221e-03,
    ),
    (
        20.0,
        9.8564590153,
        1.2337644028e-01,
        34.7327868196,
        -5.4708180957e-03,
    ),
];

#[derive(Clone, Copy, Debug)]
enum Mechs {
    Native,
    Compiled(Backend),
}

fn check(mechs: Mechs) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sim/ca_nernst.toml");
    let options = match mechs {
        Mechs::Native => SimOptions {
            library: sim_support::library(),
            ..SimOptions::default()
        },
        Mechs::Compiled(backend) => SimOptions {
            backend,
            ..SimOptions::default()
        },
    };
    let mut sim =
        Simulation::from_model_file_with(&file, options).unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap();
    let tr = sim.traces();
    for (t, v, cai, eca, ica) in NEURON {
        let i = tr.t.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
        let close = |name: &str, want: f64, tol: f64| {
            let got = tr.column(name).unwrap()[i];
            assert!(
                (got - want).abs() <= tol,
                "{mechs:?} {name}({t}): got {got:e}, NEURON {want:e}"
            );
        };
        close("v", v, 1e-6);
        close("cai", cai, 1e-9 * cai.abs()); // printed to 11 significant digits
        close("eca", eca, 1e-6);
        close("ica", ica, 1e-9 * ica.abs());
    }
}

#[test]
fn calcium_nernst_every_step_jit() {
    check(Mechs::Compiled(Backend::Jit));
}

#[test]
fn calcium_nernst_every_step_interp() {
    check(Mechs::Compiled(Backend::Interp));
}

#[test]
fn calcium_nernst_every_step_native() {
    check(Mechs::Native);
}
