//! LAG x BY tau, lowered and interpreted on one instance, against hand-computed values and against
//! an independent transcription of the rules of NEURON's `lag()` (scopmath lag.c). The JIT and the
//! whole simulator are compared with NEURON itself on models/validation/lag (tests/neuron_diff.rs).
//! Also the other gap of the language table: a FUNCTION_TABLE without arguments.
mod lower_support;
use lower_support::Cell;
use sinew::mech::ir::{FailCode, KernelKind};
use sinew::mech::lower::LAG_CAPACITY;

fn set(cell: &mut Cell, column: &str, value: f64) {
    let id = cell.mech.column(column).expect("the column exists");
    cell.columns[id as usize][0] = value;
}

/// BREAKPOINT without currents: LAG runs in the State kernel, once per step, with the new t.
const SIGNAL: &str = "
NEURON { SUFFIX lagsig RANGE tau, x, xd }
PARAMETER { tau = 0.25 }
ASSIGNED { x xd }
BREAKPOINT {
    x = t * t
    LAG x BY tau
    xd = lag_x_tau
}
";

/// NEURON's rules for one history, written the simple way: every (t, x) point in a Vec, the
/// oldest one still needed at the front.
struct Reference {
    points: Vec<(f64, f64)>,
    interpolated: f64,
}

impl Reference {
    fn call(&mut self, t: f64, x: f64, tau: f64) -> f64 {
        if self.points.is_empty() {
            // NEURON leaves its interpolated value uninitialised until the first interpolation;
            // sinew starts it at the first value.
            self.points.push((t, x));
            self.interpolated = x;
            return x;
        }
        let newest = self.points.len() - 1;
        if t == self.points[newest].0 {
            self.points[newest].1 = x;
            if t - self.points[0].0 >= tau {
                return self.interpolated;
            }
            return self.points[0].1;
        }
        if t - self.points[0].0 >= tau {
            self.points.push((t, x));
            while t - self.points[1].0 >= tau {
                self.points.remove(0);
            }
            let ((t0, x0), (t1, x1)) = (self.points[0], self.points[1]);
            if t - tau > t0 {
                self.interpolated = x0 + (t - tau - t0) / (t1 - t0) * (x1 - x0);
                return self.interpolated;
            }
            return x0;
        }
        if t > self.points[newest].0 {
            self.points.push((t, x));
        }
        self.points[0].1
    }
}

#[test]
fn lag_returns_the_first_value_until_tau_has_passed_then_interpolates() {
    let mut cell = Cell::new(SIGNAL, 0.1);
    cell.run(KernelKind::Init);
    let mut got = vec![];
    for _ in 0..6 {
        cell.t += cell.dt;
        cell.run(KernelKind::State);
        got.push(cell.col("xd"));
    }
    // The first call (t = 0.1) starts the history; until t − 0.1 ≥ tau every call returns that
    // first value; from then on the value at t − tau is interpolated between the two points around
    // it, the older ones being dropped.
    let mut t = [0.0; 6];
    let mut now = 0.0;
    for k in &mut t {
        now += 0.1;
        *k = now;
    }
    let x = |k: usize| t[k] * t[k];
    let lerp =
        |target: f64, a: usize, b: usize| x(a) + (target - t[a]) / (t[b] - t[a]) * (x(b) - x(a));
    let want = [
        x(0),
        x(0),
        x(0),
        lerp(t[3] - 0.25, 0, 1),
        lerp(t[4] - 0.25, 1, 2),
        lerp(t[5] - 0.25, 2, 3),
    ];
    assert_eq!(got, want);
    assert!(cell.rt.failures.is_empty());
}

#[test]
fn lag_follows_neurons_rules_over_a_long_run() {
    for (tau, dt) in [(0.37, 0.025), (0.1, 0.025), (1.0, 0.1), (0.01, 0.025)] {
        let mut cell = Cell::new(SIGNAL, dt);
        set(&mut cell, "tau", tau);
        cell.run(KernelKind::Init);
        let mut reference = Reference {
            points: vec![],
            interpolated: 0.0,
        };
        for step in 0..2000 {
            cell.t += cell.dt;
            cell.run(KernelKind::State);
            let want = reference.call(cell.t, cell.t * cell.t, tau);
            assert_eq!(cell.col("xd"), want, "tau {tau}, dt {dt}, step {step}");
        }
        assert!(cell.rt.failures.is_empty());
    }
}

/// LAG in a BREAKPOINT with a current: the Current kernel evaluates BREAKPOINT at v + 0.001 and
/// then at v, both at one t, so the second call overwrites the newest point.
const FEEDBACK: &str = "
NEURON { SUFFIX lagfb NONSPECIFIC_CURRENT i RANGE g, tau, vd }
PARAMETER { g = 0.001 tau = 0.05 }
ASSIGNED { v i vd vnow }
BREAKPOINT {
    vnow = v
    LAG vnow BY tau
    vd = lag_vnow_tau
    i = g * (vd + 65)
}
";

#[test]
fn lag_in_the_current_kernel_keeps_the_value_at_v() {
    let mut cell = Cell::new(FEEDBACK, 0.025);
    cell.run(KernelKind::Init);
    let mut reference = Reference {
        points: vec![],
        interpolated: 0.0,
    };
    for step in 0..40 {
        cell.v = -65.0 + 10.0 * (step as f64 * 0.3).sin();
        cell.rhs = 0.0;
        cell.d = 0.0;
        cell.run(KernelKind::Current);
        reference.call(cell.t, cell.v + 0.001, 0.05);
        let want = reference.call(cell.t, cell.v, 0.05);
        assert_eq!(cell.col("vd"), want, "step {step}");
        cell.t += cell.dt;
    }
    // At t = 0 the first call (at v + 0.001) starts the history and the second overwrites it, so
    // the result is v itself, and NEURON's finite difference sees a conductance of g.
    let mut cell = Cell::new(FEEDBACK, 0.025);
    cell.run(KernelKind::Init);
    cell.run(KernelKind::Current);
    assert_eq!(cell.col("vd"), -65.0);
    assert!((cell.d - 0.001).abs() < 1e-12, "d = {}", cell.d);
}

/// Init, then `steps` State kernels, recording `xd` after each.
fn trajectory(cell: &mut Cell, steps: usize) -> Vec<f64> {
    cell.t = 0.0;
    cell.run(KernelKind::Init);
    let mut xd = vec![];
    for _ in 0..steps {
        cell.t += cell.dt;
        cell.run(KernelKind::State);
        xd.push(cell.col("xd"));
    }
    assert!(cell.rt.failures.is_empty(), "{:?}", cell.rt.failures);
    xd
}

#[test]
fn initial_starts_a_new_history() {
    let mut cell = Cell::new(SIGNAL, 0.1);
    let first_run = trajectory(&mut cell, 20);
    let second_run = trajectory(&mut cell, 20);
    // Without the reset, the second run's calls (earlier t than the history's newest point) would
    // return the old history's oldest kept value instead of starting again at x(0.1).
    assert_eq!(second_run[0], 0.1 * 0.1);
    assert_eq!(second_run, first_run);
}

#[test]
fn a_new_tau_restarts_the_history() {
    let mut cell = Cell::new(SIGNAL, 0.1);
    cell.simulate(20);
    set(&mut cell, "tau", 0.5);
    cell.t += cell.dt;
    cell.run(KernelKind::State);
    assert_eq!(cell.col("xd"), cell.t * cell.t);
}

#[test]
fn a_history_longer_than_the_ring_stops_with_a_failure() {
    let mut cell = Cell::new(SIGNAL, 0.1);
    set(&mut cell, "tau", 1e9);
    cell.run(KernelKind::Init);
    for _ in 0..LAG_CAPACITY + 1 {
        cell.t += cell.dt;
        cell.run(KernelKind::State);
    }
    assert_eq!(
        cell.rt.failures,
        vec![FailCode::LagHistoryFull as u32],
        "one failure when point {} does not fit",
        LAG_CAPACITY + 1
    );
}

#[test]
fn a_lag_of_zero_is_the_value_itself() {
    let mut cell = Cell::new(SIGNAL, 0.1);
    set(&mut cell, "tau", 0.0);
    cell.simulate(5);
    assert_eq!(cell.col("xd"), cell.t * cell.t);
}

#[test]
fn lag_result_is_readable_from_another_block_and_arrays_are_refused() {
    // The result is declared for the whole file, so a block after the LAG (here INITIAL) may read
    // it, even before any LAG ran (nocmodl refuses a mention before the LAG statement).
    let src = "
NEURON { SUFFIX lagany RANGE y }
PARAMETER { tau = 0.1 }
ASSIGNED { x y }
BREAKPOINT { x = t LAG x BY tau }
INITIAL { y = lag_x_tau }
";
    let mut cell = Cell::new(src, 0.1);
    cell.simulate(3);
    assert_eq!(cell.col("y"), 0.0);
    let array = "
NEURON { SUFFIX lagarr }
PARAMETER { tau = 1 }
ASSIGNED { x[2] }
BREAKPOINT { LAG x BY tau }
";
    let err = match sinew::mech::compile::compile_str("t.mod", array) {
        Ok(_) => panic!("LAG of an array compiled"),
        Err(f) => sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false),
    };
    // (The checker refuses it first; nocmodl would accept it and make `lag_x_tau` a pointer.)
    assert!(err.contains("`x` is an array"), "{err}");
}

#[test]
fn a_function_table_without_arguments_is_refused_as_nocmodl_does() {
    // nocmodl 9.0.2: "FUNCTION_TABLE declaration must have one or more arguments".
    let src = "
NEURON { SUFFIX ft0 RANGE y }
ASSIGNED { y }
FUNCTION_TABLE k()
BREAKPOINT { y = k() }
";
    let err = match sinew::mech::compile::compile_str("t.mod", src) {
        Ok(_) => panic!("a zero-argument FUNCTION_TABLE compiled"),
        Err(f) => sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false),
    };
    assert!(
        err.contains("FUNCTION_TABLE `k` must have one or more arguments")
            && err.contains("nocmodl refuses it too")
            && err.contains("t.mod:4:16"),
        "{err}"
    );
}
