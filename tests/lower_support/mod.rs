//! A one-compartment stepping loop for lowering tests: Init, then the State kernel `steps` times, run
//! by the reference interpreter on one instance (no ions, no pointers). Shared by tests/lower_*.rs.
#![allow(dead_code)]

use sinew::mech::compile::compile_str;
use sinew::mech::interp::Interpreted;
use sinew::mech::ir::{KernelKind, Mechanism};
use sinew::mech::random123::{Random123, RandomOp};
use sinew::mech::runtime::{Executable, KernelData, Runtime, RuntimeRef};

/// Records failures; random numbers are a fixed sequence so tests are deterministic. RANDOM
/// variables draw from real Random123 streams, variable k with NEURON's default ids (1, 0, k + 1).
pub struct Recorder {
    pub failures: Vec<u32>,
    pub randoms: Vec<Random123>,
}

impl Runtime for Recorder {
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
    fn fail(&mut self, _: u64, code: u32, _: f64) {
        self.failures.push(code)
    }
    fn random(&mut self, _: u64, op: RandomOp, var: u32, args: [f64; 3]) -> f64 {
        while self.randoms.len() <= var as usize {
            let id3 = self.randoms.len() as u32 + 1;
            self.randoms.push(Random123::new([1, 0, id3], 0));
        }
        self.randoms[var as usize].apply(op, args)
    }
}

pub fn compile(src: &str) -> Mechanism {
    compile_str("t.mod", src)
        .unwrap_or_else(|f| {
            panic!(
                "{}",
                sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false)
            )
        })
        .mechanism
}

/// One instance of a mechanism with its storage.
pub struct Cell {
    pub mech: Mechanism,
    exe: Interpreted,
    pub columns: Vec<Vec<f64>>,
    pub globals: Vec<f64>,
    pub v: f64,
    pub rhs: f64,
    pub d: f64,
    pub t: f64,
    pub dt: f64,
    /// NET_RECEIVE arguments (`KernelData::net_args`) and the event flag.
    pub net_args: Vec<f64>,
    pub flag: f64,
    pub rt: Recorder,
}

impl Cell {
    pub fn new(src: &str, dt: f64) -> Cell {
        Cell::from_mechanism(compile(src), dt)
    }

    pub fn from_mechanism(mech: Mechanism, dt: f64) -> Cell {
        let columns = mech.columns.iter().map(|c| vec![c.default]).collect();
        let globals = mech.globals.iter().map(|g| g.value).collect();
        Cell {
            exe: Interpreted::new(mech.clone()),
            mech,
            columns,
            globals,
            v: -65.0,
            rhs: 0.0,
            d: 0.0,
            t: 0.0,
            dt,
            net_args: vec![0.0; 8],
            flag: 0.0,
            rt: Recorder {
                failures: vec![],
                randoms: vec![],
            },
        }
    }

    pub fn run(&mut self, kind: KernelKind) {
        let (area, diam) = (100.0, 1.0);
        let node_index = [0u32];
        let mut ptrs: Vec<*mut f64> = self.columns.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let mut rref = RuntimeRef {
            runtime: &mut self.rt,
        };
        let mut data = KernelData {
            count: 1,
            instance: 0,
            columns: ptrs.as_mut_ptr() as *const *mut f64,
            globals: self.globals.as_mut_ptr(),
            node_index: node_index.as_ptr(),
            node_v: &mut self.v,
            node_rhs: &mut self.rhs,
            node_d: &mut self.d,
            node_area: &area,
            node_diam: &diam,
            ion_index: std::ptr::null(),
            ion_fields: std::ptr::null(),
            pointers: std::ptr::null(),
            net_args: self.net_args.as_mut_ptr(),
            t: self.t,
            dt: self.dt,
            celsius: 6.3,
            flag: self.flag,
            runtime: &mut rref as *mut RuntimeRef as *mut std::ffi::c_void,
        };
        // SAFETY: one instance, storage sized from the mechanism's own layout; no ions or pointers.
        unsafe { self.exe.run(kind, &mut data) };
    }

    /// Init, then `steps` State kernels (t advanced first, as NEURON does).
    pub fn simulate(&mut self, steps: usize) {
        self.run(KernelKind::Init);
        for _ in 0..steps {
            self.t += self.dt;
            self.run(KernelKind::State);
        }
        assert!(
            self.rt.failures.is_empty(),
            "failures {:?}",
            self.rt.failures
        );
    }

    pub fn global(&mut self, name: &str) -> &mut f64 {
        let id = self
            .mech
            .global(name)
            .unwrap_or_else(|| panic!("no global {name}"));
        &mut self.globals[id as usize]
    }

    pub fn col(&self, name: &str) -> f64 {
        let id = self
            .mech
            .column(name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.columns[id as usize][0]
    }
}
