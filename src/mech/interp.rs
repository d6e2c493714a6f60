//! The reference interpreter: executes the kernel IR directly on [`KernelData`], exactly as
//! `ir.rs`/`runtime.rs` specify. It is slow and obviously correct, and it calls the same libm functions
//! (`f64::exp` etc. are the platform libm on Linux), the same `sinew_*` runtime trampolines and the same
//! [`solve_dense`] as JIT code, so the two back ends can be compared bit for bit.
//!
//! Semantics pinned here (and documented in ir.rs): an array index is truncated toward zero (C's
//! `(int)`); an index that is NaN, negative or ≥ len records `FailCode::IndexOutOfRange` with the index
//! value, reads 0.0 and skips the write. A singular `SolveDense` records `FailCode::SingularMatrix` and
//! sets its outputs to NaN.

use super::ir::*;
use super::runtime::{self, Executable, KernelData, solve_dense};

/// A mechanism run by the interpreter.
pub struct Interpreted {
    mechanism: Mechanism,
}

impl Interpreted {
    pub fn new(mechanism: Mechanism) -> Interpreted {
        Interpreted { mechanism }
    }
}

impl Executable for Interpreted {
    fn ir(&self) -> &Mechanism {
        &self.mechanism
    }

    unsafe fn run(&self, kind: KernelKind, data: &mut KernelData) {
        let Some(kernel) = self.mechanism.kernel(kind) else {
            return;
        };
        let instances = match kind {
            KernelKind::NetReceive | KernelKind::NetReceiveInit => data.instance..data.instance + 1,
            _ => 0..data.count,
        };
        // t as the kernel moves it (runge), carried from one instance to the next.
        let mut t = data.t;
        for instance in instances {
            let mut m = Machine {
                mech: &self.mechanism,
                data,
                instance,
                t,
            };
            let mut frame = vec![0.0; kernel.locals.len()];
            m.stmts(&kernel.body, &mut frame);
            t = m.t;
        }
        data.t = t;
    }
}

struct Machine<'a> {
    mech: &'a Mechanism,
    data: &'a KernelData,
    instance: u64,
    t: f64,
}

enum Flow {
    Next,
    Return,
}

impl Machine<'_> {
    fn fail(&self, code: FailCode, value: f64) {
        runtime::sinew_fail(self.data.runtime, self.instance, code as u32 as f64, value);
    }

    /// The address of a place (None: out of range, already reported).
    fn address(&mut self, p: &Place, frame: &mut [f64]) -> Option<*mut f64> {
        let d = self.data;
        let i = self.instance as usize;
        // SAFETY: the caller of `run` guarantees every pointer in KernelData is valid for the
        // mechanism's layout and `count`, and `i < count`.
        unsafe {
            Some(match p {
                Place::Local(l) => &mut frame[*l as usize] as *mut f64,
                Place::Column(c) => (*d.columns.add(*c as usize)).add(i),
                Place::ColumnIndexed { base, len, index } => {
                    let k = self.index(index, *len, frame)?;
                    (*d.columns.add(*base as usize + k)).add(i)
                }
                Place::Global(g) => d.globals.add(*g as usize),
                Place::GlobalIndexed { base, len, index } => {
                    let k = self.index(index, *len, frame)?;
                    d.globals.add(*base as usize + k)
                }
                Place::Node(f) => {
                    let node = *d.node_index.add(i) as usize;
                    match f {
                        NodeField::V => d.node_v.add(node),
                        NodeField::Rhs => d.node_rhs.add(node),
                        NodeField::D => d.node_d.add(node),
                        NodeField::Area => d.node_area.add(node) as *mut f64,
                        NodeField::Diam => d.node_diam.add(node) as *mut f64,
                    }
                }
                Place::Ion { slot, field } => {
                    let idx = *(*d.ion_index.add(*slot as usize)).add(i) as usize;
                    let base = *d
                        .ion_fields
                        .add(*slot as usize * ION_FIELDS + *field as usize);
                    base.add(idx)
                }
                Place::Pointer(k) => *(*d.pointers.add(*k as usize)).add(i),
                Place::NetArg(k) => d.net_args.add(*k as usize),
                Place::Time => &d.t as *const f64 as *mut f64,
                Place::Dt => &d.dt as *const f64 as *mut f64,
                Place::Celsius => &d.celsius as *const f64 as *mut f64,
                Place::Flag => &d.flag as *const f64 as *mut f64,
            })
        }
    }

    fn index(&mut self, index: &Expr, len: u32, frame: &mut [f64]) -> Option<usize> {
        let x = self.eval(index, frame);
        if x.is_nan() || x.trunc() < 0.0 || x.trunc() >= len as f64 {
            self.fail(FailCode::IndexOutOfRange, x);
            return None;
        }
        Some(x.trunc() as usize)
    }

    fn read(&mut self, p: &Place, frame: &mut [f64]) -> f64 {
        match p {
            Place::Local(l) => frame[*l as usize],
            Place::Time => self.t,
            Place::Dt => self.data.dt,
            Place::Celsius => self.data.celsius,
            Place::Flag => self.data.flag,
            // SAFETY: see `address`.
            _ => self.address(p, frame).map(|a| unsafe { *a }).unwrap_or(0.0),
        }
    }

    fn write(&mut self, p: &Place, value: f64, frame: &mut [f64]) {
        match p {
            Place::Local(l) => frame[*l as usize] = value,
            // dt, celsius and flag are inputs of the kernel; writes to them stay local to the call.
            Place::Dt | Place::Celsius | Place::Flag => {}
            Place::Time => self.t = value,
            _ => {
                if let Some(a) = self.address(p, frame) {
                    // SAFETY: see `address`.
                    unsafe { *a = value }
                }
            }
        }
    }

    fn stmts(&mut self, body: &[Stmt], frame: &mut [f64]) -> Flow {
        for s in body {
            if let Flow::Return = self.stmt(s, frame) {
                return Flow::Return;
            }
        }
        Flow::Next
    }

    fn stmt(&mut self, s: &Stmt, frame: &mut [f64]) -> Flow {
        match s {
            Stmt::Assign(p, e) => {
                let v = self.eval(e, frame);
                self.write(p, v, frame);
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let branch = if self.eval(cond, frame) != 0.0 {
                    then
                } else {
                    otherwise
                };
                return self.stmts(branch, frame);
            }
            Stmt::While { cond, body } => {
                while self.eval(cond, frame) != 0.0 {
                    if let Flow::Return = self.stmts(body, frame) {
                        return Flow::Return;
                    }
                }
            }
            Stmt::Eval(e) => {
                self.eval(e, frame);
            }
            Stmt::SolveDense { n, a, b, out } => {
                let n = *n as usize;
                let mut am: Vec<f64> = a.iter().map(|e| self.eval(e, frame)).collect();
                let mut bv: Vec<f64> = b.iter().map(|e| self.eval(e, frame)).collect();
                if !solve_dense(n, &mut am, &mut bv) {
                    self.fail(FailCode::SingularMatrix, 0.0);
                    bv.iter_mut().for_each(|x| *x = f64::NAN);
                }
                for (l, x) in out.iter().zip(bv) {
                    frame[*l as usize] = x;
                }
            }
            Stmt::Return => return Flow::Return,
        }
        Flow::Next
    }

    fn eval(&mut self, e: &Expr, frame: &mut [f64]) -> f64 {
        let truth = |b: bool| if b { 1.0 } else { 0.0 };
        match e {
            Expr::Const(x) => *x,
            Expr::Load(p) => self.read(p, frame),
            Expr::Unary(UnaryOp::Neg, a) => -self.eval(a, frame),
            Expr::Unary(UnaryOp::Not, a) => truth(self.eval(a, frame) == 0.0),
            Expr::Binary(op, a, b) => {
                let x = self.eval(a, frame);
                let y = self.eval(b, frame);
                match op {
                    BinaryOp::Add => x + y,
                    BinaryOp::Sub => x - y,
                    BinaryOp::Mul => x * y,
                    BinaryOp::Div => x / y,
                    BinaryOp::Pow => x.powf(y),
                    BinaryOp::Lt => truth(x < y),
                    BinaryOp::Le => truth(x <= y),
                    BinaryOp::Gt => truth(x > y),
                    BinaryOp::Ge => truth(x >= y),
                    BinaryOp::Eq => truth(x == y),
                    BinaryOp::Ne => truth(x != y),
                    BinaryOp::And => truth(x != 0.0 && y != 0.0),
                    BinaryOp::Or => truth(x != 0.0 || y != 0.0),
                }
            }
            Expr::Math(f, args) => {
                let a = self.eval(&args[0], frame);
                let b = args.get(1).map(|b| self.eval(b, frame)).unwrap_or(0.0);
                math(*f, a, b)
            }
            Expr::Call(id, args) => {
                let f = &self.mech.functions[*id as usize];
                let mut callee = vec![0.0; f.locals.len().max(f.params as usize)];
                for (k, a) in args.iter().enumerate() {
                    callee[k] = self.eval(a, frame);
                }
                self.stmts(&f.body, &mut callee);
                f.result.map(|r| callee[r as usize]).unwrap_or(0.0)
            }
            Expr::Select(cond, a, b) => {
                if self.eval(cond, frame) != 0.0 {
                    self.eval(a, frame)
                } else {
                    self.eval(b, frame)
                }
            }
            Expr::Runtime(f, args) => {
                let a: Vec<f64> = args.iter().map(|a| self.eval(a, frame)).collect();
                let arg = |k: usize| a.get(k).copied().unwrap_or(0.0);
                let (rt, i) = (self.data.runtime, self.instance);
                match f {
                    RuntimeFn::NetSend => runtime::sinew_net_send(rt, i, arg(0), arg(1)),
                    RuntimeFn::NetEvent => runtime::sinew_net_event(rt, i, arg(0)),
                    RuntimeFn::NetMove => runtime::sinew_net_move(rt, i, arg(0)),
                    RuntimeFn::Uniform => runtime::sinew_uniform(rt, i),
                    RuntimeFn::Normal => runtime::sinew_normal(rt, i, arg(0), arg(1)),
                    RuntimeFn::Exponential => runtime::sinew_exponential(rt, i, arg(0)),
                    RuntimeFn::Poisson => runtime::sinew_poisson(rt, i, arg(0)),
                    RuntimeFn::SetSeed => runtime::sinew_set_seed(rt, i, arg(0)),
                    RuntimeFn::AtTime => runtime::at_time_fixed_step(self.t, self.data.dt, arg(0)),
                    RuntimeFn::Fail => runtime::sinew_fail(rt, i, arg(0), arg(1)),
                    RuntimeFn::Random => {
                        runtime::sinew_random(rt, i, arg(0), arg(1), arg(2), arg(3), arg(4))
                    }
                }
            }
        }
    }
}

/// One libm call (the platform's, through `f64`'s methods).
pub fn math(f: MathFn, a: f64, b: f64) -> f64 {
    match f {
        MathFn::Exp => a.exp(),
        MathFn::Log => a.ln(),
        MathFn::Log10 => a.log10(),
        MathFn::Sqrt => a.sqrt(),
        MathFn::Fabs => a.abs(),
        MathFn::Floor => a.floor(),
        MathFn::Ceil => a.ceil(),
        MathFn::Sin => a.sin(),
        MathFn::Cos => a.cos(),
        MathFn::Tan => a.tan(),
        MathFn::Asin => a.asin(),
        MathFn::Acos => a.acos(),
        MathFn::Atan => a.atan(),
        MathFn::Sinh => a.sinh(),
        MathFn::Cosh => a.cosh(),
        MathFn::Tanh => a.tanh(),
        MathFn::Erf => erf(a),
        MathFn::Pow => a.powf(b),
        MathFn::Atan2 => a.atan2(b),
        MathFn::Fmod => a % b,
    }
}

unsafe extern "C" {
    // The platform libm's erf (std has no f64::erf on stable); declared like the JIT's import.
    safe fn erf(x: f64) -> f64;
}
