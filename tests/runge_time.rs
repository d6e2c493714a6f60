//! METHOD runge moves t as NEURON 9.0.2's `runge` moves the thread's t (nrn_threads->_t): by h/2
//! before the second stage, by h/2 again before the fourth, and back by h at the end, once per
//! instance per step, so t may come back rounded away from where it was, and the rounding stays in
//! the simulation's t. Checked here without NEURON: kernel by kernel (the interpreter and the JIT
//! agree bit for bit, t included, and t after a State kernel is that arithmetic once per instance),
//! and over whole runs of models/validation/runge_time and runge_time_secondorder (the end t is the
//! same arithmetic over every step, on both back ends). The comparison with NEURON itself is those
//! two models in tests/neuron_diff.rs.

use sinew::jit::harness::{Instances, Recorder, Rng};
use sinew::jit::{JitOptions, VectorMode, compile};
use sinew::mech::compile::load_mechanism;
use sinew::mech::interp::Interpreted;
use sinew::mech::ir::KernelKind;
use sinew::sim::{Backend, SimOptions, Simulation};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// What one runge call leaves of t: `((t + h/2) + h/2) - h`, as NEURON's runge computes it.
fn runge_moves(t: f64, h: f64) -> f64 {
    let mut t = t;
    t += h / 2.0;
    t += h / 2.0;
    t -= h;
    t
}

#[test]
fn state_kernel_moves_t_once_per_instance() {
    let path = repo().join("models/validation/runge_time/trunge.mod");
    let loaded = load_mechanism(&path, &[]).unwrap_or_else(|f| panic!("{:?}", f.diagnostics));
    let m = &loaded.mechanism;
    let interp = Interpreted::new(m.clone());
    let scalar = compile(m, &JitOptions::scalar()).unwrap_or_else(|e| panic!("{e}"));
    let auto = compile(
        m,
        &JitOptions {
            vector: VectorMode::Auto,
            emit_clif: false,
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        !auto.vectorised.contains(&KernelKind::State),
        "a State kernel that moves t cannot run two instances at once"
    );
    let mut rng = Rng::new(7);
    let count = 5;
    let mut a = Instances::random(m, count, &mut rng);
    a.dt = 0.025;
    a.t = 0.0;
    let mut b = a.clone();
    let mut c = a.clone();
    for (data, exe) in [
        (&mut a, &interp as &dyn sinew::mech::runtime::Executable),
        (&mut b, &scalar),
        (&mut c, &auto),
    ] {
        data.run(exe, KernelKind::Init, 0, &mut Recorder::default());
    }
    let mut t = 0.0;
    let mut moved = 0;
    for step in 0..400 {
        // the simulator's t for the State kernel: t_old + dt/2 + dt/2
        t += 0.5 * a.dt;
        t += 0.5 * a.dt;
        let before = t;
        for _ in 0..count {
            t = runge_moves(t, a.dt);
        }
        if t != before {
            moved += 1;
        }
        for (data, exe) in [
            (&mut a, &interp as &dyn sinew::mech::runtime::Executable),
            (&mut b, &scalar),
            (&mut c, &auto),
        ] {
            data.t = before;
            data.run(exe, KernelKind::State, 0, &mut Recorder::default());
            assert_eq!(
                data.t.to_bits(),
                t.to_bits(),
                "step {step}: t after the State kernel {:?}, NEURON's arithmetic {t:?}",
                data.t
            );
        }
        let va = a.values(m);
        for (other, label) in [(&b, "scalar JIT"), (&c, "JIT")] {
            for ((name, x), (_, y)) in va.iter().zip(other.values(m)) {
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "step {step}, {name}: interpreter {x:e}, {label} {y:e}"
                );
            }
        }
        // the block's last call (after runge) sees the t the instance's runge left
        let tseen = m
            .columns
            .iter()
            .position(|col| col.name == "tseen")
            .expect("trunge has tseen");
        assert_eq!(a.columns[tseen][count - 1].to_bits(), t.to_bits());
    }
    assert!(
        moved > 0,
        "the test should see t rounded away at least once"
    );
}

/// t at the end of a run of `steps` steps through `instances` runge calls each (h: the runge
/// mechanism's dt, halved under secondorder 2), with NEURON's t += dt/2 twice per step.
fn neuron_t(steps: usize, dt: f64, h: f64, instances: usize) -> f64 {
    let mut t = 0.0;
    for _ in 0..steps {
        t += 0.5 * dt;
        t += 0.5 * dt;
        for _ in 0..instances {
            t = runge_moves(t, h);
        }
    }
    t
}

fn end_t(model: &str, backend: Backend) -> (f64, usize, f64) {
    let file = repo().join(model).join("model.toml");
    let options = SimOptions {
        backend,
        ..SimOptions::default()
    };
    let mut sim = Simulation::from_model_file_with(Path::new(&file), options)
        .unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap_or_else(|e| panic!("{e}"));
    (sim.t(), sim.counters().steps as usize, sim.dt())
}

#[test]
fn runs_keep_runge_rounding_of_t() {
    for (model, halved) in [
        ("models/validation/runge_time", false),
        ("models/validation/runge_time_secondorder", true),
    ] {
        for backend in [Backend::Jit, Backend::Interp] {
            let (t, steps, dt) = end_t(model, backend);
            let h = if halved { 0.5 * dt } else { dt };
            let want = neuron_t(steps, dt, h, 3);
            assert_eq!(
                t.to_bits(),
                want.to_bits(),
                "{model} ({backend:?}): t = {t:?} after {steps} steps, NEURON's arithmetic {want:?}"
            );
            // and the drift is really there (the model is meant to show it)
            assert_ne!(t, neuron_t(steps, dt, h, 0), "{model}: no drift of t");
        }
    }
}
