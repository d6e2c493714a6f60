//! KINETIC (sparse): `~ A <-> B (kf, kb)` with CONSERVE is backward Euler, whose one-step solution of
//! this linear system is known in closed form; and derivimplicit of a linear ODE is the same step.
use sinew::mech::compile::compile_str;
use sinew::mech::interp::Interpreted;
use sinew::mech::ir::KernelKind;
use sinew::mech::runtime::{Executable, KernelData, Runtime, RuntimeRef};

struct Quiet(Vec<u32>);
impl Runtime for Quiet {
    fn net_send(&mut self, _: u64, _: f64, _: f64) {}
    fn net_event(&mut self, _: u64, _: f64) {}
    fn net_move(&mut self, _: u64, _: f64) {}
    fn uniform(&mut self, _: u64) -> f64 {
        0.0
    }
    fn normal(&mut self, _: u64, _: f64, _: f64) -> f64 {
        0.0
    }
    fn exponential(&mut self, _: u64, _: f64) -> f64 {
        0.0
    }
    fn poisson(&mut self, _: u64, _: f64) -> f64 {
        0.0
    }
    fn set_seed(&mut self, _: u64, _: f64) {}
    fn at_time(&mut self, _: u64, _: f64) -> f64 {
        0.0
    }
    fn fail(&mut self, _: u64, code: u32, _: f64) {
        self.0.push(code)
    }
}

/// Runs Init then `steps` State kernels for one instance; returns the columns.
fn simulate(src: &str, dt: f64, steps: usize) -> (sinew::mech::ir::Mechanism, Vec<Vec<f64>>) {
    let loaded = compile_str("k.mod", src).unwrap_or_else(|f| {
        panic!(
            "{}",
            sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false)
        )
    });
    let mech = loaded.mechanism.clone();
    let exe = Interpreted::new(loaded.mechanism);
    let mut columns: Vec<Vec<f64>> = mech.columns.iter().map(|c| vec![c.default]).collect();
    let mut globals: Vec<f64> = mech.globals.iter().map(|g| g.value).collect();
    let (mut v, mut rhs, mut d, area, diam) = (-65.0, 0.0, 0.0, 100.0, 1.0);
    let node_index = [0u32];
    let mut rt = Quiet(vec![]);
    for k in 0..=steps {
        let mut ptrs: Vec<*mut f64> = columns.iter_mut().map(|c| c.as_mut_ptr()).collect();
        let mut rref = RuntimeRef { runtime: &mut rt };
        let mut data = KernelData {
            count: 1,
            instance: 0,
            columns: ptrs.as_mut_ptr() as *const *mut f64,
            globals: globals.as_mut_ptr(),
            node_index: node_index.as_ptr(),
            node_v: &mut v,
            node_rhs: &mut rhs,
            node_d: &mut d,
            node_area: &area,
            node_diam: &diam,
            ion_index: std::ptr::null(),
            ion_fields: std::ptr::null(),
            pointers: std::ptr::null(),
            net_args: std::ptr::null_mut(),
            t: k as f64 * dt,
            dt,
            celsius: 6.3,
            flag: 0.0,
            runtime: &mut rref as *mut RuntimeRef as *mut std::ffi::c_void,
        };
        let kind = if k == 0 {
            KernelKind::Init
        } else {
            KernelKind::State
        };
        // SAFETY: one instance, storage sized from the mechanism's own layout; no ions or pointers.
        unsafe { exe.run(kind, &mut data) };
    }
    assert!(rt.0.is_empty(), "failures {:?}", rt.0);
    (mech, columns)
}

const TWO_STATE: &str = "
NEURON { SUFFIX two RANGE kf, kb }
PARAMETER { kf = 0.3 (/ms) kb = 0.1 (/ms) }
STATE { A B }
INITIAL { A = 1 B = 0 }
BREAKPOINT { SOLVE scheme METHOD sparse }
KINETIC scheme {
    ~ A <-> B (kf, kb)
    CONSERVE A + B = 1
}
";

#[test]
fn two_state_kinetic_is_backward_euler() {
    let (kf, kb, dt) = (0.3, 0.1, 0.025);
    let steps = 400;
    let (mech, cols) = simulate(TWO_STATE, dt, steps);
    let a = cols[mech.column("A").unwrap() as usize][0];
    let b = cols[mech.column("B").unwrap() as usize][0];
    // Backward Euler on A' = -kf A + kb (1 - A): A_{n+1} = (A_n + dt kb) / (1 + dt (kf + kb)).
    let mut expect = 1.0;
    for _ in 0..steps {
        expect = (expect + dt * kb) / (1.0 + dt * (kf + kb));
    }
    assert!(
        (a - expect).abs() < 1e-12,
        "A = {a}, backward Euler {expect}"
    );
    assert!(
        (a + b - 1.0).abs() < 1e-12,
        "CONSERVE violated: A + B = {}",
        a + b
    );
    // And close to the analytic solution A(t) = A∞ + (1 - A∞) e^{-(kf+kb) t}.
    let t = steps as f64 * dt;
    let a_inf = kb / (kf + kb);
    let analytic = a_inf + (1.0 - a_inf) * (-(kf + kb) * t).exp();
    assert!((a - analytic).abs() < 2e-3, "A = {a}, analytic {analytic}");
}

#[test]
fn two_state_without_conserve_agrees() {
    let src = TWO_STATE.replace("CONSERVE A + B = 1", "");
    let (mech, cols) = simulate(&src, 0.025, 100);
    let a = cols[mech.column("A").unwrap() as usize][0];
    let b = cols[mech.column("B").unwrap() as usize][0];
    assert!(
        (a + b - 1.0).abs() < 1e-12,
        "the reaction conserves A + B: {}",
        a + b
    );
}

#[test]
fn derivimplicit_of_linear_ode_is_backward_euler() {
    let src = "
NEURON { SUFFIX lin }
PARAMETER { tau = 2 (ms) }
STATE { x }
INITIAL { x = 1 }
BREAKPOINT { SOLVE s METHOD derivimplicit }
DERIVATIVE s { x' = -x / tau }
";
    let (mech, cols) = simulate(src, 0.1, 10);
    let x = cols[mech.column("x").unwrap() as usize][0];
    let expect = (1.0f64 / (1.0 + 0.1 / 2.0)).powi(10);
    assert!(
        (x - expect).abs() < 1e-13,
        "x = {x}, backward Euler {expect}"
    );
    assert!(mech.halve_dt_for_second_order);
}

#[test]
fn cnexp_falls_back_for_nonlinear_and_euler_is_forward() {
    let src = "
NEURON { SUFFIX nl }
STATE { x y }
INITIAL { x = 1 y = 1 }
BREAKPOINT { SOLVE s METHOD cnexp }
DERIVATIVE s { x' = -x * x  y' = -y }
";
    let loaded = compile_str("nl.mod", src)
        .ok()
        .expect("compiles with a warning");
    assert!(
        loaded.diagnostics.iter().any(|d| d.code == "cnexp"),
        "expected the derivimplicit fallback warning"
    );
    let (mech, cols) = simulate(&src.replace("cnexp", "euler"), 0.1, 1);
    assert_eq!(cols[mech.column("x").unwrap() as usize][0], 1.0 - 0.1);
    assert_eq!(cols[mech.column("y").unwrap() as usize][0], 1.0 - 0.1);
}

#[test]
fn verbatim_is_refused_with_its_line() {
    let src = "NEURON { SUFFIX vb }\nVERBATIM\nint x;\nENDVERBATIM\nINITIAL { }\n";
    let Err(f) = compile_str("vb.mod", src) else {
        panic!("VERBATIM must be refused")
    };
    let text = sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false);
    assert!(
        text.contains("VERBATIM") && text.contains("vb.mod:2"),
        "{text}"
    );
    // in BREAKPOINT, which the Current kernel lowers twice (at v and at v + 0.001): one error
    let src = "NEURON { SUFFIX vb NONSPECIFIC_CURRENT i }\nASSIGNED { v i }\nBREAKPOINT {\nVERBATIM\ni = 0;\nENDVERBATIM\n}\n";
    let Err(f) = compile_str("vb.mod", src) else {
        panic!("VERBATIM must be refused")
    };
    let text = sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false);
    assert_eq!(text.matches("error[unsupported]").count(), 1, "{text}");
}
