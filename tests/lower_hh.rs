//! hh lowered and run by the reference interpreter on one compartment reproduces NEURON 9.0.2
//! (numbers from NEURON's hh_soma driver: L = diam = 10 µm, IClamp 0.1 nA from 1 ms, dt 0.025,
//! celsius 6.3), with and without TABLE.
use sinew::mech::compile::load_mechanism;
use sinew::mech::interp::Interpreted;
use sinew::mech::ir::{ION_FIELDS, IonField, KernelKind};
use sinew::mech::runtime::{Executable, KernelData, Runtime, RuntimeRef};
use std::path::Path;

struct NoEvents {
    failures: Vec<(u32, f64)>,
}

impl Runtime for NoEvents {
    fn net_send(&mut self, _: u64, _: f64, _: f64) {}
    fn net_event(&mut self, _: u64, _: f64) {}
    fn net_move(&mut self, _: u64, _: f64) {}
    fn uniform(&mut self, _: u64) -> f64 {
        0.5
    }
    fn normal(&mut self, _: u64, m: f64, _: f64) -> f64 {
        m
    }
    fn exponential(&mut self, _: u64, m: f64) -> f64 {
        m
    }
    fn poisson(&mut self, _: u64, m: f64) -> f64 {
        m
    }
    fn set_seed(&mut self, _: u64, _: f64) {}
    fn at_time(&mut self, _: u64, _: f64) -> f64 {
        0.0
    }
    fn fail(&mut self, _: u64, code: u32, value: f64) {
        self.failures.push((code, value));
    }
}

/// One hh compartment: all storage for one instance.
struct Cell {
    exe: Interpreted,
    columns: Vec<Vec<f64>>,
    globals: Vec<f64>,
    v: f64,
    rhs: f64,
    d: f64,
    area: f64,
    diam: f64,
    /// ion slot → [e, ci, co, i, didv]
    ions: Vec<[f64; ION_FIELDS]>,
    rt: NoEvents,
}

impl Cell {
    fn run(&mut self, kind: KernelKind, t: f64, dt: f64) {
        let mut col_ptrs: Vec<*mut f64> = self.columns.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let node_index = [0u32];
        let ion_index_arrays: Vec<[u32; 1]> = self.ions.iter().map(|_| [0u32]).collect();
        let ion_index: Vec<*const u32> = ion_index_arrays.iter().map(|a| a.as_ptr()).collect();
        let mut ion_fields: Vec<*mut f64> = vec![];
        for ion in self.ions.iter_mut() {
            for f in ion.iter_mut() {
                ion_fields.push(f as *mut f64);
            }
        }
        let mut rref = RuntimeRef {
            runtime: &mut self.rt,
        };
        let mut data = KernelData {
            count: 1,
            instance: 0,
            columns: col_ptrs.as_mut_ptr() as *const *mut f64,
            globals: self.globals.as_mut_ptr(),
            node_index: node_index.as_ptr(),
            node_v: &mut self.v,
            node_rhs: &mut self.rhs,
            node_d: &mut self.d,
            node_area: &self.area,
            node_diam: &self.diam,
            ion_index: ion_index.as_ptr(),
            ion_fields: ion_fields.as_ptr(),
            pointers: std::ptr::null(),
            net_args: std::ptr::null_mut(),
            t,
            dt,
            celsius: 6.3,
            flag: 0.0,
            runtime: &mut rref as *mut RuntimeRef as *mut std::ffi::c_void,
        };
        // SAFETY: every array above has one instance's worth of storage for this mechanism's layout.
        unsafe { self.exe.run(kind, &mut data) };
    }
}

fn hh_run(usetable: bool, times: &[f64]) -> Vec<f64> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("mechanisms/hh.mod");
    let loaded = load_mechanism(&path, &[]).unwrap_or_else(|f| panic!("{:?}", f.diagnostics));
    let mech = loaded.mechanism;
    let columns = mech.columns.iter().map(|c| vec![c.default]).collect();
    let mut globals: Vec<f64> = mech.globals.iter().map(|g| g.value).collect();
    if let Some(g) = mech.global("usetable_hh") {
        globals[g as usize] = if usetable { 1.0 } else { 0.0 };
    } else {
        assert!(!usetable, "hh.mod has no TABLE");
    }
    let mut ions = vec![];
    for ion in &mech.ions {
        let mut f = [0.0; ION_FIELDS];
        f[IonField::E as usize] = if ion.ion == "na" { 50.0 } else { -77.0 };
        ions.push(f);
    }
    let area = std::f64::consts::PI * 10.0 * 10.0;
    let mut cell = Cell {
        exe: Interpreted::new(mech),
        columns,
        globals,
        v: -65.0,
        rhs: 0.0,
        d: 0.0,
        area,
        diam: 10.0,
        ions,
        rt: NoEvents { failures: vec![] },
    };
    let dt = 0.025;
    cell.run(KernelKind::Init, 0.0, dt);
    let mut t = 0.0;
    let mut out = vec![];
    let steps = (times.last().unwrap() / dt).round() as usize;
    for step in 1..=steps {
        let tm = t + dt / 2.0;
        cell.rhs = 0.0;
        cell.d = 0.0;
        for ion in cell.ions.iter_mut() {
            ion[IonField::I as usize] = 0.0;
            ion[IonField::Didv as usize] = 0.0;
        }
        cell.run(KernelKind::Current, tm, dt);
        if (1.0..101.0).contains(&tm) {
            cell.rhs += 0.1 * 1e2 / area;
        }
        cell.d += 0.001 * 1.0 / dt;
        cell.v += cell.rhs / cell.d;
        t += dt;
        cell.run(KernelKind::State, t, dt);
        if times.iter().any(|&x| ((step as f64) * dt - x).abs() < 1e-9) {
            out.push(cell.v);
        }
    }
    assert!(
        cell.rt.failures.is_empty(),
        "kernel failures: {:?}",
        cell.rt.failures
    );
    out
}

const TIMES: [f64; 5] = [0.025, 1.0, 2.0, 5.0, 10.0];

#[test]
fn hh_with_table_matches_neuron() {
    let neuron = [
        -64.9992545291,
        -64.9755479341,
        2.6771685427,
        -72.7511983284,
        -58.6121766368,
    ];
    let v = hh_run(true, &TIMES);
    for ((t, a), b) in TIMES.iter().zip(&v).zip(neuron) {
        assert!((a - b).abs() < 1e-9, "t={t}: sinew {a:.10} NEURON {b:.10}");
    }
}

#[test]
fn hh_without_table_matches_neuron() {
    let neuron = [
        -64.9992545291,
        -64.9757129767,
        2.5873184506,
        -72.7513911524,
        -58.6162666180,
    ];
    let v = hh_run(false, &TIMES);
    for ((t, a), b) in TIMES.iter().zip(&v).zip(neuron) {
        assert!((a - b).abs() < 1e-9, "t={t}: sinew {a:.10} NEURON {b:.10}");
    }
}
