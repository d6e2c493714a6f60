//! The contract between compiled kernels and the simulator: the instance data a kernel sees
//! ([`KernelData`], `#[repr(C)]` so JIT code reads it at fixed offsets), the callbacks kernels make
//! ([`Runtime`], reached through `extern "C"` trampolines the JIT imports by address), and the
//! executable form of a mechanism ([`Executable`]) that both back ends provide.

use super::ir::{KernelKind, Mechanism};
use std::ffi::c_void;

/// Everything one kernel call reads and writes. The simulator owns the storage; the pointers are valid
/// for the duration of the call. All per-instance arrays have `count` entries.
#[repr(C)]
#[derive(Debug)]
pub struct KernelData {
    /// Number of instances.
    pub count: u64,
    /// For `NetReceive`/`NetReceiveInit`: the instance the event is for. Ignored by looping kernels.
    pub instance: u64,
    /// `columns[c]` is the base of column `c` (`count` f64s).
    pub columns: *const *mut f64,
    /// The mechanism's globals.
    pub globals: *mut f64,
    /// Node of each instance (into the `node_*` arrays). Null for artificial cells.
    pub node_index: *const u32,
    pub node_v: *mut f64,
    pub node_rhs: *mut f64,
    pub node_d: *mut f64,
    pub node_area: *const f64,
    pub node_diam: *const f64,
    /// `ion_index[slot]` is an array of `count` indices into that ion's field arrays.
    pub ion_index: *const *const u32,
    /// `ion_fields[slot * ION_FIELDS + field]` is the base of that ion field's array.
    pub ion_fields: *const *mut f64,
    /// `pointers[slot]` is an array of `count` addresses (the bound variable of each instance).
    pub pointers: *const *const *mut f64,
    /// NET_RECEIVE arguments of the delivering NetCon (`net_receive_args` f64s).
    pub net_args: *mut f64,
    pub t: f64,
    pub dt: f64,
    pub celsius: f64,
    /// The event's flag in NET_RECEIVE.
    pub flag: f64,
    /// A `*mut RuntimeRef`: what `RuntimeFn` calls reach.
    pub runtime: *mut c_void,
}

/// A kernel compiled to a function of its own (what the JIT makes of each kernel).
pub type KernelFn = unsafe extern "C" fn(*mut KernelData);

/// What kernels call back into. Instance numbers are the mechanism's own (0..count).
pub trait Runtime {
    fn net_send(&mut self, instance: u64, t_deliver: f64, flag: f64);
    fn net_event(&mut self, instance: u64, t: f64);
    fn net_move(&mut self, instance: u64, t_deliver: f64);
    fn uniform(&mut self, instance: u64) -> f64;
    fn normal(&mut self, instance: u64, mean: f64, sd: f64) -> f64;
    fn exponential(&mut self, instance: u64, mean: f64) -> f64;
    fn poisson(&mut self, instance: u64, mean: f64) -> f64;
    fn set_seed(&mut self, instance: u64, seed: f64);
    fn at_time(&mut self, instance: u64, t: f64) -> f64;
    fn fail(&mut self, instance: u64, code: u32, value: f64);
    /// A RANDOM function (`RuntimeFn::Random`) on the stream of RANDOM variable `var` of the
    /// instance. Runtimes without RANDOM streams answer 0.
    fn random(
        &mut self,
        _instance: u64,
        _op: super::random123::RandomOp,
        _var: u32,
        _args: [f64; 3],
    ) -> f64 {
        0.0
    }
}

/// A thin pointer to a `dyn Runtime`, so JIT code can carry it as one machine word.
#[repr(C)]
pub struct RuntimeRef<'a> {
    pub runtime: &'a mut dyn Runtime,
}

/// The executable form of a mechanism: the IR plus compiled (or interpreted) kernels.
/// `Send`: a simulation, with its mechanisms, may move to a thread of its own (the co-simulation
/// loop steps it beside MuJoCo).
pub trait Executable: Send {
    fn ir(&self) -> &Mechanism;
    /// Whether the mechanism has this kernel (calling a missing one does nothing).
    fn has(&self, kind: KernelKind) -> bool {
        self.ir().kernel(kind).is_some()
    }
    /// Runs a kernel over all instances (or over `data.instance` for NET_RECEIVE kinds).
    ///
    /// # Safety
    /// Every pointer in `data` must be valid for the mechanism's layout and `count`.
    unsafe fn run(&self, kind: KernelKind, data: &mut KernelData);
    /// The kernel as a function of its own, when the back end has one: calling it with `data` does
    /// exactly what `run(kind, data)` does, without finding the kernel on every call. It stays
    /// callable as long as `self` lives. The default, `None`, leaves the caller with `run`.
    fn kernel_fn(&self, _kind: KernelKind) -> Option<KernelFn> {
        None
    }
}

macro_rules! with_runtime {
    ($rt:expr, |$r:ident| $body:expr) => {{
        // SAFETY: kernels pass back the `runtime` pointer the simulator put into KernelData, which
        // points to a live RuntimeRef for the duration of the kernel call.
        let rref = unsafe { &mut *($rt as *mut RuntimeRef<'_>) };
        let $r = &mut *rref.runtime;
        $body
    }};
}

// The trampolines below are what JIT code calls for `RuntimeFn`s; the interpreter calls them too, so
// both back ends reach the simulator the same way.

pub extern "C" fn sinew_net_send(rt: *mut c_void, instance: u64, t_deliver: f64, flag: f64) -> f64 {
    with_runtime!(rt, |r| r.net_send(instance, t_deliver, flag));
    0.0
}

pub extern "C" fn sinew_net_event(rt: *mut c_void, instance: u64, t: f64) -> f64 {
    with_runtime!(rt, |r| r.net_event(instance, t));
    0.0
}

pub extern "C" fn sinew_net_move(rt: *mut c_void, instance: u64, t_deliver: f64) -> f64 {
    with_runtime!(rt, |r| r.net_move(instance, t_deliver));
    0.0
}

pub extern "C" fn sinew_uniform(rt: *mut c_void, instance: u64) -> f64 {
    with_runtime!(rt, |r| r.uniform(instance))
}

pub extern "C" fn sinew_normal(rt: *mut c_void, instance: u64, mean: f64, sd: f64) -> f64 {
    with_runtime!(rt, |r| r.normal(instance, mean, sd))
}

pub extern "C" fn sinew_exponential(rt: *mut c_void, instance: u64, mean: f64) -> f64 {
    with_runtime!(rt, |r| r.exponential(instance, mean))
}

pub extern "C" fn sinew_poisson(rt: *mut c_void, instance: u64, mean: f64) -> f64 {
    with_runtime!(rt, |r| r.poisson(instance, mean))
}

pub extern "C" fn sinew_set_seed(rt: *mut c_void, instance: u64, seed: f64) -> f64 {
    with_runtime!(rt, |r| r.set_seed(instance, seed));
    0.0
}

/// `RuntimeFn::Random`: `op` a `RandomOp` code, `var` the RANDOM variable's index. An unknown
/// code (no lowering makes one) answers NaN.
pub extern "C" fn sinew_random(
    rt: *mut c_void,
    instance: u64,
    op: f64,
    var: f64,
    a: f64,
    b: f64,
    c: f64,
) -> f64 {
    match super::random123::RandomOp::from_code(op) {
        Some(op) => with_runtime!(rt, |r| r.random(instance, op, var as u32, [a, b, c])),
        None => f64::NAN,
    }
}

/// `at_time(te)` under NEURON's fixed step: 1 when te (less 1e-11) lies in (t − dt, t], else 0. It
/// depends on nothing else, so both back ends compute it in place instead of calling the runtime.
pub fn at_time_fixed_step(t: f64, dt: f64, te: f64) -> f64 {
    let x = te - 1e-11;
    if x <= t && x > t - dt { 1.0 } else { 0.0 }
}

pub extern "C" fn sinew_at_time(rt: *mut c_void, instance: u64, t: f64) -> f64 {
    with_runtime!(rt, |r| r.at_time(instance, t))
}

pub extern "C" fn sinew_fail(rt: *mut c_void, instance: u64, code: f64, value: f64) -> f64 {
    with_runtime!(rt, |r| r.fail(instance, code as u32, value));
    0.0
}

/// Solves `a · x = b` in place (`a` row-major `n × n`, `b` becomes `x`) by Gaussian elimination with
/// partial pivoting. Returns 0, or 1 when the matrix is singular. Both back ends call this one
/// routine, so their results agree bit for bit.
///
/// # Safety
/// `a` must point to `n * n` and `b` to `n` valid f64s.
pub unsafe extern "C" fn sinew_solve_dense(n: u64, a: *mut f64, b: *mut f64) -> u64 {
    let n = n as usize;
    // SAFETY: the caller guarantees the sizes.
    let (a, b) = unsafe {
        (
            std::slice::from_raw_parts_mut(a, n * n),
            std::slice::from_raw_parts_mut(b, n),
        )
    };
    // 0 = solved, 1 = singular (the documented contract; `solve_dense` returns true when solved).
    u64::from(!solve_dense(n, a, b))
}

/// Safe form of [`sinew_solve_dense`]: returns false when the matrix is singular.
pub fn solve_dense(n: usize, a: &mut [f64], b: &mut [f64]) -> bool {
    // The sizes Newton solves most often get their own copies of the one elimination below, with `n`
    // a constant, so the compiler unrolls the pivot search and the loops: the same operations in the
    // same order, only without the loop and index overhead.
    match n {
        1 => eliminate(1, a, b),
        2 => eliminate(2, a, b),
        3 => eliminate(3, a, b),
        4 => eliminate(4, a, b),
        5 => eliminate(5, a, b),
        6 => eliminate(6, a, b),
        _ => eliminate(n, a, b),
    }
}

/// Gaussian elimination with partial pivoting (the pivot is the last row of largest magnitude).
#[inline(always)]
fn eliminate(n: usize, a: &mut [f64], b: &mut [f64]) -> bool {
    let (a, b) = (&mut a[..n * n], &mut b[..n]);
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))
            .unwrap_or(col);
        if a[pivot * n + col] == 0.0 || !a[pivot * n + col].is_finite() {
            return false;
        }
        if pivot != col {
            for k in 0..n {
                a.swap(pivot * n + k, col * n + k);
            }
            b.swap(pivot, col);
        }
        for row in col + 1..n {
            let f = a[row * n + col] / a[col * n + col];
            if f != 0.0 {
                for k in col..n {
                    a[row * n + k] -= f * a[col * n + k];
                }
                b[row] -= f * b[col];
            }
        }
    }
    for row in (0..n).rev() {
        let mut s = b[row];
        for k in row + 1..n {
            s -= a[row * n + k] * b[k];
        }
        b[row] = s / a[row * n + row];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_solve_needs_pivoting() {
        let mut a = vec![0.0, 2.0, 1.0, 1.0];
        let mut b = vec![4.0, 3.0];
        assert!(solve_dense(2, &mut a, &mut b));
        assert_eq!(b, vec![1.0, 2.0]);
        let mut singular = vec![1.0, 2.0, 2.0, 4.0];
        assert!(!solve_dense(2, &mut singular, &mut [1.0, 1.0]));
    }
}
