//! The f64x2 path: two instances per iteration, for kernels whose lanes cannot interfere.
//!
//! A kernel qualifies when it makes no runtime calls, has no loops or solves, writes only its own
//! locals and columns (never globals, node or ion arrays, which two instances can share), and indexes
//! arrays only by constants. `if`/`Select` are if-converted (both sides computed, results blended by
//! a lane mask), FUNCTION calls are inlined (non-recursive ones whose only `return` is the last
//! statement), libm calls other than `exp` run per lane, and `exp` uses [`super::math::vector_exp`].
//! Everything except `exp` is therefore bit-identical to the scalar path.

use super::JitError;
use super::codegen::{Bases, Op, Shared, mem, rezero_locals, ro, zeroed_locals};
use super::module::{fold_math, libm_symbol, math_arity};
use crate::mech::ir::{
    BinaryOp, Expr, Function as IrFunction, Kernel, KernelKind, MathFn, Mechanism, Place, Stmt,
    UnaryOp,
};
use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{BlockArg, Endianness, InstBuilder, MemFlagsData, Value, types};
use cranelift_frontend::{FunctionBuilder, Variable};

/// Evaluates an expression made only of constants (what array indices must be on this path).
pub fn const_eval(e: &Expr) -> Option<f64> {
    match e {
        Expr::Const(k) => Some(*k),
        Expr::Unary(UnaryOp::Neg, a) => Some(-const_eval(a)?),
        Expr::Unary(UnaryOp::Not, a) => Some(if const_eval(a)? == 0.0 { 1.0 } else { 0.0 }),
        Expr::Binary(op, a, b) => Some(super::codegen::fold_binary(
            *op,
            const_eval(a)?,
            const_eval(b)?,
        )),
        Expr::Math(f, args) if args.len() == math_arity(*f) => {
            let ks: Option<Vec<f64>> = args.iter().map(const_eval).collect();
            Some(fold_math(*f, &ks?))
        }
        _ => None,
    }
}

/// The element a constant index selects, as the scalar path truncates it, if it is in range.
fn const_index(index: &Expr, len: u32) -> Option<u32> {
    let k = const_eval(index)? as i64;
    (0..len as i64).contains(&k).then_some(k as u32)
}

/// Why a kernel cannot take the f64x2 path, or `Ok` when it can.
pub fn eligible(mech: &Mechanism, kind: KernelKind, k: &Kernel) -> Result<(), String> {
    if super::codegen::single_instance(kind) {
        return Err("runs for one instance".into());
    }
    let mut check = Check {
        mech,
        stack: Vec::new(),
    };
    check.stmts(&k.body, false)
}

struct Check<'m> {
    mech: &'m Mechanism,
    /// Functions being inlined (to refuse recursion).
    stack: Vec<u32>,
}

impl Check<'_> {
    fn stmts(&mut self, body: &[Stmt], in_function: bool) -> Result<(), String> {
        for (n, s) in body.iter().enumerate() {
            match s {
                Stmt::Assign(p, e) => {
                    self.store(p)?;
                    self.expr(e)?;
                }
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    self.expr(cond)?;
                    self.stmts(then, false)?;
                    self.stmts(otherwise, false)?;
                }
                Stmt::Eval(e) => self.expr(e)?,
                Stmt::While { .. } => return Err("has a while loop".into()),
                Stmt::SolveDense { .. } => return Err("solves a linear system".into()),
                Stmt::Return if in_function && n + 1 == body.len() => {}
                Stmt::Return => return Err("returns early".into()),
            }
        }
        Ok(())
    }

    fn store(&mut self, p: &Place) -> Result<(), String> {
        match p {
            Place::Local(_) | Place::Column(_) => Ok(()),
            Place::ColumnIndexed { index, len, .. } if const_index(index, *len).is_some() => Ok(()),
            _ => Err(format!(
                "writes {p:?}, which instances may share or which needs a checked index"
            )),
        }
    }

    fn load(&mut self, p: &Place) -> Result<(), String> {
        match p {
            Place::Local(_)
            | Place::Column(_)
            | Place::Global(_)
            | Place::Node(_)
            | Place::Ion { .. }
            | Place::Pointer(_)
            | Place::Time
            | Place::Dt
            | Place::Celsius => Ok(()),
            Place::ColumnIndexed { index, len, .. } | Place::GlobalIndexed { index, len, .. }
                if const_index(index, *len).is_some() =>
            {
                Ok(())
            }
            _ => Err(format!("reads {p:?}")),
        }
    }

    fn expr(&mut self, e: &Expr) -> Result<(), String> {
        match e {
            Expr::Const(_) => Ok(()),
            Expr::Load(p) => self.load(p),
            Expr::Unary(_, a) => self.expr(a),
            Expr::Binary(_, a, b) => {
                self.expr(a)?;
                self.expr(b)
            }
            Expr::Math(f, args) => {
                if args.len() != math_arity(*f) {
                    return Err(format!("{f:?} with {} arguments", args.len()));
                }
                args.iter().try_for_each(|a| self.expr(a))
            }
            Expr::Select(c, a, b) => {
                self.expr(c)?;
                self.expr(a)?;
                self.expr(b)
            }
            Expr::Runtime(f, _) => Err(format!("calls the runtime ({f:?})")),
            Expr::Call(fid, args) => {
                args.iter().try_for_each(|a| self.expr(a))?;
                if self.stack.contains(fid) {
                    return Err("calls a recursive function".into());
                }
                let Some(f) = self.mech.functions.get(*fid as usize) else {
                    return Err(format!("calls function {fid}, which does not exist"));
                };
                if f.params as usize != args.len() {
                    return Err(format!("calls {} with {} arguments", f.name, args.len()));
                }
                self.stack.push(*fid);
                let r = self
                    .stmts(&f.body, true)
                    .map_err(|e| format!("calls {}, which {e}", f.name));
                self.stack.pop();
                r
            }
        }
    }
}

fn lanes_le() -> MemFlagsData {
    MemFlagsData::new().with_endianness(Endianness::Little)
}

/// Vector loads and stores: columns are 8-byte aligned, not 16.
fn vmem() -> MemFlagsData {
    MemFlagsData::new().with_notrap()
}

struct Vector<'s, 'a, 'b> {
    sh: &'s mut Shared<'a>,
    b: &'s mut FunctionBuilder<'b>,
    data: Value,
    /// The first instance of the pair (i64).
    i: Value,
    bases: &'s Bases,
    locals: Vec<Variable>,
    fma: bool,
}

/// Builds the pairwise loop; returns the first instance the scalar loop still has to run.
#[allow(clippy::too_many_arguments)]
pub fn build_vector_loop(
    sh: &mut Shared,
    b: &mut FunctionBuilder,
    k: &Kernel,
    n_locals: usize,
    data: Value,
    count: Value,
    bases: &Bases,
    fma: bool,
) -> Result<Value, JitError> {
    let locals = zeroed_locals(b, n_locals, types::F64X2);
    let (header, body, exit) = (b.create_block(), b.create_block(), b.create_block());
    let i = b.append_block_param(header, types::I64);
    let rest = b.append_block_param(exit, types::I64);
    let zero = b.ins().iconst(types::I64, 0);
    b.ins().jump(header, &[BlockArg::Value(zero)]);
    b.switch_to_block(header);
    let i2 = b.ins().iadd_imm_s(i, 2);
    let pair = b.ins().icmp(IntCC::SignedLessThanOrEqual, i2, count);
    b.ins().brif(pair, body, &[], exit, &[BlockArg::Value(i)]);
    b.switch_to_block(body);
    rezero_locals(b, &locals, types::F64X2);
    let mut v = Vector {
        sh,
        b,
        data,
        i,
        bases,
        locals,
        fma,
    };
    v.stmts(&k.body, None)?;
    b.ins().jump(header, &[BlockArg::Value(i2)]);
    b.switch_to_block(exit);
    Ok(rest)
}

impl Vector<'_, '_, '_> {
    fn splat(&mut self, k: f64) -> Value {
        let c = self.b.ins().f64const(k);
        self.b.ins().splat(types::F64X2, c)
    }

    fn val(&mut self, op: Op) -> Value {
        match op {
            Op::K(k) => self.splat(k),
            Op::V(v) => v,
        }
    }

    /// Lane mask (i64x2, all ones where true) of `v != 0`.
    fn truth(&mut self, v: Value) -> Value {
        let zero = self.splat(0.0);
        self.b.ins().fcmp(FloatCC::NotEqual, v, zero)
    }

    fn blend(&mut self, mask: Value, a: Value, b: Value) -> Value {
        let m = self.b.ins().bitcast(types::F64X2, lanes_le(), mask);
        self.b.ins().bitselect(m, a, b)
    }

    fn mask_to_f64(&mut self, mask: Value) -> Value {
        let (one, zero) = (self.splat(1.0), self.splat(0.0));
        self.blend(mask, one, zero)
    }

    fn and_mask(&mut self, outer: Option<Value>, m: Value) -> Value {
        match outer {
            Some(o) => self.b.ins().band(o, m),
            None => m,
        }
    }

    fn stmts(&mut self, body: &[Stmt], mask: Option<Value>) -> Result<(), JitError> {
        for s in body {
            match s {
                Stmt::Assign(p, e) => {
                    let v = self.expr(e, mask)?;
                    let v = self.val(v);
                    self.store(p, v, mask)?;
                }
                Stmt::Eval(e) => {
                    self.expr(e, mask)?;
                }
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    let c = self.expr(cond, mask)?;
                    if let Op::K(k) = c {
                        self.stmts(if k != 0.0 { then } else { otherwise }, mask)?;
                        continue;
                    }
                    let c = self.val(c);
                    let t = self.truth(c);
                    let m_then = self.and_mask(mask, t);
                    let not_t = self.b.ins().bnot(t);
                    let m_else = self.and_mask(mask, not_t);
                    self.stmts(then, Some(m_then))?;
                    self.stmts(otherwise, Some(m_else))?;
                }
                // The last statement of an inlined function (eligibility refused every other).
                Stmt::Return => {}
                Stmt::While { .. } | Stmt::SolveDense { .. } => {
                    return Err(self.sh.err("a loop or solve reached the f64x2 path"));
                }
            }
        }
        Ok(())
    }

    fn column_addr(&mut self, c: u32) -> Value {
        let base = self.bases.columns.get(&c).copied().unwrap_or_else(|| {
            // A constant-indexed array element: its column base is not among the direct uses.
            let table = self.bases.columns_table.unwrap();
            self.b.ins().load(self.sh.ptr, ro(), table, (c as i32) * 8)
        });
        let o = self.b.ins().ishl_imm_u(self.i, 3);
        self.b.ins().iadd(base, o)
    }

    fn store(&mut self, p: &Place, v: Value, mask: Option<Value>) -> Result<(), JitError> {
        let column = match p {
            Place::Local(l) => {
                let var = self.locals[*l as usize];
                let v = match mask {
                    Some(m) => {
                        let old = self.b.use_var(var);
                        self.blend(m, v, old)
                    }
                    None => v,
                };
                self.b.def_var(var, v);
                return Ok(());
            }
            Place::Column(c) => *c,
            Place::ColumnIndexed { base, len, index } => base + const_index(index, *len).unwrap(),
            _ => return Err(self.sh.err(format!("f64x2 store to {p:?}"))),
        };
        let at = self.column_addr(column);
        let v = match mask {
            Some(m) => {
                let old = self.b.ins().load(types::F64X2, vmem(), at, 0);
                self.blend(m, v, old)
            }
            None => v,
        };
        self.b.ins().store(vmem(), v, at, 0);
        Ok(())
    }

    /// Two scalar loads (lanes i and i+1) combined into a vector.
    fn gather(&mut self, addr_of: &mut dyn FnMut(&mut Self, Value) -> Value) -> Value {
        let i0 = self.i;
        let i1 = self.b.ins().iadd_imm_s(self.i, 1);
        let a0 = addr_of(self, i0);
        let a1 = addr_of(self, i1);
        let v0 = self.b.ins().load(types::F64, mem(), a0, 0);
        let v1 = self.b.ins().load(types::F64, mem(), a1, 0);
        let v = self.b.ins().splat(types::F64X2, v0);
        self.b.ins().insertlane(v, v1, 1)
    }

    fn load_scalar_splat(&mut self, at: Value, offset: i32) -> Value {
        let v = self.b.ins().load(types::F64, mem(), at, offset);
        self.b.ins().splat(types::F64X2, v)
    }

    fn load(&mut self, p: &Place) -> Result<Value, JitError> {
        Ok(match p {
            Place::Local(l) => self.b.use_var(self.locals[*l as usize]),
            Place::Column(c) => {
                let at = self.column_addr(*c);
                self.b.ins().load(types::F64X2, vmem(), at, 0)
            }
            Place::ColumnIndexed { base, len, index } => {
                let at = self.column_addr(base + const_index(index, *len).unwrap());
                self.b.ins().load(types::F64X2, vmem(), at, 0)
            }
            Place::Global(g) => self.load_scalar_splat(self.bases.globals.unwrap(), *g as i32 * 8),
            Place::GlobalIndexed { base, len, index } => {
                let g = base + const_index(index, *len).unwrap();
                self.load_scalar_splat(self.bases.globals.unwrap(), g as i32 * 8)
            }
            Place::Node(f) => {
                let (index, field) = (
                    self.bases.node_index.unwrap(),
                    self.bases.node_fields[&(*f as u8)],
                );
                self.gather(&mut |s, i| {
                    let o = s.b.ins().ishl_imm_u(i, 2);
                    let at = s.b.ins().iadd(index, o);
                    let node = s.b.ins().uload32(mem(), at, 0);
                    let node8 = s.b.ins().ishl_imm_u(node, 3);
                    s.b.ins().iadd(field, node8)
                })
            }
            Place::Ion { slot, field } => {
                let index = self.bases.ion_index[slot];
                let base = self.bases.ion_fields[&(*slot, *field as u32)];
                self.gather(&mut |s, i| {
                    let o = s.b.ins().ishl_imm_u(i, 2);
                    let at = s.b.ins().iadd(index, o);
                    let k = s.b.ins().uload32(mem(), at, 0);
                    let k8 = s.b.ins().ishl_imm_u(k, 3);
                    s.b.ins().iadd(base, k8)
                })
            }
            Place::Pointer(slot) => {
                let table = self.bases.pointers[slot];
                let ptr = self.sh.ptr;
                self.gather(&mut |s, i| {
                    let o = s.b.ins().ishl_imm_u(i, 3);
                    let at = s.b.ins().iadd(table, o);
                    s.b.ins().load(ptr, mem(), at, 0)
                })
            }
            Place::Time => self.load_scalar_splat(self.data, super::codegen::off::T),
            Place::Dt => self.load_scalar_splat(self.data, super::codegen::off::DT),
            Place::Celsius => self.load_scalar_splat(self.data, super::codegen::off::CELSIUS),
            Place::NetArg(_) | Place::Flag => {
                return Err(self.sh.err(format!("f64x2 load of {p:?}")));
            }
        })
    }

    fn expr(&mut self, e: &Expr, mask: Option<Value>) -> Result<Op, JitError> {
        if let Some(k) = const_eval(e) {
            return Ok(Op::K(k));
        }
        Ok(Op::V(match e {
            Expr::Const(k) => return Ok(Op::K(*k)),
            Expr::Load(p) => self.load(p)?,
            Expr::Unary(op, a) => {
                let a = self.expr(a, mask)?;
                let a = self.val(a);
                match op {
                    UnaryOp::Neg => self.b.ins().fneg(a),
                    UnaryOp::Not => {
                        let zero = self.splat(0.0);
                        let m = self.b.ins().fcmp(FloatCC::Equal, a, zero);
                        self.mask_to_f64(m)
                    }
                }
            }
            Expr::Binary(op, a, b) => {
                let a = self.expr(a, mask)?;
                let b = self.expr(b, mask)?;
                let (a, b) = (self.val(a), self.val(b));
                self.binary(*op, a, b)
            }
            Expr::Math(f, args) => {
                let mut vs = Vec::with_capacity(args.len());
                for a in args {
                    let v = self.expr(a, mask)?;
                    vs.push(self.val(v));
                }
                self.math(*f, &vs)
            }
            Expr::Select(c, a, b) => {
                let c = self.expr(c, mask)?;
                let c = self.val(c);
                let t = self.truth(c);
                let m_a = self.and_mask(mask, t);
                let not_t = self.b.ins().bnot(t);
                let m_b = self.and_mask(mask, not_t);
                let va = self.expr(a, Some(m_a))?;
                let va = self.val(va);
                let vb = self.expr(b, Some(m_b))?;
                let vb = self.val(vb);
                self.blend(t, va, vb)
            }
            Expr::Call(fid, args) => {
                let f: &IrFunction = &self.sh.mech.functions[*fid as usize];
                let f = f.clone();
                let mut vs = Vec::with_capacity(args.len());
                for a in args {
                    let v = self.expr(a, mask)?;
                    vs.push(self.val(v));
                }
                self.inline(&f, &vs, mask)?
            }
            Expr::Runtime(..) => return Err(self.sh.err("runtime call reached the f64x2 path")),
        }))
    }

    fn inline(
        &mut self,
        f: &IrFunction,
        args: &[Value],
        mask: Option<Value>,
    ) -> Result<Value, JitError> {
        let n = super::codegen::local_count(f.locals.len().max(f.params as usize), &f.body);
        let frame = zeroed_locals(self.b, n, types::F64X2);
        for (k, &a) in args.iter().enumerate() {
            self.b.def_var(frame[k], a);
        }
        let saved = std::mem::replace(&mut self.locals, frame);
        let r = self.stmts(&f.body, mask);
        let frame = std::mem::replace(&mut self.locals, saved);
        r?;
        Ok(match f.result {
            Some(l) => self.b.use_var(frame[l as usize]),
            None => self.splat(0.0),
        })
    }

    fn binary(&mut self, op: BinaryOp, a: Value, b: Value) -> Value {
        let cmp = |s: &mut Self, cc| {
            let m = s.b.ins().fcmp(cc, a, b);
            s.mask_to_f64(m)
        };
        match op {
            BinaryOp::Add => self.b.ins().fadd(a, b),
            BinaryOp::Sub => self.b.ins().fsub(a, b),
            BinaryOp::Mul => self.b.ins().fmul(a, b),
            BinaryOp::Div => self.b.ins().fdiv(a, b),
            BinaryOp::Pow => self.per_lane("pow", &[a, b]),
            BinaryOp::Lt => cmp(self, FloatCC::LessThan),
            BinaryOp::Le => cmp(self, FloatCC::LessThanOrEqual),
            BinaryOp::Gt => cmp(self, FloatCC::GreaterThan),
            BinaryOp::Ge => cmp(self, FloatCC::GreaterThanOrEqual),
            BinaryOp::Eq => cmp(self, FloatCC::Equal),
            BinaryOp::Ne => cmp(self, FloatCC::NotEqual),
            BinaryOp::And | BinaryOp::Or => {
                let ta = self.truth(a);
                let tb = self.truth(b);
                let m = if op == BinaryOp::And {
                    self.b.ins().band(ta, tb)
                } else {
                    self.b.ins().bor(ta, tb)
                };
                self.mask_to_f64(m)
            }
        }
    }

    fn math(&mut self, f: MathFn, args: &[Value]) -> Value {
        match f {
            MathFn::Exp => super::math::vector_exp(self.b, self.fma, args[0]),
            MathFn::Sqrt => self.b.ins().sqrt(args[0]),
            MathFn::Fabs => self.b.ins().fabs(args[0]),
            MathFn::Floor => self.b.ins().floor(args[0]),
            MathFn::Ceil => self.b.ins().ceil(args[0]),
            _ => self.per_lane(libm_symbol(f).unwrap(), args),
        }
    }

    /// Calls a scalar libm function on each lane (bit-identical to the scalar path).
    fn per_lane(&mut self, name: &str, args: &[Value]) -> Value {
        let mut out = [None; 2];
        for (lane, o) in out.iter_mut().enumerate() {
            let xs: Vec<Value> = args
                .iter()
                .map(|&a| self.b.ins().extractlane(a, lane as u8))
                .collect();
            *o = Some(self.sh.call1(self.b, name, &xs));
        }
        let v = self.b.ins().splat(types::F64X2, out[0].unwrap());
        self.b.ins().insertlane(v, out[1].unwrap(), 1)
    }
}
