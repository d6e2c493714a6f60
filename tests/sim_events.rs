//! Threshold detection and NetCon delivery between two cells against NEURON 9.0.2: spike times (as
//! NetCon.record reports them) and the traces. Expected values printed by
//! tests/data/neuron/two_cells.py (tests/data/neuron/two_cells.out).

mod sim_support;

use sinew::sim::{Backend, SimOptions, Simulation};
use std::path::Path;

const A_SPIKES: [f64; 2] = [2.0000000001, 12.6750000001];
const B_SPIKES: [f64; 2] = [4.3500000001, 15.1250000001];
/// t, va, vb, g.
const ROWS: [(f64, f64, f64, f64); 7] = [
    (2.0, 2.6771685427, -64.9589577216, 0.0),
    (4.0, -35.0132818831, -64.9470633909, 0.0),
    (4.025, -36.0982932382, -56.1583545479, 1.9834025853e-02),
    (5.0, -72.7511983284, 26.5692989300, 1.4330626211e-02),
    (8.0, -65.1876007318, -63.5820912389, 5.2719427623e-03),
    (15.0, -70.8405623585, -14.7110848093, 1.8457799406e-02),
    (25.0, -70.3975902981, -64.3846602269, 6.5846341322e-04),
];

fn check(options: SimOptions, label: &str) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/golden/two_cells/model.toml");
    let mut sim =
        Simulation::from_model_file_with(&file, options).unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap();
    let records = sim.spike_records();
    for (record, want) in records.iter().zip([&A_SPIKES[..], &B_SPIKES[..]]) {
        assert_eq!(
            record.times.len(),
            want.len(),
            "{label} {}: {:?}",
            record.name,
            record.times
        );
        for (got, want) in record.times.iter().zip(want) {
            assert!(
                (got - want).abs() < 5e-11,
                "{label} {} spike at {got}, NEURON {want}",
                record.name
            );
        }
    }
    let tr = sim.traces();
    for (t, va, vb, g) in ROWS {
        let i = tr.t.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
        for (name, want, tol) in [
            ("va", va, 1e-6),
            ("vb", vb, 1e-6),
            ("g", g, 1e-9 * g.abs() + 1e-15),
        ] {
            let got = tr.column(name).unwrap()[i];
            assert!(
                (got - want).abs() <= tol,
                "{label} {name}({t}): got {got:.10}, NEURON {want:.10}"
            );
        }
    }
}

#[test]
fn two_cells_native() {
    check(
        SimOptions {
            library: sim_support::library(),
            ..SimOptions::default()
        },
        "native",
    );
}

#[test]
fn two_cells_interp() {
    check(
        SimOptions {
            backend: Backend::Interp,
            ..SimOptions::default()
        },
        "interp",
    );
}

#[test]
fn two_cells_jit() {
    check(SimOptions::default(), "jit");
}

/// NEURON checks thresholds at the start of a step, on the voltage the previous step left: a
/// crossing in the last step of a run (`psolve(2.0)` for cell a, which crosses in the step ending
/// at t = 2) is not reported; the next step reports it, dated t + 1e-10 of the crossing step.
#[test]
fn a_crossing_in_the_last_step_is_reported_by_the_next() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/golden/two_cells/model.toml");
    let mut sim = Simulation::from_model_file(&file).unwrap_or_else(|e| panic!("{e}"));
    sim.finitialize().unwrap();
    sim.run_until(2.0).unwrap();
    assert!((sim.t() - 2.0).abs() < 1e-9, "t = {}", sim.t());
    assert_eq!(sim.spike_records()[0].times, Vec::<f64>::new());
    sim.step().unwrap();
    let times = &sim.spike_records()[0].times;
    assert_eq!(times.len(), 1, "{times:?}");
    assert!((times[0] - A_SPIKES[0]).abs() < 5e-11, "{times:?}");
}

/// A spike record only observes: one with a threshold of its own (10 mV) on the voltage a NetCon
/// watches at 0 mV counts its own crossings and leaves the NetCon's events, and so every trace, as
/// they are without it (in NEURON a NetCon.record would share the source's threshold; sinew's
/// records do not, so that adding a recording never changes a run).
#[test]
fn a_spike_record_threshold_does_not_move_a_netcons() {
    let dir = tempfile::tempdir().unwrap();
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/golden/two_cells/model.toml");
    let text = std::fs::read_to_string(&golden).unwrap();
    let run = |extra: &str| {
        let file = dir.path().join("model.toml");
        std::fs::write(&file, format!("{text}\n{extra}")).unwrap();
        let mut sim = Simulation::from_model_file(&file).unwrap_or_else(|e| panic!("{e}"));
        sim.run().unwrap();
        sim
    };
    let plain = run("");
    let observed = run("[[spikes]]\nname = \"a_10mV\"\nsource = \"a(0.5)\"\nthreshold = 10\n");
    let (p, o) = (plain.traces(), observed.traces());
    for name in ["va", "vb", "g"] {
        assert_eq!(p.column(name), o.column(name), "{name} changed");
    }
    let records = observed.spike_records();
    let a = &records[0].times;
    let a10 = &records.iter().find(|r| r.name == "a_10mV").unwrap().times;
    assert_eq!(a.len(), a10.len(), "{a:?} {a10:?}");
    for (t0, t10) in a.iter().zip(a10) {
        assert!(
            t10 > t0,
            "a 10 mV crossing comes after the 0 mV one: {t0} {t10}"
        );
    }
}
