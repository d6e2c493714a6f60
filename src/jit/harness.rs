//! Instance storage for running kernels outside the simulator: the differential tests (JIT against
//! interpreter on random data) and the benchmarks use it. Everything is structure-of-arrays, laid out
//! as [`KernelData`] expects; [`Instances::data`] hands out the pointers for one kernel call.

use crate::mech::ir::{ION_FIELDS, KernelKind, Mechanism, VarClass};
use crate::mech::runtime::{Executable, KernelData, Runtime, RuntimeRef};

/// A small deterministic generator (xorshift64*), so failures reproduce.
#[derive(Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform on [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

/// One call a kernel made into the runtime, as recorded by [`Recorder`].
#[derive(Clone, Debug, PartialEq)]
pub struct Call {
    pub what: &'static str,
    pub instance: u64,
    pub args: Vec<f64>,
}

/// A runtime that records every call and answers random draws from a fixed sequence, so two back
/// ends making the same calls see the same numbers.
#[derive(Default)]
pub struct Recorder {
    pub calls: Vec<Call>,
}

impl Recorder {
    fn record(&mut self, what: &'static str, instance: u64, args: &[f64]) -> f64 {
        self.calls.push(Call {
            what,
            instance,
            args: args.to_vec(),
        });
        // A reproducible "random" answer in [0, 1) that depends on the call's position.
        let mut r = Rng::new(self.calls.len() as u64 + 17);
        r.uniform()
    }
}

impl Runtime for Recorder {
    fn net_send(&mut self, instance: u64, t_deliver: f64, flag: f64) {
        self.record("net_send", instance, &[t_deliver, flag]);
    }
    fn net_event(&mut self, instance: u64, t: f64) {
        self.record("net_event", instance, &[t]);
    }
    fn net_move(&mut self, instance: u64, t_deliver: f64) {
        self.record("net_move", instance, &[t_deliver]);
    }
    fn uniform(&mut self, instance: u64) -> f64 {
        self.record("uniform", instance, &[])
    }
    fn normal(&mut self, instance: u64, mean: f64, sd: f64) -> f64 {
        mean + sd * (self.record("normal", instance, &[mean, sd]) - 0.5)
    }
    fn exponential(&mut self, instance: u64, mean: f64) -> f64 {
        mean * self.record("exponential", instance, &[mean])
    }
    fn poisson(&mut self, instance: u64, mean: f64) -> f64 {
        (mean * self.record("poisson", instance, &[mean])).floor()
    }
    fn set_seed(&mut self, instance: u64, seed: f64) {
        self.record("set_seed", instance, &[seed]);
    }
    fn at_time(&mut self, instance: u64, t: f64) -> f64 {
        let r = self.record("at_time", instance, &[t]);
        if r < 0.5 { 1.0 } else { 0.0 }
    }
    fn fail(&mut self, instance: u64, code: u32, value: f64) {
        self.record("fail", instance, &[code as f64, value]);
    }
}

/// All storage one mechanism's kernels touch, for `count` instances on `count` nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Instances {
    pub count: usize,
    pub columns: Vec<Vec<f64>>,
    pub globals: Vec<f64>,
    pub node_index: Vec<u32>,
    pub node_v: Vec<f64>,
    pub node_rhs: Vec<f64>,
    pub node_d: Vec<f64>,
    pub node_area: Vec<f64>,
    pub node_diam: Vec<f64>,
    /// Per ion slot: the index of each instance into that ion's arrays.
    pub ion_index: Vec<Vec<u32>>,
    /// Per ion slot and field (`slot * ION_FIELDS + field`): one value per ion location.
    pub ion_fields: Vec<Vec<f64>>,
    /// What POINTER slots point into: `pointer_targets[slot][instance]`.
    pub pointer_targets: Vec<Vec<f64>>,
    pub net_args: Vec<f64>,
    pub t: f64,
    pub dt: f64,
    pub celsius: f64,
    pub flag: f64,
}

impl Instances {
    /// Default-initialised storage (column defaults, global values), every instance on its own node.
    pub fn new(m: &Mechanism, count: usize) -> Instances {
        Instances {
            count,
            columns: m.columns.iter().map(|c| vec![c.default; count]).collect(),
            globals: m.globals.iter().map(|g| g.value).collect(),
            node_index: (0..count as u32).collect(),
            node_v: vec![-65.0; count],
            node_rhs: vec![0.0; count],
            node_d: vec![0.0; count],
            node_area: vec![500.0; count],
            node_diam: vec![10.0; count],
            ion_index: m.ions.iter().map(|_| (0..count as u32).collect()).collect(),
            ion_fields: m
                .ions
                .iter()
                .flat_map(|_| [50.0, 1.0, 10.0, 0.0, 0.0])
                .map(|x| vec![x; count])
                .collect(),
            pointer_targets: m.pointers.iter().map(|_| vec![0.0; count]).collect(),
            net_args: vec![0.0; m.net_receive_args as usize],
            t: 1.0,
            dt: 0.025,
            celsius: 6.3,
            flag: 0.0,
        }
    }

    /// Random but plausible data: voltages −90…50 mV, states in [0, 1], parameters scaled around
    /// their defaults, positive concentrations. Some instances share a node (and an ion location), so
    /// accumulation into shared arrays is exercised.
    pub fn random(m: &Mechanism, count: usize, rng: &mut Rng) -> Instances {
        let mut s = Instances::new(m, count);
        for (col, c) in s.columns.iter_mut().zip(&m.columns) {
            for x in col.iter_mut() {
                *x = match c.class {
                    VarClass::State => rng.uniform(),
                    _ if c.default != 0.0 => c.default * rng.range(0.5, 1.5),
                    _ => rng.range(-1.0, 1.0),
                };
            }
        }
        let nodes = count.div_ceil(2).max(1);
        for (k, n) in s.node_index.iter_mut().enumerate() {
            // Neighbours share nodes: 0,0,1,1,2,… (but not in order, to catch lane mix-ups).
            *n = ((k / 2 * 7) % nodes) as u32;
        }
        for k in 0..count {
            s.node_v[k] = rng.range(-90.0, 50.0);
            s.node_rhs[k] = rng.range(-1.0, 1.0);
            s.node_d[k] = rng.range(0.0, 1.0);
            s.node_area[k] = rng.range(100.0, 1000.0);
            s.node_diam[k] = rng.range(1.0, 20.0);
        }
        for index in s.ion_index.iter_mut() {
            for (k, x) in index.iter_mut().enumerate() {
                *x = ((k / 2 * 3) % nodes) as u32;
            }
        }
        for (j, field) in s.ion_fields.iter_mut().enumerate() {
            let (lo, hi) = match j % ION_FIELDS {
                0 => (-100.0, 100.0),
                1 => (1e-5, 10.0),
                2 => (1.0, 150.0),
                _ => (-0.1, 0.1),
            };
            field.iter_mut().for_each(|x| *x = rng.range(lo, hi));
        }
        for p in s.pointer_targets.iter_mut() {
            p.iter_mut().for_each(|x| *x = rng.range(-1.0, 1.0));
        }
        s.net_args.iter_mut().for_each(|x| *x = rng.range(0.0, 1.0));
        s.t = rng.range(0.0, 100.0);
        s.flag = if rng.uniform() < 0.5 { 0.0 } else { 1.0 };
        s
    }

    /// Runs one kernel on this storage (for `NetReceive*`, on `instance`).
    pub fn run(
        &mut self,
        exe: &dyn Executable,
        kind: KernelKind,
        instance: usize,
        runtime: &mut dyn Runtime,
    ) {
        self.run_with_pointers(exe, kind, instance, runtime, None)
    }

    /// As [`Instances::run`], but every POINTER slot of instance k points to column `column` of
    /// instance k itself (not into `pointer_targets`): a kernel's own column writes then change what
    /// its POINTERs read, the aliasing an optimisation must survive.
    pub fn run_pointing_into_column(
        &mut self,
        exe: &dyn Executable,
        kind: KernelKind,
        instance: usize,
        runtime: &mut dyn Runtime,
        column: usize,
    ) {
        self.run_with_pointers(exe, kind, instance, runtime, Some(column))
    }

    fn run_with_pointers(
        &mut self,
        exe: &dyn Executable,
        kind: KernelKind,
        instance: usize,
        runtime: &mut dyn Runtime,
        into_column: Option<usize>,
    ) {
        let mut column_ptrs: Vec<*mut f64> =
            self.columns.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let ion_index: Vec<*const u32> = self.ion_index.iter().map(|a| a.as_ptr()).collect();
        let ion_fields: Vec<*mut f64> =
            self.ion_fields.iter_mut().map(|a| a.as_mut_ptr()).collect();
        let count = self.count;
        let pointer_addrs: Vec<Vec<*mut f64>> = match into_column {
            // SAFETY (both): k < count, the length of every column and pointer-target array
            Some(c) => (0..self.pointer_targets.len())
                .map(|_| {
                    (0..count)
                        .map(|k| unsafe { column_ptrs[c].add(k) })
                        .collect()
                })
                .collect(),
            None => self
                .pointer_targets
                .iter_mut()
                .map(|p| {
                    (0..p.len())
                        .map(|k| unsafe { p.as_mut_ptr().add(k) })
                        .collect()
                })
                .collect(),
        };
        let pointers: Vec<*const *mut f64> = pointer_addrs.iter().map(|a| a.as_ptr()).collect();
        let mut rref = RuntimeRef { runtime };
        let mut data = KernelData {
            count: self.count as u64,
            instance: instance as u64,
            columns: column_ptrs.as_mut_ptr() as *const *mut f64,
            globals: self.globals.as_mut_ptr(),
            node_index: self.node_index.as_ptr(),
            node_v: self.node_v.as_mut_ptr(),
            node_rhs: self.node_rhs.as_mut_ptr(),
            node_d: self.node_d.as_mut_ptr(),
            node_area: self.node_area.as_ptr(),
            node_diam: self.node_diam.as_ptr(),
            ion_index: ion_index.as_ptr(),
            ion_fields: ion_fields.as_ptr(),
            pointers: pointers.as_ptr(),
            net_args: self.net_args.as_mut_ptr(),
            t: self.t,
            dt: self.dt,
            celsius: self.celsius,
            flag: self.flag,
            runtime: &mut rref as *mut RuntimeRef as *mut std::ffi::c_void,
        };
        // SAFETY: every array above has the length the mechanism's layout and `count` require.
        unsafe { exe.run(kind, &mut data) };
        // A kernel may move t (METHOD runge): the next kernel starts from the t this one left.
        self.t = data.t;
    }

    /// Every f64 of the storage in a fixed order, with a label for messages.
    pub fn values(&self, m: &Mechanism) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        for (col, c) in self.columns.iter().zip(&m.columns) {
            out.extend(
                col.iter()
                    .enumerate()
                    .map(|(k, &x)| (format!("{}[{k}]", c.name), x)),
            );
        }
        out.extend(
            self.globals
                .iter()
                .zip(&m.globals)
                .map(|(&x, g)| (g.name.clone(), x)),
        );
        for (name, a) in [
            ("v", &self.node_v),
            ("rhs", &self.node_rhs),
            ("d", &self.node_d),
        ] {
            out.extend(
                a.iter()
                    .enumerate()
                    .map(|(k, &x)| (format!("node {name}[{k}]"), x)),
            );
        }
        for (j, a) in self.ion_fields.iter().enumerate() {
            let ion = &m.ions[j / ION_FIELDS].ion;
            out.extend(
                a.iter()
                    .enumerate()
                    .map(|(k, &x)| (format!("ion {ion} field {}[{k}]", j % ION_FIELDS), x)),
            );
        }
        for (j, a) in self.pointer_targets.iter().enumerate() {
            out.extend(
                a.iter()
                    .enumerate()
                    .map(|(k, &x)| (format!("pointer {j}[{k}]"), x)),
            );
        }
        out.extend(
            self.net_args
                .iter()
                .enumerate()
                .map(|(k, &x)| (format!("net arg {k}"), x)),
        );
        out.push(("t".to_string(), self.t));
        out
    }
}

/// Whether two results agree: bit for bit (NaN equals NaN), or within `rel` relative.
pub fn agree(a: f64, b: f64, rel: f64) -> bool {
    if a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) {
        return true;
    }
    rel > 0.0 && (a - b).abs() <= rel * a.abs().max(b.abs())
}
