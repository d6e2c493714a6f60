//! The simulator against NEURON 9.0.2 (docs/neuron-semantics.md §2.7): the golden models in
//! models/golden/, compared with every number NEURON printed, three ways: with the hand-written
//! mechanisms of `sim_support` (the solver on its own), and with sinew's mechanisms/*.mod compiled and
//! run by the interpreter and by the JIT. The NEURON drivers and their outputs are in
//! tests/data/neuron/.

mod sim_support;

use sinew::sim::model::{self, ModelFile};
use sinew::sim::{Backend, SimOptions, Simulation};
use std::path::{Path, PathBuf};

const TOL: f64 = 1e-6;

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/golden")
        .join(name)
        .join("model.toml")
}

/// Where the mechanisms come from.
#[derive(Clone, Copy, Debug)]
enum Mechs {
    Native,
    Interp,
    Jit,
}

fn build(mechs: Mechs, file: &Path, edit: impl FnOnce(&mut ModelFile)) -> Simulation {
    let mut m = model::load(file).unwrap();
    edit(&mut m);
    let options = match mechs {
        Mechs::Native => SimOptions {
            library: sim_support::library(),
            ..SimOptions::default()
        },
        Mechs::Interp => SimOptions {
            backend: Backend::Interp,
            ..SimOptions::default()
        },
        Mechs::Jit => SimOptions::default(),
    };
    Simulation::from_model(file, &m, options).unwrap_or_else(|e| panic!("{e}"))
}

/// Index of the sample at t (the traces are sampled every step).
fn at(traces: &sinew::out::Traces, t: f64) -> usize {
    traces
        .t
        .iter()
        .position(|&x| (x - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no sample at t = {t}"))
}

/// Upward crossings of `thr`, linearly interpolated, as the NEURON drivers compute them.
fn crossings(t: &[f64], v: &[f64], thr: f64) -> Vec<f64> {
    (1..v.len())
        .filter(|&i| v[i - 1] < thr && thr <= v[i])
        .map(|i| t[i - 1] + (thr - v[i - 1]) * (t[i] - t[i - 1]) / (v[i] - v[i - 1]))
        .collect()
}

fn assert_close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got:.10}, NEURON {want:.10} (|Δ| = {:e})",
        (got - want).abs()
    );
}

/// hh_soma.out, printed by tests/data/neuron/hh_soma.py: (t, v, m) for usetable/secondorder variants,
/// the spikes (0 mV up-crossings) and vmax.
struct HhCase {
    usetable: f64,
    secondorder: u32,
    rows: [(f64, f64, f64); 8],
    spikes: [f64; 3],
    vmax: (f64, f64),
}

const HH_SOMA: [HhCase; 3] = [
    HhCase {
        usetable: 1.0,
        secondorder: 0,
        rows: [
            (0.0, -65.0000000000, 0.0529324853),
            (0.025, -64.9992545291, 0.0529329769),
            (1.0, -64.9755479341, 0.0530612606),
            (2.0, 2.6771685427, 0.5531102480),
            (5.0, -72.7511983284, 0.0509256077),
            (10.0, -58.6121766368, 0.0985537508),
            (20.0, -58.3015704161, 0.1019877442),
            (30.0, -58.2129314262, 0.1029541397),
        ],
        spikes: [1.9905, 12.6694, 22.7182],
        vmax: (41.612570, 2.250),
    },
    HhCase {
        usetable: 0.0,
        secondorder: 0,
        rows: [
            (0.0, -65.0000000000, 0.0529324853),
            (0.025, -64.9992545291, 0.0529329515),
            (1.0, -64.9757129767, 0.0530540689),
            (2.0, 2.5873184506, 0.5525141288),
            (5.0, -72.7513911524, 0.0509088938),
            (10.0, -58.6162666180, 0.0984407415),
            (20.0, -58.3209511170, 0.1017042116),
            (30.0, -58.2488364485, 0.1024956957),
        ],
        spikes: [1.9908, 12.6748, 22.7288],
        vmax: (41.610700, 2.250),
    },
    HhCase {
        usetable: 1.0,
        secondorder: 2,
        rows: [
            (0.0, -65.0000000000, 0.0529324853),
            (0.025, -64.9992482712, 0.0529329811),
            (1.0, -64.9753817179, 0.0530621633),
            (2.0, 6.6265695028, 0.5721130474),
            (5.0, -72.8428467674, 0.0442477590),
            (10.0, -58.4511562332, 0.1002070841),
            (20.0, -57.9457688177, 0.1057492447),
            (30.0, -57.6564449832, 0.1089324777),
        ],
        spikes: [1.9787, 12.5921, 22.5804],
        vmax: (42.101914, 2.200),
    },
];

fn run_hh_soma(mechs: Mechs, case: &HhCase) {
    let label = format!(
        "{mechs:?} usetable={} secondorder={}",
        case.usetable, case.secondorder
    );
    let mut sim = build(mechs, &golden("hh_soma"), |m| {
        m.globals.insert(
            "usetable_hh".into(),
            model::NumberOrList::Number(case.usetable),
        );
        m.simulation.secondorder = case.secondorder;
    });
    sim.run().unwrap();
    let tr = sim.traces();
    assert_eq!(tr.t.len(), 1201, "{label}: samples at 0, 0.025, …, 30");
    let (v, m) = (tr.column("v").unwrap(), tr.column("m").unwrap());
    for &(t, want_v, want_m) in &case.rows {
        let i = at(&tr, t);
        assert_close(&format!("{label} v({t})"), v[i], want_v, TOL);
        assert_close(&format!("{label} m({t})"), m[i], want_m, 1e-10);
    }
    let spikes = crossings(&tr.t, v, 0.0);
    assert_eq!(spikes.len(), 3, "{label}: spikes {spikes:?}");
    for (got, want) in spikes.iter().zip(case.spikes) {
        assert_close(&format!("{label} spike"), *got, want, 5e-5);
    }
    let (imax, vmax) = v
        .iter()
        .enumerate()
        .fold((0, f64::MIN), |b, (i, &x)| if x > b.1 { (i, x) } else { b });
    assert_close(&format!("{label} vmax"), vmax, case.vmax.0, 1e-6);
    assert_close(&format!("{label} t(vmax)"), tr.t[imax], case.vmax.1, 1e-9);
    // The simulator's own threshold detector sees the same three spikes, at the step after each
    // interpolated crossing.
    let detected = &sim.spike_records()[0].times;
    assert_eq!(detected.len(), 3, "{label}: detector {detected:?}");
    for (d, s) in detected.iter().zip(&spikes) {
        assert!(
            *d >= *s && *d - *s < 0.025 + 1e-9,
            "{label}: detected {d} for crossing {s}"
        );
    }
}

fn hh_axon_conduction(mechs: Mechs) {
    let mut sim = build(mechs, &golden("hh_axon"), |_| {});
    sim.run().unwrap();
    let tr = sim.traces();
    // axon_and_synapse.out (first 0 mV up-crossings) and axon_v20.out (v at t = 20), printed by
    // tests/data/neuron/axon_and_synapse.py and axon_v20.py.
    let expected = [
        ("v_0.0025", 1.3176, -64.5898166875),
        ("v_0.25", 2.8365, -64.8846615803),
        ("v_0.5", 4.3322, -65.4809367572),
        ("v_0.75", 5.8279, -66.3294641477),
        ("v_0.9975", 7.1281, -67.0072719546),
    ];
    let end = at(&tr, 20.0);
    assert_eq!(end, tr.t.len() - 1);
    let mut first = Vec::new();
    for (name, t_cross, v20) in expected {
        let v = tr.column(name).unwrap();
        let xs = crossings(&tr.t, v, 0.0);
        assert!(!xs.is_empty(), "{name}: no spike");
        assert_close(&format!("{name} first crossing"), xs[0], t_cross, 5e-5);
        assert_close(&format!("{name} v(20)"), v[end], v20, TOL);
        first.push(xs[0]);
    }
    // velocity between x=0.25 and 0.75: 0.3343 m/s
    let velocity = 1000e-6 / ((first[3] - first[1]) * 1e-3);
    assert_close("velocity", velocity, 0.3343, 5e-5);
}

fn pas_expsyn_netstim(mechs: Mechs) {
    let mut sim = build(mechs, &golden("pas_expsyn"), |_| {});
    sim.run().unwrap();
    let tr = sim.traces();
    let (v, g) = (tr.column("v").unwrap(), tr.column("g").unwrap());
    // axon_and_synapse.out, printed by tests/data/neuron/axon_and_synapse.py: t, v, g.
    let rows = [
        (5.000, -65.0000000000, 0.0000000000e+00),
        (6.000, -65.0000000000, 0.0000000000e+00),
        (6.025, -64.4880997582, 9.8757780049e-04),
        (6.050, -63.9877573351, 9.7530991203e-04),
        (7.000, -51.2976639857, 6.0653065971e-04),
        (8.000, -45.6312494869, 3.6787944117e-04),
        (16.000, -50.6399825069, 6.7379469991e-06),
        (16.025, -50.2740337363, 9.9423204737e-04),
        (20.000, -37.6609626675, 1.3624716520e-04),
        (26.025, -47.4360785007, 9.9427688333e-04),
        (40.000, -52.9276763857, 9.1806757729e-07),
    ];
    for (t, want_v, want_g) in rows {
        let i = at(&tr, t);
        assert_close(&format!("v({t})"), v[i], want_v, TOL);
        assert_close(&format!("g({t})"), g[i], want_g, 1e-14);
    }
    let (imax, vmax) = v
        .iter()
        .enumerate()
        .fold((0, f64::MIN), |b, (i, &x)| if x > b.1 { (i, x) } else { b });
    assert_close("vmax", vmax, -35.6533342826, TOL);
    assert_close("t(vmax)", tr.t[imax], 28.725, 1e-9);
    assert_eq!(
        sim.spike_records()[0].times,
        vec![5.0, 15.0, 25.0],
        "NetStim spikes"
    );
}

macro_rules! golden_tests {
    ($module:ident, $mechs:expr) => {
        mod $module {
            use super::*;

            #[test]
            fn hh_soma_usetable_1() {
                run_hh_soma($mechs, &HH_SOMA[0]);
            }

            #[test]
            fn hh_soma_usetable_0() {
                run_hh_soma($mechs, &HH_SOMA[1]);
            }

            #[test]
            fn hh_soma_secondorder_2() {
                run_hh_soma($mechs, &HH_SOMA[2]);
            }

            #[test]
            fn hh_axon() {
                hh_axon_conduction($mechs);
            }

            #[test]
            fn pas_expsyn() {
                pas_expsyn_netstim($mechs);
            }
        }
    };
}

golden_tests!(native, Mechs::Native);
golden_tests!(interp, Mechs::Interp);
golden_tests!(jit, Mechs::Jit);
