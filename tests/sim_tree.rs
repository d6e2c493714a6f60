//! A branched cell against NEURON 9.0.2: tree order, connections at x = 0, 1 and an interior point,
//! zero-area end nodes, mixed geometry. Expected values printed by tests/data/neuron/branched.py
//! (output in tests/data/neuron/branched.out).

mod sim_support;

use sinew::sim::{SimOptions, Simulation};
use std::path::Path;

/// branched.out: t, then v at soma(0.5), d1(0.9), d1(1), d2(0.8), d3(0.75), d2(0).
const NEURON: [(f64, [f64; 6]); 7] = [
    (
        0.025,
        [
            -64.9993384057,
            -65.0001902627,
            -65.0001902627,
            -64.9992554436,
            -65.1044180743,
            -64.9993383618,
        ],
    ),
    (
        2.5,
        [
            -63.1284476275,
            -65.5030218686,
            -65.5030218686,
            -47.4992046569,
            -65.8756730515,
            -63.1267210742,
        ],
    ),
    (
        3.0,
        [
            -57.8497803156,
            -65.1820039393,
            -65.1820039393,
            -13.4330186690,
            -65.1395708441,
            -57.8448842057,
        ],
    ),
    (
        4.0,
        [
            35.8915236401,
            -56.1819433058,
            -56.1819433058,
            15.1797825606,
            -47.2749257459,
            35.8893155646,
        ],
    ),
    (
        6.0,
        [
            -54.3704336366,
            -31.5956277366,
            -31.5956277366,
            -71.2119841367,
            -36.4876420439,
            -54.3749819240,
        ],
    ),
    (
        10.0,
        [
            -72.9199970255,
            -68.8362559158,
            -68.8362559158,
            -73.3622377921,
            -69.8219341152,
            -72.9201385753,
        ],
    ),
    (
        15.0,
        [
            -68.9226996391,
            -69.1379329124,
            -69.1379329124,
            -68.7612294853,
            -69.2686438031,
            -68.9226648869,
        ],
    ),
];
const NAMES: [&str; 6] = ["soma", "d1_0.9", "d1_1", "d2_0.8", "d3_0.75", "d2_0"];

fn check(options: SimOptions, label: &str) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/golden/branched/model.toml");
    let mut sim =
        Simulation::from_model_file_with(&file, options).unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap();
    assert_eq!(sim.counters().resting_steps, 0, "hh and pas carry current");
    let tr = sim.traces();
    for (t, values) in NEURON {
        let i = tr.t.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
        for (name, want) in NAMES.iter().zip(values) {
            let got = tr.column(name).unwrap()[i];
            assert!(
                (got - want).abs() <= 1e-6,
                "{label} {name}({t}): got {got:.10}, NEURON {want:.10}"
            );
        }
    }
}

#[test]
fn branched_cell_native_mechanisms() {
    check(
        SimOptions {
            library: sim_support::library(),
            ..SimOptions::default()
        },
        "native",
    );
}

#[test]
fn branched_cell_jit() {
    check(SimOptions::default(), "jit");
}

/// axon_secondorder.out, printed by tests/data/neuron/axon_secondorder.py: v and ina at t = 20 with
/// secondorder = 2 (ina includes NEURON's second_order_cur correction).
const AXON_SECONDORDER: [(f64, f64, f64); 5] = [
    (0.0025, -64.5814842969, -1.4142780446e-03),
    (0.25, -64.8668103626, -1.2638770763e-03),
    (0.5, -65.4442759216, -1.0239442970e-03),
    (0.75, -66.2697440113, -7.5232862836e-04),
    (0.9975, -66.9321483962, -5.7989351616e-04),
];

fn axon_secondorder(options: SimOptions, label: &str) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/golden/hh_axon/model.toml");
    let mut m = sinew::sim::model::load(&file).unwrap();
    m.simulation.secondorder = 2;
    m.records.clear();
    for (x, _, _) in AXON_SECONDORDER {
        for var in ["v", "ina"] {
            m.records.push(sinew::sim::model::RecordSpec {
                name: format!("{var}_{x}"),
                var: format!("axon({x}).{var}"),
            });
        }
    }
    let mut sim = Simulation::from_model(&file, &m, options).unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap();
    assert!((sim.t() - 20.0).abs() < 1e-9);
    let tr = sim.traces();
    let last = tr.t.len() - 1;
    for (x, v, ina) in AXON_SECONDORDER {
        let got_v = tr.column(&format!("v_{x}")).unwrap()[last];
        let got_ina = tr.column(&format!("ina_{x}")).unwrap()[last];
        assert!(
            (got_v - v).abs() <= 1e-6,
            "{label} v({x}): got {got_v:.10}, NEURON {v:.10}"
        );
        assert!(
            (got_ina - ina).abs() <= 1e-9 * ina.abs(),
            "{label} ina({x}): got {got_ina:e}, NEURON {ina:e}"
        );
    }
}

#[test]
fn axon_secondorder_native_mechanisms() {
    axon_secondorder(
        SimOptions {
            library: sim_support::library(),
            ..SimOptions::default()
        },
        "native",
    );
}

#[test]
fn axon_secondorder_jit() {
    axon_secondorder(SimOptions::default(), "jit");
}

/// A cell without membrane current (sections that only host abstract units, like the closed loop's)
/// skips its matrix while every node has the same v, and must not skip it once one node differs:
/// a disturbed v spreads to its neighbours at the next step.
#[test]
fn a_cell_without_currents_rests_until_disturbed() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("model.toml");
    let text = "[simulation]\ntstop = 5\ndt = 0.025\nv_init = -65\n\n\
        [[section]]\nname = \"a\"\nL = 100\ndiam = 2\nnseg = 5\n\n\
        [[section]]\nname = \"b\"\nL = 50\ndiam = 1\nnseg = 3\nparent = \"a(1)\"\n";
    let m = sinew::sim::model::parse(&file, text).unwrap();
    let mut sim = Simulation::from_model(&file, &m, SimOptions::default()).unwrap();
    sim.finitialize().unwrap();
    let refs: Vec<_> = ["a(0.1)", "a(0.5)", "a(0.9)", "b(0.5)"]
        .iter()
        .map(|s| sim.resolve(&format!("{s}.v")).unwrap())
        .collect();
    for _ in 0..40 {
        sim.step().unwrap();
    }
    for &r in &refs {
        assert_eq!(sim.get(r).to_bits(), (-65.0f64).to_bits());
    }
    assert_eq!(
        sim.counters().resting_steps,
        40,
        "every step skipped the matrix"
    );
    sim.set(refs[1], -20.0);
    sim.step().unwrap();
    assert_eq!(
        sim.counters().resting_steps,
        40,
        "a disturbed cell is not at rest"
    );
    let after: Vec<f64> = refs.iter().map(|&r| sim.get(r)).collect();
    assert!(after[1] < -20.0, "the disturbed node relaxes: {after:?}");
    assert!(
        after[0] > -65.0 && after[2] > -65.0,
        "its neighbours follow: {after:?}"
    );
    for _ in 0..100 {
        sim.step().unwrap();
    }
    assert!(sim.get(refs[3]) > -65.0, "the child section follows too");
}
