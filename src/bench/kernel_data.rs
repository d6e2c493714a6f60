//! Instance data for running one mechanism's kernels outside the simulator: `count` instances, each
//! on a node of its own, every ion slot with its own per-instance arrays, POINTERs aimed at a spare
//! array. The layout is the kernel ABI's (`crate::mech::KernelData`), so the JIT, the interpreter and
//! the hand-written Rust of [`super::hh_rust`] all read the same memory.

use crate::mech::ir::{ION_FIELDS, IonField, KernelKind, Mechanism};
use crate::mech::runtime::RuntimeRef;
use crate::mech::{Executable, KernelData, Runtime};
use crate::nmodl::source::SourceMap;
use std::path::Path;

/// Reads, parses and lowers a .mod file to the kernel IR; errors are rendered diagnostics.
pub fn load_mechanism(path: &Path) -> Result<Mechanism, String> {
    let mut sources = SourceMap::new();
    let file = sources.load(path)?;
    let module = crate::nmodl::parse::parse(&mut sources, file, &Default::default())
        .map_err(|d| crate::nmodl::diag::render(&sources, &d, false))?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("mechanism");
    let (mech, _warnings) = crate::mech::lower::lower(&module, stem, &Default::default())
        .map_err(|d| crate::nmodl::diag::render(&sources, &d, false))?;
    Ok(mech)
}

/// Kernels that run outside a simulation call nothing back; if one does, it gets harmless answers.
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

/// Storage of `count` instances of one mechanism.
pub struct Instances {
    pub count: usize,
    pub columns: Vec<Vec<f64>>,
    pub globals: Vec<f64>,
    pub node_index: Vec<u32>,
    pub v: Vec<f64>,
    pub rhs: Vec<f64>,
    pub d: Vec<f64>,
    pub area: Vec<f64>,
    pub diam: Vec<f64>,
    /// Per ion slot: the instance → entry map (the identity) and the five field arrays.
    pub ion_index: Vec<Vec<u32>>,
    pub ion_fields: Vec<Vec<f64>>,
    pointer_targets: Vec<f64>,
    pointers: Vec<Vec<*mut f64>>,
    net_args: Vec<f64>,
    pub dt: f64,
    pub celsius: f64,
    pub t: f64,
}

impl Instances {
    /// `count` instances with the mechanism's defaults; membrane potentials spread over -80 … +40 mV so
    /// that kernels take their usual branches.
    pub fn new(mech: &Mechanism, count: usize) -> Instances {
        let columns = mech
            .columns
            .iter()
            .map(|c| vec![c.default; count])
            .collect();
        let globals = mech.globals.iter().map(|g| g.value).collect();
        let v = (0..count)
            .map(|i| -80.0 + 120.0 * (i as f64 + 0.5) / count.max(1) as f64)
            .collect();
        let mut ion_fields = Vec::new();
        for ion in &mech.ions {
            let (e, ci, co) = ion_defaults(&ion.ion);
            for f in 0..ION_FIELDS {
                let value = match f {
                    x if x == IonField::E as usize => e,
                    x if x == IonField::Ci as usize => ci,
                    x if x == IonField::Co as usize => co,
                    _ => 0.0,
                };
                ion_fields.push(vec![value; count]);
            }
        }
        let pointer_targets = vec![0.0; count.max(1)];
        let mut inst = Instances {
            count,
            columns,
            globals,
            node_index: (0..count as u32).collect(),
            v,
            rhs: vec![0.0; count],
            d: vec![0.0; count],
            area: vec![100.0; count],
            diam: vec![1.0; count],
            ion_index: mech
                .ions
                .iter()
                .map(|_| (0..count as u32).collect())
                .collect(),
            ion_fields,
            pointer_targets,
            pointers: Vec::new(),
            net_args: vec![0.0; mech.net_receive_args.max(1) as usize],
            dt: 0.025,
            celsius: 6.3,
            t: 0.0,
        };
        let base = inst.pointer_targets.as_mut_ptr();
        // SAFETY: `i < count ≤ pointer_targets.len()`; the array is never resized.
        inst.pointers = mech
            .pointers
            .iter()
            .map(|_| (0..count).map(|i| unsafe { base.add(i) }).collect())
            .collect();
        inst
    }

    /// Sets a global by name (e.g. `usetable_hh`); false when the mechanism has none of that name.
    pub fn set_global(&mut self, mech: &Mechanism, name: &str, value: f64) -> bool {
        match mech.global(name) {
            Some(g) => {
                self.globals[g as usize] = value;
                true
            }
            None => false,
        }
    }

    /// Zeroes what `current` accumulates into (node rhs/d, ion currents and conductances), as the
    /// simulator does before every current evaluation.
    pub fn clear_accumulators(&mut self) {
        self.rhs.fill(0.0);
        self.d.fill(0.0);
        for (k, field) in self.ion_fields.iter_mut().enumerate() {
            let f = k % ION_FIELDS;
            if f == IonField::I as usize || f == IonField::Didv as usize {
                field.fill(0.0);
            }
        }
    }

    /// Runs one kernel over every instance.
    pub fn run(&mut self, exe: &dyn Executable, kind: KernelKind) {
        let mut column_ptrs: Vec<*mut f64> =
            self.columns.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let ion_index_ptrs: Vec<*const u32> = self.ion_index.iter().map(|x| x.as_ptr()).collect();
        let mut ion_field_ptrs: Vec<*mut f64> =
            self.ion_fields.iter_mut().map(|x| x.as_mut_ptr()).collect();
        let pointer_ptrs: Vec<*const *mut f64> = self.pointers.iter().map(|x| x.as_ptr()).collect();
        let mut runtime = NoRuntime;
        let mut rref = RuntimeRef {
            runtime: &mut runtime,
        };
        let mut data = KernelData {
            count: self.count as u64,
            instance: 0,
            columns: column_ptrs.as_mut_ptr() as *const *mut f64,
            globals: self.globals.as_mut_ptr(),
            node_index: self.node_index.as_ptr(),
            node_v: self.v.as_mut_ptr(),
            node_rhs: self.rhs.as_mut_ptr(),
            node_d: self.d.as_mut_ptr(),
            node_area: self.area.as_ptr(),
            node_diam: self.diam.as_ptr(),
            ion_index: ion_index_ptrs.as_ptr(),
            ion_fields: ion_field_ptrs.as_mut_ptr() as *const *mut f64,
            pointers: pointer_ptrs.as_ptr(),
            net_args: self.net_args.as_mut_ptr(),
            t: self.t,
            dt: self.dt,
            celsius: self.celsius,
            flag: 0.0,
            runtime: &mut rref as *mut RuntimeRef as *mut std::ffi::c_void,
        };
        // SAFETY: every array above has `count` entries (columns, node and ion arrays, pointers) or
        // the mechanism's sizes (globals, net_args), and lives until after the call.
        unsafe { exe.run(kind, &mut data) };
    }
}
