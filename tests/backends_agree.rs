//! Every validation model gives the same run on the JIT and on the interpreter: traces to
//! round-off (the JIT's f64x2 loops use an exp of their own) and the same spikes, and so the same
//! random draws and events. The comparison with NEURON is tests/neuron_diff.rs; this one needs no
//! NEURON, and it catches a back end that passes a runtime call's arguments wrongly.

use sinew::sim::{Backend, SimOptions, Simulation};
use std::path::Path;

/// The traces (t first) and the spikes (source, t) of a run of `model` on `backend`.
fn run(model: &Path, backend: Backend) -> (Vec<Vec<f64>>, Vec<(String, f64)>) {
    let options = SimOptions {
        backend,
        ..SimOptions::default()
    };
    let mut sim = Simulation::from_model_file_with(model, options)
        .unwrap_or_else(|e| panic!("{}: {e}", model.display()));
    sim.run()
        .unwrap_or_else(|e| panic!("{}: {e}", model.display()));
    let traces = sim.traces();
    let mut columns = vec![traces.t];
    columns.extend(traces.columns);
    let spikes = sim.spikes().into_iter().map(|s| (s.source, s.t)).collect();
    (columns, spikes)
}

fn close(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn every_validation_model_runs_alike_on_both_back_ends() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/validation");
    let mut models: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path().join("model.toml")))
        .filter(|p| p.is_file())
        .collect();
    models.sort();
    assert!(models.len() >= 20, "found only {} models", models.len());
    for model in &models {
        let name = model
            .parent()
            .unwrap()
            .file_name()
            .unwrap()
            .to_string_lossy();
        let (jit_traces, jit_spikes) = run(model, Backend::Jit);
        let (interp_traces, interp_spikes) = run(model, Backend::Interp);
        assert_eq!(jit_traces.len(), interp_traces.len(), "{name}: columns");
        for (c, (a, b)) in jit_traces.iter().zip(&interp_traces).enumerate() {
            assert_eq!(a.len(), b.len(), "{name}: column {c} length");
            if let Some(i) = (0..a.len()).find(|&i| !close(a[i], b[i])) {
                panic!(
                    "{name}: column {c} differs at sample {i}: {} vs {}",
                    a[i], b[i]
                );
            }
        }
        assert_eq!(jit_spikes.len(), interp_spikes.len(), "{name}: spike count");
        for ((sa, ta), (sb, tb)) in jit_spikes.iter().zip(&interp_spikes) {
            assert!(
                sa == sb && close(*ta, *tb),
                "{name}: spike {sa} {ta} vs {sb} {tb}"
            );
        }
    }
}
