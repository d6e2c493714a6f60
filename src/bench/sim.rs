//! The simulator against NEURON 9.0.2 on the models of models/bench/: simulation time only on both
//! sides (sinew: `finitialize` and the step loop to tstop; NEURON: `finitialize` and
//! `ParallelContext.psolve` with `set_maxstep(10)`), repetitions interleaved. sinew's start-up (model
//! file read, .mod files parsed and compiled, cells built) is reported on a row of its own.

use super::neuron::NeuronTimer;
use super::timing::{interleave, time};
use super::{Options, Row, Target, seconds};
use crate::sim::Simulation;
use std::cell::RefCell;

/// One simulator benchmark.
struct SimBench {
    name: &'static str,
    /// Folder under the repository.
    model: &'static str,
    /// What the rows call it.
    label: &'static str,
    /// Model time (ms) of a full run and of a `--quick` run.
    tstop: f64,
    quick_tstop: f64,
    target: f64,
    reps: usize,
}

pub fn run_hh_single(opts: &Options) -> Result<Vec<Row>, String> {
    run(
        opts,
        &SimBench {
            name: "sim-hh-single",
            model: "models/bench/hh_single",
            label: "(a) 1 hh compartment",
            tstop: 10_000.0,
            quick_tstop: 200.0,
            target: 1.0,
            reps: 5,
        },
    )
}

pub fn run_network(opts: &Options) -> Result<Vec<Row>, String> {
    run(
        opts,
        &SimBench {
            name: "sim-network",
            model: "models/bench/network",
            label: "(b) 1000 hh cells + ExpSyn + 5000 NetCons",
            tstop: 1000.0,
            quick_tstop: 10.0,
            target: 2.0,
            reps: 3,
        },
    )
}

pub fn run_axon(opts: &Options) -> Result<Vec<Row>, String> {
    run(
        opts,
        &SimBench {
            name: "sim-axon",
            model: "models/bench/axon",
            label: "(c) hh axon, 2001 segments",
            tstop: 100.0,
            quick_tstop: 5.0,
            target: 2.0,
            reps: 5,
        },
    )
}

fn run(opts: &Options, b: &SimBench) -> Result<Vec<Row>, String> {
    let model = opts.path(b.model);
    let tstop = if opts.quick { b.quick_tstop } else { b.tstop };
    let reps = opts.reps(b.reps, 2);

    opts.note(format!("{}: building {} in sinew", b.name, model.display()));
    let (sim, startup) = time(|| Simulation::from_model_file(&model));
    let sim = sim.map_err(|e| e.to_string())?;
    let dt = sim.dt();
    let steps = (tstop / dt).round();
    let sim = RefCell::new(sim);
    opts.note(format!(
        "{}: starting NEURON ({} ms of model time, {reps} repetitions each)",
        b.name, tstop
    ));
    let mut neuron = NeuronTimer::start(opts, &model, Some(tstop))?;

    let sinew_spikes = RefCell::new(0usize);
    // the simulator's own count of time spent in kernels since finitialize, over the run's time
    let kernel_share = RefCell::new(f64::NAN);
    let neuron_spikes = RefCell::new(0u64);
    let paired = interleave(
        reps,
        usize::from(!opts.quick),
        || {
            let mut sim = sim.borrow_mut();
            let before = sim.time_in_kernels();
            let (result, s) = time(|| sim.finitialize().and_then(|_| sim.run_until(tstop)));
            result.map_err(|e| format!("{}: {e}", model.display()))?;
            *sinew_spikes.borrow_mut() = sim.spikes().len();
            *kernel_share.borrow_mut() = (sim.time_in_kernels() - before).as_secs_f64() / s;
            Ok(s)
        },
        || {
            let r = neuron.run()?;
            *neuron_spikes.borrow_mut() = r.spikes;
            Ok(r.seconds)
        },
    )?;
    let (s, n) = (paired.median_a(), paired.median_b());
    let (ss, ns) = (*sinew_spikes.borrow(), *neuron_spikes.borrow());
    let spike_note = if ss as u64 == ns {
        format!("{ss} spikes on both sides")
    } else {
        format!("spike counts differ: sinew {ss}, NEURON {ns}")
    };
    let per_step = |x: f64| seconds(x / steps);
    Ok(vec![
        Row::new(b.name, format!("{}, {} ms: simulation", b.label, tstop))
            .sinew(format!("{} ({}/step)", seconds(s), per_step(s)))
            .peer(format!("NEURON {} ({}/step)", seconds(n), per_step(n)))
            .ratio(n / s, "NEURON/sinew")
            .target(Target::AtLeast(b.target))
            .note(format!(
                "median of {reps} ({}); {spike_note}; sinew in mechanism kernels: {:.0} % (its own counters)",
                paired.spread(false),
                100.0 * *kernel_share.borrow()
            )),
        Row::new(b.name, format!("{}: start-up", b.label))
            .sinew(seconds(startup))
            .peer(format!("NEURON model build {}", seconds(neuron.build_seconds)))
            .note("sinew: model file + .mod parse/compile + cells; NEURON: Python model build, built-in mechanisms"),
    ])
}
