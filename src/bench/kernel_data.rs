//! Running one mechanism's kernels outside the simulator, on the JIT's instance storage
//! (`crate::jit::harness::Instances`: the kernel ABI's layout, each instance on a node of its own),
//! set up the way a benchmark wants it: membrane potentials spread over the range a neuron visits and
//! NEURON's default ion concentrations and reversal potentials.

use crate::jit::harness::Instances;
use crate::mech::ir::{ION_FIELDS, IonField, KernelKind, Mechanism};
use crate::mech::{Executable, Runtime};
use std::path::Path;

/// Reads, parses, checks and lowers a .mod file (the simulator's front end); errors are rendered
/// diagnostics.
pub fn load_mechanism(path: &Path) -> Result<Mechanism, String> {
    crate::mech::compile::load_mechanism(path, &[])
        .map(|l| l.mechanism)
        .map_err(|f| {
            format!(
                "{} does not compile:\n{}",
                path.display(),
                crate::nmodl::diag::render(&f.sources, &f.diagnostics, false)
            )
        })
}

/// Kernels that run outside a simulation call nothing back; if one does, it gets harmless answers
/// (and, unlike the harness's recorder, nothing grows while a benchmark loops).
pub struct NoRuntime;

impl Runtime for NoRuntime {
    fn net_send(&mut self, _: u64, _: f64, _: f64) {}
    fn net_event(&mut self, _: u64, _: f64) {}
    fn net_move(&mut self, _: u64, _: f64) {}
    fn uniform(&mut self, _: u64) -> f64 {
        0.5
    }
    fn normal(&mut self, _: u64, mean: f64, _: f64) -> f64 {
        mean
    }
    fn exponential(&mut self, _: u64, mean: f64) -> f64 {
        mean
    }
    fn poisson(&mut self, _: u64, mean: f64) -> f64 {
        mean
    }
    fn set_seed(&mut self, _: u64, _: f64) {}
    fn at_time(&mut self, _: u64, _: f64) -> f64 {
        0.0
    }
    fn fail(&mut self, _: u64, _: u32, _: f64) {}
}

/// NEURON's default reversal potential and concentrations of an ion: (e, ci, co).
fn ion_defaults(ion: &str) -> (f64, f64, f64) {
    match ion {
        "na" => (50.0, 10.0, 140.0),
        "k" => (-77.0, 54.4, 2.5),
        "ca" => (132.457, 5e-5, 2.0),
        _ => (0.0, 1.0, 1.0),
    }
}

/// `count` instances with the mechanism's defaults, potentials spread over -80 … +40 mV so kernels
/// take their usual branches, ions at NEURON's defaults, t = 0.
pub fn instances(mech: &Mechanism, count: usize) -> Instances {
    let mut inst = Instances::new(mech, count);
    for (i, v) in inst.node_v.iter_mut().enumerate() {
        *v = -80.0 + 120.0 * (i as f64 + 0.5) / count.max(1) as f64;
    }
    for (slot, ion) in mech.ions.iter().enumerate() {
        let (e, ci, co) = ion_defaults(&ion.ion);
        for (field, value) in [(IonField::E, e), (IonField::Ci, ci), (IonField::Co, co)] {
            inst.ion_fields[slot * ION_FIELDS + field as usize].fill(value);
        }
    }
    inst.t = 0.0;
    inst
}

/// Sets a global by name (e.g. `usetable_hh`); false when the mechanism has none of that name.
pub fn set_global(inst: &mut Instances, mech: &Mechanism, name: &str, value: f64) -> bool {
    match mech.global(name) {
        Some(g) => {
            inst.globals[g as usize] = value;
            true
        }
        None => false,
    }
}

/// Zeroes what `current` accumulates into (node rhs/d, ion currents and conductances), as the
/// simulator does before every current evaluation.
pub fn clear_accumulators(inst: &mut Instances) {
    inst.node_rhs.fill(0.0);
    inst.node_d.fill(0.0);
    for (k, field) in inst.ion_fields.iter_mut().enumerate() {
        let f = k % ION_FIELDS;
        if f == IonField::I as usize || f == IonField::Didv as usize {
            field.fill(0.0);
        }
    }
}

/// Runs one looping kernel over every instance.
pub fn run(inst: &mut Instances, exe: &dyn Executable, kind: KernelKind) {
    inst.run(exe, kind, 0, &mut NoRuntime);
}
