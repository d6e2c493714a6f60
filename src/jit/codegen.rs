//! IR → Cranelift IR, one instance at a time (the scalar path).
//!
//! Every kernel becomes `extern "C" fn(*mut KernelData)` looping over instances; every IR function
//! becomes `fn(data, instance, args…) -> f64`. Arithmetic is emitted in exactly the IR's order (no
//! reassociation, no FMA contraction) and libm is reached through the same symbols the interpreter's
//! `f64` methods call, so results are bit-identical to the interpreter's. Small non-recursive
//! FUNCTION/PROCEDURE calls are inlined (hh's `rates` and `vtrap`), and within one instance every
//! column, global and node or ion field is loaded once and then kept in SSA form (see `Cached`).

use super::JitError;
use super::module::{fold_math, fold_pow, libm_symbol, math_arity, runtime_symbol};
use crate::mech::ir::{
    BinaryOp, ColumnId, Expr, FailCode, Function as IrFunction, ION_FIELDS, Kernel, KernelKind,
    MathFn, Mechanism, NodeField, Place, Stmt, UnaryOp,
};
use crate::mech::recursion::called_functions;
use crate::mech::runtime::KernelData;
use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{
    BlockArg, FuncRef, InstBuilder, MemFlagsData, StackSlotData, StackSlotKind, Type, Value, types,
};
use cranelift_frontend::{FunctionBuilder, Variable};
use cranelift_jit::JITModule;
use cranelift_module::{FuncId, Module};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::mem::offset_of;

/// Byte offsets of the `KernelData` fields compiled code reads.
pub mod off {
    use super::*;
    pub const COUNT: i32 = offset_of!(KernelData, count) as i32;
    pub const INSTANCE: i32 = offset_of!(KernelData, instance) as i32;
    pub const COLUMNS: i32 = offset_of!(KernelData, columns) as i32;
    pub const GLOBALS: i32 = offset_of!(KernelData, globals) as i32;
    pub const NODE_INDEX: i32 = offset_of!(KernelData, node_index) as i32;
    pub const NODE_V: i32 = offset_of!(KernelData, node_v) as i32;
    pub const NODE_RHS: i32 = offset_of!(KernelData, node_rhs) as i32;
    pub const NODE_D: i32 = offset_of!(KernelData, node_d) as i32;
    pub const NODE_AREA: i32 = offset_of!(KernelData, node_area) as i32;
    pub const NODE_DIAM: i32 = offset_of!(KernelData, node_diam) as i32;
    pub const ION_INDEX: i32 = offset_of!(KernelData, ion_index) as i32;
    pub const ION_FIELDS: i32 = offset_of!(KernelData, ion_fields) as i32;
    pub const POINTERS: i32 = offset_of!(KernelData, pointers) as i32;
    pub const NET_ARGS: i32 = offset_of!(KernelData, net_args) as i32;
    pub const T: i32 = offset_of!(KernelData, t) as i32;
    pub const DT: i32 = offset_of!(KernelData, dt) as i32;
    pub const CELSIUS: i32 = offset_of!(KernelData, celsius) as i32;
    pub const FLAG: i32 = offset_of!(KernelData, flag) as i32;
    pub const RUNTIME: i32 = offset_of!(KernelData, runtime) as i32;
}

/// Loads of the simulator's arrays: aligned, never trapping.
pub fn mem() -> MemFlagsData {
    MemFlagsData::trusted()
}

/// Loads of `KernelData` fields and of the pointer tables it holds, which kernels never write.
pub fn ro() -> MemFlagsData {
    MemFlagsData::trusted().with_readonly()
}

pub fn node_field_offset(f: NodeField) -> i32 {
    match f {
        NodeField::V => off::NODE_V,
        NodeField::Rhs => off::NODE_RHS,
        NodeField::D => off::NODE_D,
        NodeField::Area => off::NODE_AREA,
        NodeField::Diam => off::NODE_DIAM,
    }
}

/// What a body touches, so that the base pointers are loaded once, before the instance loop.
#[derive(Default)]
pub struct Uses {
    pub columns: BTreeSet<ColumnId>,
    pub indexed_columns: bool,
    pub globals: bool,
    pub node_fields: BTreeSet<u8>,
    pub ions: BTreeMap<u32, BTreeSet<u32>>,
    pub pointers: BTreeSet<u32>,
    pub net_args: bool,
}

impl Uses {
    pub fn of(body: &[Stmt]) -> Uses {
        let mut u = Uses::default();
        visit_stmts(body, &mut |p| u.add(p));
        u
    }

    /// The uses of a body and of every function it calls, transitively (for inlining).
    pub fn of_with_calls(mech: &Mechanism, body: &[Stmt]) -> Uses {
        let mut u = Uses::of(body);
        let mut seen = BTreeSet::new();
        let mut todo = called_functions(body);
        while let Some(f) = todo.pop() {
            if !seen.insert(f) {
                continue;
            }
            if let Some(func) = mech.functions.get(f as usize) {
                visit_stmts(&func.body, &mut |p| u.add(p));
                todo.extend(called_functions(&func.body));
            }
        }
        u
    }

    fn add(&mut self, p: &Place) {
        match p {
            Place::Column(c) => {
                self.columns.insert(*c);
            }
            Place::ColumnIndexed { .. } => self.indexed_columns = true,
            Place::Global(_) | Place::GlobalIndexed { .. } => self.globals = true,
            Place::Node(f) => {
                self.node_fields.insert(*f as u8);
            }
            Place::Ion { slot, field } => {
                self.ions.entry(*slot).or_default().insert(*field as u32);
            }
            Place::Pointer(s) => {
                self.pointers.insert(*s);
            }
            Place::NetArg(_) => self.net_args = true,
            Place::Local(_) | Place::Time | Place::Dt | Place::Celsius | Place::Flag => {}
        }
    }
}

/// Calls `f` for every place a body reads or writes (index expressions included).
pub fn visit_stmts(body: &[Stmt], f: &mut impl FnMut(&Place)) {
    for s in body {
        match s {
            Stmt::Assign(p, e) => {
                visit_place(p, f);
                visit_expr(e, f);
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                visit_expr(cond, f);
                visit_stmts(then, f);
                visit_stmts(otherwise, f);
            }
            Stmt::While { cond, body } => {
                visit_expr(cond, f);
                visit_stmts(body, f);
            }
            Stmt::Eval(e) => visit_expr(e, f),
            Stmt::SolveDense { a, b, .. } => {
                for e in a.iter().chain(b) {
                    visit_expr(e, f);
                }
            }
            Stmt::Return => {}
        }
    }
}

fn visit_place(p: &Place, f: &mut impl FnMut(&Place)) {
    f(p);
    if let Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } = p {
        visit_expr(index, f);
    }
}

pub fn visit_expr(e: &Expr, f: &mut impl FnMut(&Place)) {
    match e {
        Expr::Const(_) => {}
        Expr::Load(p) => visit_place(p, f),
        Expr::Unary(_, a) => visit_expr(a, f),
        Expr::Binary(_, a, b) => {
            visit_expr(a, f);
            visit_expr(b, f);
        }
        Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
            for a in args {
                visit_expr(a, f);
            }
        }
        Expr::Select(c, a, b) => {
            visit_expr(c, f);
            visit_expr(a, f);
            visit_expr(b, f);
        }
    }
}

/// Base pointers loaded in the entry block of a generated function (they dominate every use).
#[derive(Clone, Default)]
pub struct Bases {
    pub columns_table: Option<Value>,
    pub columns: HashMap<ColumnId, Value>,
    pub globals: Option<Value>,
    pub node_index: Option<Value>,
    pub node_fields: HashMap<u8, Value>,
    pub ion_index: HashMap<u32, Value>,
    pub ion_fields: HashMap<(u32, u32), Value>,
    pub pointers: HashMap<u32, Value>,
    pub net_args: Option<Value>,
}

impl Bases {
    pub fn load(b: &mut FunctionBuilder, ptr: Type, data: Value, uses: &Uses) -> Bases {
        let mut s = Bases::default();
        if !uses.columns.is_empty() || uses.indexed_columns {
            let table = b.ins().load(ptr, ro(), data, off::COLUMNS);
            s.columns_table = Some(table);
            for &c in &uses.columns {
                let base = b.ins().load(ptr, ro(), table, (c as i32) * 8);
                s.columns.insert(c, base);
            }
        }
        if uses.globals {
            s.globals = Some(b.ins().load(ptr, ro(), data, off::GLOBALS));
        }
        if !uses.node_fields.is_empty() {
            s.node_index = Some(b.ins().load(ptr, ro(), data, off::NODE_INDEX));
            for &f in &uses.node_fields {
                let field = node_field_from(f);
                s.node_fields
                    .insert(f, b.ins().load(ptr, ro(), data, node_field_offset(field)));
            }
        }
        if !uses.ions.is_empty() {
            let index_table = b.ins().load(ptr, ro(), data, off::ION_INDEX);
            let field_table = b.ins().load(ptr, ro(), data, off::ION_FIELDS);
            for (&slot, fields) in &uses.ions {
                s.ion_index.insert(
                    slot,
                    b.ins().load(ptr, ro(), index_table, (slot as i32) * 8),
                );
                for &f in fields {
                    let k = (slot as i32 * ION_FIELDS as i32 + f as i32) * 8;
                    s.ion_fields
                        .insert((slot, f), b.ins().load(ptr, ro(), field_table, k));
                }
            }
        }
        if !uses.pointers.is_empty() {
            let table = b.ins().load(ptr, ro(), data, off::POINTERS);
            for &p in &uses.pointers {
                s.pointers
                    .insert(p, b.ins().load(ptr, ro(), table, (p as i32) * 8));
            }
        }
        if uses.net_args {
            s.net_args = Some(b.ins().load(ptr, ro(), data, off::NET_ARGS));
        }
        s
    }
}

pub fn node_field_from(f: u8) -> NodeField {
    [
        NodeField::V,
        NodeField::Rhs,
        NodeField::D,
        NodeField::Area,
        NodeField::Diam,
    ][f as usize]
}

/// The signature of a compiled IR function: `(data, instance, args…) -> f64`.
pub fn function_signature(module: &JITModule, params: u32) -> cranelift_codegen::ir::Signature {
    let ptr = module.target_config().pointer_type();
    let mut sig = module.make_signature();
    sig.params.push(cranelift_codegen::ir::AbiParam::new(ptr));
    sig.params
        .push(cranelift_codegen::ir::AbiParam::new(types::I64));
    for _ in 0..params {
        sig.params
            .push(cranelift_codegen::ir::AbiParam::new(types::F64));
    }
    sig.returns
        .push(cranelift_codegen::ir::AbiParam::new(types::F64));
    sig
}

/// A value being built: a compile-time constant (folded) or an SSA value.
#[derive(Clone, Copy)]
pub enum Op {
    K(f64),
    V(Value),
}

/// Compiled-code state shared by the scalar and vector emitters.
pub struct Shared<'a> {
    pub module: &'a mut JITModule,
    pub imports: &'a HashMap<&'static str, FuncId>,
    pub functions: &'a [FuncId],
    pub mech: &'a Mechanism,
    pub refs: HashMap<FuncId, FuncRef>,
    pub ptr: Type,
    /// Where the code is (for error messages): "kernel state", "function rates".
    pub what: String,
}

impl Shared<'_> {
    pub fn func_ref(&mut self, b: &mut FunctionBuilder, id: FuncId) -> FuncRef {
        *self
            .refs
            .entry(id)
            .or_insert_with(|| self.module.declare_func_in_func(id, b.func))
    }

    pub fn import(&mut self, b: &mut FunctionBuilder, name: &str) -> FuncRef {
        let id = self.imports[name];
        self.func_ref(b, id)
    }

    pub fn err(&self, msg: impl std::fmt::Display) -> JitError {
        JitError::Unsupported(format!(
            "{} of mechanism {}: {msg}",
            self.what, self.mech.name
        ))
    }

    pub fn call1(&mut self, b: &mut FunctionBuilder, name: &str, args: &[Value]) -> Value {
        let f = self.import(b, name);
        let call = b.ins().call(f, args);
        b.inst_results(call)[0]
    }
}

/// What a bounds-checked array access does with the element index: a load returns the value.
type ElementAccess<'f, S> = dyn FnMut(&mut S, Value) -> Result<Option<Value>, JitError> + 'f;

/// The scalar emitter for one instance.
pub struct Scalar<'s, 'a, 'b> {
    pub sh: &'s mut Shared<'a>,
    pub b: &'s mut FunctionBuilder<'b>,
    pub data: Value,
    /// The instance (i64).
    pub instance: Value,
    pub locals: Vec<Variable>,
    pub bases: Bases,
    /// Where `Return` jumps: the function's exit, or the kernel's next instance.
    pub ret_block: cranelift_codegen::ir::Block,
    /// Values of memory places already loaded or stored on the current path (see [`Cached`]).
    cache: HashMap<Cached, Variable>,
    /// The cached places whose variable holds the place's current value on every path reaching the
    /// code being emitted.
    valid: BTreeSet<Cached>,
    /// Functions being inlined (outermost first), so recursion is never inlined.
    inlining: Vec<u32>,
    /// Expression nodes inlined so far (bounds code size and compile time).
    inlined_size: usize,
    /// Depth of `while` loops around the code being emitted.
    loops: u32,
    /// The i8 condition behind each 0.0/1.0 value made by `bool_to_f64`, so that testing such a
    /// value (`&&`, `||`, `if`, `select`) uses the condition instead of comparing it with 0.0 again.
    /// The condition is defined right before the value, so it dominates every use of the value.
    conditions: HashMap<Value, Value>,
}

/// A memory place of the current instance whose value the scalar emitter keeps in an SSA variable
/// once loaded or stored, so a kernel reads each column, global and node or ion field of an
/// instance once and not at every mention (hh's `current` mentions `m` six times). Stores still go
/// to memory at once (write-through), so memory is always current and nothing has to be flushed;
/// only writes that may hit any place (through a POINTER, an indexed array, a non-inlined call or a
/// runtime call) forget what is cached. Loads and stores keep their IR order and values, so results
/// stay bit-identical.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Cached {
    Column(ColumnId),
    Global(u32),
    Node(u8),
    Ion(u32, u32),
    /// The instance's entry of `node_index` (i64), read-only for kernels.
    NodeIndex,
    /// The instance's entry of `ion_index[slot]` (i64), read-only for kernels.
    IonIndex(u32),
    Time,
    Dt,
    Celsius,
    Flag,
}

impl Cached {
    fn of(p: &Place) -> Option<Cached> {
        Some(match p {
            Place::Column(c) => Cached::Column(*c),
            Place::Global(g) => Cached::Global(*g),
            Place::Node(f) => Cached::Node(*f as u8),
            Place::Ion { slot, field } => Cached::Ion(*slot, *field as u32),
            Place::Time => Cached::Time,
            Place::Dt => Cached::Dt,
            Place::Celsius => Cached::Celsius,
            Place::Flag => Cached::Flag,
            _ => return None,
        })
    }
}

/// Largest function body (in expression nodes) the scalar path inlines, and the most it inlines into
/// one generated function.
const INLINE_MAX: usize = 400;
const INLINE_TOTAL: usize = 4000;

/// Number of expression nodes of a body (a size measure for inlining).
pub fn body_size(body: &[Stmt]) -> usize {
    fn exprs(body: &[Stmt]) -> usize {
        let mut n = 0;
        for s in body {
            n += 1;
            match s {
                Stmt::Assign(_, e) | Stmt::Eval(e) => n += expr_size(e),
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => n += expr_size(cond) + exprs(then) + exprs(otherwise),
                Stmt::While { cond, body } => n += expr_size(cond) + exprs(body),
                Stmt::SolveDense { a, b, .. } => {
                    n += a.iter().chain(b).map(expr_size).sum::<usize>()
                }
                Stmt::Return => {}
            }
        }
        n
    }
    exprs(body)
}

fn expr_size(e: &Expr) -> usize {
    1 + match e {
        Expr::Const(_) | Expr::Load(_) => 0,
        Expr::Unary(_, a) => expr_size(a),
        Expr::Binary(_, a, b) => expr_size(a) + expr_size(b),
        Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
            args.iter().map(expr_size).sum()
        }
        Expr::Select(c, a, b) => expr_size(c) + expr_size(a) + expr_size(b),
    }
}

/// Whether `Return` appears in a body other than as its last top-level statement.
fn returns_early(body: &[Stmt]) -> bool {
    fn any_return(body: &[Stmt]) -> bool {
        body.iter().any(|s| match s {
            Stmt::Return => true,
            Stmt::If {
                then, otherwise, ..
            } => any_return(then) || any_return(otherwise),
            Stmt::While { body, .. } => any_return(body),
            _ => false,
        })
    }
    match body.split_last() {
        Some((Stmt::Return, rest)) => any_return(rest),
        _ => any_return(body),
    }
}

impl<'s, 'a, 'b> Scalar<'s, 'a, 'b> {
    pub fn new(
        sh: &'s mut Shared<'a>,
        b: &'s mut FunctionBuilder<'b>,
        data: Value,
        instance: Value,
        locals: Vec<Variable>,
        bases: Bases,
        ret_block: cranelift_codegen::ir::Block,
    ) -> Self {
        Scalar {
            sh,
            b,
            data,
            instance,
            locals,
            bases,
            ret_block,
            cache: HashMap::new(),
            valid: BTreeSet::new(),
            inlining: Vec::new(),
            inlined_size: 0,
            loops: 0,
            conditions: HashMap::new(),
        }
    }
}

impl Scalar<'_, '_, '_> {
    /// The cached value of `key`, or what `load` emits (then cached).
    fn cached(&mut self, key: Cached, ty: Type, load: impl FnOnce(&mut Self) -> Value) -> Value {
        if self.valid.contains(&key) {
            let var = self.cache[&key];
            return self.b.use_var(var);
        }
        let v = load(self);
        self.remember(key, ty, v);
        v
    }

    fn remember(&mut self, key: Cached, ty: Type, v: Value) {
        let var = match self.cache.get(&key) {
            Some(&var) => var,
            None => {
                let var = self.b.declare_var(ty);
                self.cache.insert(key, var);
                var
            }
        };
        self.b.def_var(var, v);
        self.valid.insert(key);
    }

    /// Forgets every cached column and global (after a write that may have hit any of them).
    fn forget_memory(&mut self) {
        self.valid.retain(|k| {
            matches!(
                k,
                Cached::NodeIndex
                    | Cached::IonIndex(_)
                    | Cached::Time
                    | Cached::Dt
                    | Cached::Celsius
                    | Cached::Flag
            )
        });
    }

    /// Whether a call of `f` is emitted inline (non-recursive, small, no early `return`).
    fn inlines(&self, fid: u32) -> bool {
        let Some(f) = self.sh.mech.functions.get(fid as usize) else {
            return false;
        };
        // Loops in kernels are cold set-up code (hh's table construction), where the extra code
        // only costs compile time.
        self.loops == 0
            && !self.inlining.contains(&fid)
            && !returns_early(&f.body)
            && body_size(&f.body) <= INLINE_MAX
            && self.inlined_size + body_size(&f.body) <= INLINE_TOTAL
    }

    /// Emits the body of function `fid` in place, with `args` as its parameters; returns its result.
    fn inline(&mut self, fid: u32, args: &[Value]) -> Result<Value, JitError> {
        let mech = self.sh.mech;
        let f = &mech.functions[fid as usize];
        self.inlined_size += body_size(&f.body);
        let n = local_count(f.locals.len().max(f.params as usize), &f.body);
        let frame = zeroed_locals(self.b, n, types::F64);
        for (k, &a) in args.iter().enumerate() {
            self.b.def_var(frame[k], a);
        }
        // The trailing `return` (the only one `inlines` admits) just falls through.
        let body = match f.body.split_last() {
            Some((Stmt::Return, rest)) => rest,
            _ => &f.body[..],
        };
        let saved = std::mem::replace(&mut self.locals, frame);
        self.inlining.push(fid);
        let r = self.stmts(body);
        self.inlining.pop();
        let frame = std::mem::replace(&mut self.locals, saved);
        r?;
        Ok(match f.result {
            Some(l) => {
                let var = frame.get(l as usize).copied().ok_or_else(|| {
                    self.sh
                        .err(format!("{}: result local {l} is not declared", f.name))
                })?;
                self.b.use_var(var)
            }
            None => self.b.ins().f64const(0.0),
        })
    }

    fn val(&mut self, op: Op) -> Value {
        match op {
            Op::K(k) => self.b.ins().f64const(k),
            Op::V(v) => v,
        }
    }

    fn truth(&mut self, v: Value) -> Value {
        if let Some(&c) = self.conditions.get(&v) {
            return c;
        }
        let zero = self.b.ins().f64const(0.0);
        self.b.ins().fcmp(FloatCC::NotEqual, v, zero)
    }

    fn bool_to_f64(&mut self, c: Value) -> Value {
        let one = self.b.ins().f64const(1.0);
        let zero = self.b.ins().f64const(0.0);
        let v = self.b.ins().select(c, one, zero);
        self.conditions.insert(v, c);
        v
    }

    fn local(&self, l: u32) -> Result<Variable, JitError> {
        self.locals
            .get(l as usize)
            .copied()
            .ok_or_else(|| self.sh.err(format!("local {l} is not declared")))
    }

    pub fn stmts(&mut self, body: &[Stmt]) -> Result<(), JitError> {
        for s in body {
            self.stmt(s)?;
        }
        Ok(())
    }

    fn stmt(&mut self, s: &Stmt) -> Result<(), JitError> {
        match s {
            Stmt::Assign(p, e) => {
                let v = self.expr(e)?;
                let v = self.val(v);
                self.store(p, v)?;
            }
            Stmt::Eval(e) => {
                self.expr(e)?;
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let c = self.expr(cond)?;
                if let Op::K(k) = c {
                    // A constant condition: only the taken branch exists.
                    return self.stmts(if k != 0.0 { then } else { otherwise });
                }
                let c = self.val(c);
                let c = self.truth(c);
                let (tb, eb, merge) = (
                    self.b.create_block(),
                    self.b.create_block(),
                    self.b.create_block(),
                );
                self.b.ins().brif(c, tb, &[], eb, &[]);
                let before = self.valid.clone();
                self.b.switch_to_block(tb);
                self.stmts(then)?;
                self.b.ins().jump(merge, &[]);
                let after_then = std::mem::replace(&mut self.valid, before);
                self.b.switch_to_block(eb);
                self.stmts(otherwise)?;
                self.b.ins().jump(merge, &[]);
                self.b.switch_to_block(merge);
                // What both branches leave cached is cached after the merge (the variables become
                // block parameters).
                self.valid.retain(|k| after_then.contains(k));
            }
            Stmt::While { cond, body } => {
                let (header, body_block, exit) = (
                    self.b.create_block(),
                    self.b.create_block(),
                    self.b.create_block(),
                );
                // The header is also reached from the end of the body: nothing cached before the
                // loop is known to hold there.
                self.valid.clear();
                self.b.ins().jump(header, &[]);
                self.b.switch_to_block(header);
                self.loops += 1;
                let c = self.expr(cond)?;
                let c = self.val(c);
                let c = self.truth(c);
                self.b.ins().brif(c, body_block, &[], exit, &[]);
                let at_header = self.valid.clone();
                self.b.switch_to_block(body_block);
                let r = self.stmts(body);
                self.loops -= 1;
                r?;
                self.b.ins().jump(header, &[]);
                self.b.switch_to_block(exit);
                self.valid = at_header;
            }
            Stmt::SolveDense { n, a, b, out } => self.solve_dense(*n, a, b, out)?,
            Stmt::Return => {
                self.b.ins().jump(self.ret_block, &[]);
                // Statements after a return are unreachable; they still need a block to live in.
                let dead = self.b.create_block();
                self.b.switch_to_block(dead);
            }
        }
        Ok(())
    }

    fn solve_dense(
        &mut self,
        n: u32,
        a: &[Expr],
        rhs: &[Expr],
        out: &[u32],
    ) -> Result<(), JitError> {
        let nn = (n * n) as usize;
        if a.len() != nn || rhs.len() != n as usize || out.len() != n as usize {
            return Err(self.sh.err(format!(
                "SolveDense of size {n} has {} matrix entries, {} right-hand sides and {} outputs",
                a.len(),
                rhs.len(),
                out.len()
            )));
        }
        let slot = self.b.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            (nn as u32 + n) * 8,
            3,
        ));
        for (k, e) in a.iter().chain(rhs).enumerate() {
            let v = self.expr(e)?;
            let v = self.val(v);
            self.b
                .ins()
                .stack_store(self.sh.ptr, v, slot, (k * 8) as i32);
        }
        let ptr = self.sh.ptr;
        let a_ptr = self.b.ins().stack_addr(ptr, slot, 0);
        let b_ptr = self.b.ins().stack_addr(ptr, slot, (nn * 8) as i32);
        let nv = self.b.ins().iconst(types::I64, n as i64);
        let singular = self
            .sh
            .call1(self.b, "sinew_solve_dense", &[nv, a_ptr, b_ptr]);
        let (bad, merge) = (self.b.create_block(), self.b.create_block());
        self.b.ins().brif(singular, bad, &[], merge, &[]);
        self.b.switch_to_block(bad);
        self.b.set_cold_block(bad);
        self.fail(FailCode::SingularMatrix, None);
        // A singular system's outputs are NaN (as the interpreter sets them).
        let nan = self.b.ins().f64const(f64::NAN);
        for k in 0..n as usize {
            self.b
                .ins()
                .stack_store(ptr, nan, slot, ((nn + k) * 8) as i32);
        }
        self.b.ins().jump(merge, &[]);
        self.b.switch_to_block(merge);
        for (k, &l) in out.iter().enumerate() {
            let v = self
                .b
                .ins()
                .stack_load(ptr, types::F64, slot, ((nn + k) * 8) as i32);
            let var = self.local(l)?;
            self.b.def_var(var, v);
        }
        Ok(())
    }

    fn fail(&mut self, code: FailCode, value: Option<Value>) {
        let rt = self
            .b
            .ins()
            .load(self.sh.ptr, ro(), self.data, off::RUNTIME);
        let code = self.b.ins().f64const(code as u32 as f64);
        let value = value.unwrap_or_else(|| self.b.ins().f64const(0.0));
        self.sh
            .call1(self.b, "sinew_fail", &[rt, self.instance, code, value]);
    }

    /// Emits a bounds check of an array index; runs `inside` with the element index (i64) when it is
    /// in range, records `IndexOutOfRange` otherwise. The result is `inside`'s value, or 0.0.
    fn checked(
        &mut self,
        index: &Expr,
        len: u32,
        inside: &mut ElementAccess<'_, Self>,
    ) -> Result<Value, JitError> {
        let x = self.expr(index)?;
        let x = self.val(x);
        // The index is truncated towards zero like a C cast; NaN and anything truncating to < 0 or
        // >= len are out of range (the saturating conversion keeps huge values out of range too).
        let k = self.b.ins().fcvt_to_sint_sat(types::I64, x);
        let in_len = self
            .b
            .ins()
            .icmp_imm_u(IntCC::UnsignedLessThan, k, len as i64);
        let not_nan = self.b.ins().fcmp(FloatCC::Ordered, x, x);
        let ok = self.b.ins().band(in_len, not_nan);
        let (good, bad, merge) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        let result = self.b.append_block_param(merge, types::F64);
        self.b.ins().brif(ok, good, &[], bad, &[]);
        self.b.switch_to_block(bad);
        self.b.set_cold_block(bad);
        self.fail(FailCode::IndexOutOfRange, Some(x));
        let zero = self.b.ins().f64const(0.0);
        self.b.ins().jump(merge, &[BlockArg::Value(zero)]);
        self.b.switch_to_block(good);
        let v = inside(self, k)?;
        let v = v.unwrap_or_else(|| self.b.ins().f64const(0.0));
        self.b.ins().jump(merge, &[BlockArg::Value(v)]);
        self.b.switch_to_block(merge);
        Ok(result)
    }

    fn instance_offset(&mut self, shift: i64) -> Value {
        self.b.ins().ishl_imm_u(self.instance, shift)
    }

    /// The address of a non-local, non-indexed place for this instance.
    fn address(&mut self, p: &Place) -> Result<Value, JitError> {
        let ptr = self.sh.ptr;
        Ok(match p {
            Place::Column(c) => {
                let base = self.bases.columns[c];
                let o = self.instance_offset(3);
                self.b.ins().iadd(base, o)
            }
            Place::Global(g) => {
                if *g as usize >= self.sh.mech.globals.len() {
                    return Err(self.sh.err(format!("global {g} does not exist")));
                }
                self.b
                    .ins()
                    .iadd_imm_s(self.bases.globals.unwrap(), *g as i64 * 8)
            }
            Place::Node(f) => {
                let node = self.cached(Cached::NodeIndex, types::I64, |s| {
                    let o = s.instance_offset(2);
                    let at = s.b.ins().iadd(s.bases.node_index.unwrap(), o);
                    s.b.ins().uload32(mem(), at, 0)
                });
                let node8 = self.b.ins().ishl_imm_u(node, 3);
                self.b
                    .ins()
                    .iadd(self.bases.node_fields[&(*f as u8)], node8)
            }
            Place::Ion { slot, field } => {
                let idx = self.cached(Cached::IonIndex(*slot), types::I64, |s| {
                    let o = s.instance_offset(2);
                    let at = s.b.ins().iadd(s.bases.ion_index[slot], o);
                    s.b.ins().uload32(mem(), at, 0)
                });
                let idx8 = self.b.ins().ishl_imm_u(idx, 3);
                self.b
                    .ins()
                    .iadd(self.bases.ion_fields[&(*slot, *field as u32)], idx8)
            }
            Place::Pointer(s) => {
                let o = self.instance_offset(3);
                let at = self.b.ins().iadd(self.bases.pointers[s], o);
                self.b.ins().load(ptr, mem(), at, 0)
            }
            Place::NetArg(k) => {
                if *k >= self.sh.mech.net_receive_args {
                    return Err(self
                        .sh
                        .err(format!("NET_RECEIVE argument {k} does not exist")));
                }
                self.b
                    .ins()
                    .iadd_imm_s(self.bases.net_args.unwrap(), *k as i64 * 8)
            }
            Place::Time => self.b.ins().iadd_imm_s(self.data, off::T as i64),
            Place::Dt => self.b.ins().iadd_imm_s(self.data, off::DT as i64),
            Place::Celsius => self.b.ins().iadd_imm_s(self.data, off::CELSIUS as i64),
            Place::Flag => self.b.ins().iadd_imm_s(self.data, off::FLAG as i64),
            Place::Local(_) | Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. } => {
                unreachable!()
            }
        })
    }

    fn indexed_address(&mut self, p: &Place, k: Value) -> Value {
        match p {
            Place::ColumnIndexed { base, .. } => {
                let slot = self.b.ins().iadd_imm_s(k, *base as i64);
                let slot8 = self.b.ins().ishl_imm_u(slot, 3);
                let at = self.b.ins().iadd(self.bases.columns_table.unwrap(), slot8);
                let column = self.b.ins().load(self.sh.ptr, ro(), at, 0);
                let o = self.instance_offset(3);
                self.b.ins().iadd(column, o)
            }
            Place::GlobalIndexed { base, .. } => {
                let slot = self.b.ins().iadd_imm_s(k, *base as i64);
                let slot8 = self.b.ins().ishl_imm_u(slot, 3);
                self.b.ins().iadd(self.bases.globals.unwrap(), slot8)
            }
            _ => unreachable!(),
        }
    }

    fn check_array(&self, p: &Place) -> Result<(), JitError> {
        match p {
            Place::ColumnIndexed { base, len, .. }
                if (*base + *len) as usize > self.sh.mech.columns.len() =>
            {
                Err(self.sh.err(format!(
                    "array at column {base} of length {len} runs past the columns"
                )))
            }
            Place::GlobalIndexed { base, len, .. }
                if (*base + *len) as usize > self.sh.mech.globals.len() =>
            {
                Err(self.sh.err(format!(
                    "array at global {base} of length {len} runs past the globals"
                )))
            }
            Place::Column(c) if *c as usize >= self.sh.mech.columns.len() => {
                Err(self.sh.err(format!("column {c} does not exist")))
            }
            Place::Ion { slot, .. } if *slot as usize >= self.sh.mech.ions.len() => {
                Err(self.sh.err(format!("ion slot {slot} does not exist")))
            }
            Place::Pointer(s) if *s as usize >= self.sh.mech.pointers.len() => {
                Err(self.sh.err(format!("pointer slot {s} does not exist")))
            }
            _ => Ok(()),
        }
    }

    fn load(&mut self, p: &Place) -> Result<Op, JitError> {
        self.check_array(p)?;
        Ok(Op::V(match p {
            Place::Local(l) => {
                let var = self.local(*l)?;
                self.b.use_var(var)
            }
            Place::ColumnIndexed { index, len, .. } | Place::GlobalIndexed { index, len, .. } => {
                self.checked(index, *len, &mut |s, k| {
                    let at = s.indexed_address(p, k);
                    Ok(Some(s.b.ins().load(types::F64, mem(), at, 0)))
                })?
            }
            _ => match Cached::of(p) {
                Some(key) if self.valid.contains(&key) => {
                    let var = self.cache[&key];
                    self.b.use_var(var)
                }
                key => {
                    let at = self.address(p)?;
                    let v = self.b.ins().load(types::F64, mem(), at, 0);
                    if let Some(key) = key {
                        self.remember(key, types::F64, v);
                    }
                    v
                }
            },
        }))
    }

    fn store(&mut self, p: &Place, v: Value) -> Result<(), JitError> {
        self.check_array(p)?;
        match p {
            Place::Local(l) => {
                let var = self.local(*l)?;
                self.b.def_var(var, v);
            }
            // dt, celsius and flag are inputs of the kernel: writes to them are dropped (as the
            // interpreter does). t is written back (runge moves it), and later instances see it.
            Place::Dt | Place::Celsius | Place::Flag => {}
            Place::Node(NodeField::Area | NodeField::Diam) => {
                return Err(self.sh.err("writes to a node's area or diameter"));
            }
            Place::ColumnIndexed { index, len, .. } | Place::GlobalIndexed { index, len, .. } => {
                self.checked(index, *len, &mut |s, k| {
                    let at = s.indexed_address(p, k);
                    s.b.ins().store(mem(), v, at, 0);
                    Ok(None)
                })?;
                self.forget_memory();
            }
            _ => {
                let at = self.address(p)?;
                self.b.ins().store(mem(), v, at, 0);
                match Cached::of(p) {
                    Some(key) => self.remember(key, types::F64, v),
                    // A POINTER may point at anything, this mechanism's columns included.
                    None => self.forget_memory(),
                }
            }
        }
        Ok(())
    }

    pub fn expr(&mut self, e: &Expr) -> Result<Op, JitError> {
        Ok(match e {
            Expr::Const(k) => Op::K(*k),
            Expr::Load(p) => self.load(p)?,
            Expr::Unary(op, a) => {
                let a = self.expr(a)?;
                match (op, a) {
                    (UnaryOp::Neg, Op::K(k)) => Op::K(-k),
                    (UnaryOp::Not, Op::K(k)) => Op::K(if k == 0.0 { 1.0 } else { 0.0 }),
                    (UnaryOp::Neg, Op::V(v)) => Op::V(self.b.ins().fneg(v)),
                    (UnaryOp::Not, Op::V(v)) => {
                        let zero = self.b.ins().f64const(0.0);
                        let c = self.b.ins().fcmp(FloatCC::Equal, v, zero);
                        Op::V(self.bool_to_f64(c))
                    }
                }
            }
            Expr::Binary(op, a, b) => {
                let a = self.expr(a)?;
                let b = self.expr(b)?;
                if let (Op::K(x), Op::K(y)) = (a, b) {
                    return Ok(Op::K(fold_binary(*op, x, y)));
                }
                let (a, b) = (self.val(a), self.val(b));
                Op::V(self.binary(*op, a, b))
            }
            Expr::Math(f, args) => {
                if args.len() != math_arity(*f) {
                    return Err(self.sh.err(format!(
                        "{f:?} takes {} arguments, got {}",
                        math_arity(*f),
                        args.len()
                    )));
                }
                let mut ops = Vec::with_capacity(args.len());
                for a in args {
                    ops.push(self.expr(a)?);
                }
                if ops.iter().all(|o| matches!(o, Op::K(_))) {
                    let ks: Vec<f64> = ops
                        .iter()
                        .map(|o| if let Op::K(k) = o { *k } else { 0.0 })
                        .collect();
                    return Ok(Op::K(fold_math(*f, &ks)));
                }
                let vs: Vec<Value> = ops.into_iter().map(|o| self.val(o)).collect();
                Op::V(self.math(*f, &vs))
            }
            Expr::Call(fid, args) => {
                let Some(func) = self.sh.mech.functions.get(*fid as usize) else {
                    return Err(self.sh.err(format!("function {fid} does not exist")));
                };
                if args.len() != func.params as usize {
                    return Err(self.sh.err(format!(
                        "{} takes {} arguments, got {}",
                        func.name,
                        func.params,
                        args.len()
                    )));
                }
                let mut vs = vec![self.data, self.instance];
                for a in args {
                    let v = self.expr(a)?;
                    vs.push(self.val(v));
                }
                if self.inlines(*fid) {
                    return Ok(Op::V(self.inline(*fid, &vs[2..])?));
                }
                let id = self.sh.functions[*fid as usize];
                let f = self.sh.func_ref(self.b, id);
                let call = self.b.ins().call(f, &vs);
                // The function may have written any column or global.
                self.forget_memory();
                Op::V(self.b.inst_results(call)[0])
            }
            Expr::Select(c, a, b) => {
                let c = self.expr(c)?;
                if let Op::K(k) = c {
                    return self.expr(if k != 0.0 { a } else { b });
                }
                let c = self.val(c);
                let c = self.truth(c);
                let (tb, eb, merge) = (
                    self.b.create_block(),
                    self.b.create_block(),
                    self.b.create_block(),
                );
                let result = self.b.append_block_param(merge, types::F64);
                self.b.ins().brif(c, tb, &[], eb, &[]);
                let before = self.valid.clone();
                self.b.switch_to_block(tb);
                let va = self.expr(a)?;
                let va = self.val(va);
                self.b.ins().jump(merge, &[BlockArg::Value(va)]);
                let after_a = std::mem::replace(&mut self.valid, before);
                self.b.switch_to_block(eb);
                let vb = self.expr(b)?;
                let vb = self.val(vb);
                self.b.ins().jump(merge, &[BlockArg::Value(vb)]);
                self.b.switch_to_block(merge);
                self.valid.retain(|k| after_a.contains(k));
                Op::V(result)
            }
            Expr::Runtime(f, args) => {
                let (name, n) = runtime_symbol(*f);
                if args.len() != n {
                    return Err(self
                        .sh
                        .err(format!("{f:?} takes {n} arguments, got {}", args.len())));
                }
                let mut vs = Vec::with_capacity(n + 2);
                for a in args {
                    let v = self.expr(a)?;
                    vs.push(self.val(v));
                }
                let rt = self
                    .b
                    .ins()
                    .load(self.sh.ptr, ro(), self.data, off::RUNTIME);
                vs.insert(0, rt);
                vs.insert(1, self.instance);
                let r = self.sh.call1(self.b, name, &vs);
                // The simulator's side of the call is outside what the cache can see.
                self.forget_memory();
                Op::V(r)
            }
        })
    }

    fn binary(&mut self, op: BinaryOp, a: Value, b: Value) -> Value {
        let cmp = |s: &mut Self, cc| {
            let c = s.b.ins().fcmp(cc, a, b);
            s.bool_to_f64(c)
        };
        match op {
            BinaryOp::Add => self.b.ins().fadd(a, b),
            BinaryOp::Sub => self.b.ins().fsub(a, b),
            BinaryOp::Mul => self.b.ins().fmul(a, b),
            BinaryOp::Div => self.b.ins().fdiv(a, b),
            BinaryOp::Pow => self.sh.call1(self.b, "pow", &[a, b]),
            BinaryOp::Lt => cmp(self, FloatCC::LessThan),
            BinaryOp::Le => cmp(self, FloatCC::LessThanOrEqual),
            BinaryOp::Gt => cmp(self, FloatCC::GreaterThan),
            BinaryOp::Ge => cmp(self, FloatCC::GreaterThanOrEqual),
            BinaryOp::Eq => cmp(self, FloatCC::Equal),
            BinaryOp::Ne => cmp(self, FloatCC::NotEqual),
            BinaryOp::And | BinaryOp::Or => {
                let ta = self.truth(a);
                let tb = self.truth(b);
                let c = if op == BinaryOp::And {
                    self.b.ins().band(ta, tb)
                } else {
                    self.b.ins().bor(ta, tb)
                };
                self.bool_to_f64(c)
            }
        }
    }

    fn math(&mut self, f: MathFn, args: &[Value]) -> Value {
        match f {
            MathFn::Sqrt => self.b.ins().sqrt(args[0]),
            MathFn::Fabs => self.b.ins().fabs(args[0]),
            MathFn::Floor => self.b.ins().floor(args[0]),
            MathFn::Ceil => self.b.ins().ceil(args[0]),
            _ => {
                let name = libm_symbol(f).unwrap();
                self.sh.call1(self.b, name, args)
            }
        }
    }
}

/// Folds a binary operation on constants exactly as compiled code computes it.
pub fn fold_binary(op: BinaryOp, x: f64, y: f64) -> f64 {
    let b = |c: bool| if c { 1.0 } else { 0.0 };
    match op {
        BinaryOp::Add => x + y,
        BinaryOp::Sub => x - y,
        BinaryOp::Mul => x * y,
        BinaryOp::Div => x / y,
        BinaryOp::Pow => fold_pow(x, y),
        BinaryOp::Lt => b(x < y),
        BinaryOp::Le => b(x <= y),
        BinaryOp::Gt => b(x > y),
        BinaryOp::Ge => b(x >= y),
        BinaryOp::Eq => b(x == y),
        BinaryOp::Ne => b(x != y),
        BinaryOp::And => b(x != 0.0 && y != 0.0),
        BinaryOp::Or => b(x != 0.0 || y != 0.0),
    }
}

/// Declares `n` f64 locals, all 0.0 (the IR's rule for each instance and each call).
pub fn zeroed_locals(b: &mut FunctionBuilder, n: usize, ty: Type) -> Vec<Variable> {
    let zero = if ty == types::F64 {
        b.ins().f64const(0.0)
    } else {
        let z = b.ins().f64const(0.0);
        b.ins().splat(ty, z)
    };
    (0..n)
        .map(|_| {
            let v = b.declare_var(ty);
            b.def_var(v, zero);
            v
        })
        .collect()
}

/// Re-zeroes existing locals (at the start of each instance).
pub fn rezero_locals(b: &mut FunctionBuilder, locals: &[Variable], ty: Type) {
    let z = b.ins().f64const(0.0);
    let zero = if ty == types::F64 {
        z
    } else {
        b.ins().splat(ty, z)
    };
    for &v in locals {
        b.def_var(v, zero);
    }
}

/// Number of locals a body refers to (at least `declared`), so malformed IR fails cleanly.
pub fn local_count(declared: usize, body: &[Stmt]) -> usize {
    let mut n = declared;
    let mut see = |p: &Place| {
        if let Place::Local(l) = p {
            n = n.max(*l as usize + 1);
        }
    };
    visit_stmts(body, &mut see);
    fn outs(body: &[Stmt], n: &mut usize) {
        for s in body {
            match s {
                Stmt::SolveDense { out, .. } => {
                    for &l in out {
                        *n = (*n).max(l as usize + 1);
                    }
                }
                Stmt::If {
                    then, otherwise, ..
                } => {
                    outs(then, n);
                    outs(otherwise, n);
                }
                Stmt::While { body, .. } => outs(body, n),
                _ => {}
            }
        }
    }
    outs(body, &mut n);
    n
}

/// Builds an IR function: `(data, instance, args…) -> f64`.
pub fn build_function(
    sh: &mut Shared,
    b: &mut FunctionBuilder,
    f: &IrFunction,
) -> Result<(), JitError> {
    let ptr = sh.ptr;
    let entry = b.create_block();
    b.append_block_param(entry, ptr);
    b.append_block_param(entry, types::I64);
    for _ in 0..f.params {
        b.append_block_param(entry, types::F64);
    }
    b.switch_to_block(entry);
    let params: Vec<Value> = b.block_params(entry).to_vec();
    let (data, instance) = (params[0], params[1]);
    let n = local_count(f.locals.len().max(f.params as usize), &f.body);
    let locals = zeroed_locals(b, n, types::F64);
    for (k, &p) in params[2..].iter().enumerate() {
        b.def_var(locals[k], p);
    }
    // Inlined callees use the caller's base pointers.
    let bases = Bases::load(b, ptr, data, &Uses::of_with_calls(sh.mech, &f.body));
    let ret_block = b.create_block();
    let mut s = Scalar::new(sh, b, data, instance, locals, bases, ret_block);
    s.stmts(&f.body)?;
    s.b.ins().jump(ret_block, &[]);
    s.b.switch_to_block(ret_block);
    let result = match f.result {
        Some(r) => {
            let var = s.local(r)?;
            s.b.use_var(var)
        }
        None => s.b.ins().f64const(0.0),
    };
    s.b.ins().return_(&[result]);
    b.seal_all_blocks();
    Ok(())
}

/// Whether a kernel runs once for `KernelData::instance` instead of looping.
pub fn single_instance(kind: KernelKind) -> bool {
    matches!(kind, KernelKind::NetReceive | KernelKind::NetReceiveInit)
}

/// Builds a kernel: `extern "C" fn(*mut KernelData)`. With `vector`, pairs of instances run through
/// the f64x2 emitter first and the scalar loop does the odd one left.
pub fn build_kernel(
    sh: &mut Shared,
    b: &mut FunctionBuilder,
    kind: KernelKind,
    k: &Kernel,
    vector: bool,
    has_fma: bool,
) -> Result<(), JitError> {
    let ptr = sh.ptr;
    let entry = b.create_block();
    b.append_block_param(entry, ptr);
    b.switch_to_block(entry);
    let data = b.block_params(entry)[0];
    let n = local_count(k.locals.len(), &k.body);
    // Both paths inline function calls, which use the kernel's base pointers.
    let uses = Uses::of_with_calls(sh.mech, &k.body);
    let bases = Bases::load(b, ptr, data, &uses);
    if single_instance(kind) {
        let instance = b.ins().load(types::I64, ro(), data, off::INSTANCE);
        let locals = zeroed_locals(b, n, types::F64);
        let ret_block = b.create_block();
        let mut s = Scalar::new(sh, b, data, instance, locals, bases, ret_block);
        s.stmts(&k.body)?;
        s.b.ins().jump(ret_block, &[]);
        b.switch_to_block(ret_block);
        b.ins().return_(&[]);
        b.seal_all_blocks();
        return Ok(());
    }
    let plan = if vector {
        Some(super::vector::plan(sh.mech, kind, k).map_err(|e| sh.err(e))?)
    } else {
        None
    };
    let count = b.ins().load(types::I64, ro(), data, off::COUNT);
    let zero = b.ins().iconst(types::I64, 0);
    // Loop-invariant libm calls of the f64x2 loop, computed once here with the scalar code (the
    // same libm call on the same arguments, so still bit-identical).
    let mut hoisted = Vec::new();
    if plan.is_some() {
        let exprs = super::vector::hoistable(sh.mech, &k.body);
        // Pure expressions never return; this block is never filled or reached.
        let unused = b.create_block();
        let mut s = Scalar::new(sh, b, data, zero, Vec::new(), bases.clone(), unused);
        for e in exprs {
            let v = s.expr(&e)?;
            let v = s.val(v);
            let v = s.b.ins().splat(types::F64X2, v);
            hoisted.push((e, v));
        }
    }
    // The plan's guards read only what the f64x2 code never writes (lane-uniform globals, t, dt,
    // celsius), so they are evaluated before the loop and again after each instance the scalar
    // code runs (which may write them: hh's table refresh), not before every pair.
    let guards = match &plan {
        Some(plan) if !plan.guards.is_empty() => {
            let var = b.declare_var(types::I8);
            let ok = guards_hold(sh, b, data, &bases, &plan.guards)?;
            b.def_var(var, ok);
            Some(var)
        }
        _ => None,
    };
    let locals = zeroed_locals(b, n, types::F64);
    let (header, body, next, exit) = (
        b.create_block(),
        b.create_block(),
        b.create_block(),
        b.create_block(),
    );
    // With a vector plan, each step first tries a pair of instances as f64x2 (`pick`).
    let pick = if plan.is_some() {
        b.create_block()
    } else {
        body
    };
    let i = b.append_block_param(header, types::I64);
    b.ins().jump(header, &[BlockArg::Value(zero)]);
    b.switch_to_block(header);
    let more = b.ins().icmp(IntCC::SignedLessThan, i, count);
    b.ins().brif(more, pick, &[], exit, &[]);
    if let Some(plan) = &plan {
        b.switch_to_block(pick);
        super::vector::build_pair_step(
            sh, b, k, plan, n, data, count, i, &bases, has_fma, body, header, &hoisted, guards,
        )?;
    }
    b.switch_to_block(body);
    rezero_locals(b, &locals, types::F64);
    let mut s = Scalar::new(sh, b, data, i, locals, bases.clone(), next);
    s.stmts(&k.body)?;
    s.b.ins().jump(next, &[]);
    b.switch_to_block(next);
    if let (Some(var), Some(plan)) = (guards, &plan) {
        let ok = guards_hold(sh, b, data, &bases, &plan.guards)?;
        b.def_var(var, ok);
    }
    let i1 = b.ins().iadd_imm_s(i, 1);
    b.ins().jump(header, &[BlockArg::Value(i1)]);
    b.switch_to_block(exit);
    b.ins().return_(&[]);
    b.seal_all_blocks();
    Ok(())
}

/// Whether every guard of an f64x2 plan has its wanted value (an i8), evaluated by the scalar code.
fn guards_hold(
    sh: &mut Shared,
    b: &mut FunctionBuilder,
    data: Value,
    bases: &Bases,
    guards: &[(Expr, bool)],
) -> Result<Value, JitError> {
    let zero = b.ins().iconst(types::I64, 0);
    // Guards read no locals and never return; this block is never filled or reached.
    let unused = b.create_block();
    let mut s = Scalar::new(sh, b, data, zero, Vec::new(), bases.clone(), unused);
    let mut ok = s.b.ins().iconst(types::I8, 1);
    for (cond, want) in guards {
        let c = s.expr(cond)?;
        let c = s.val(c);
        let zero = s.b.ins().f64const(0.0);
        let cc = if *want {
            FloatCC::NotEqual
        } else {
            FloatCC::Equal
        };
        let holds = s.b.ins().fcmp(cc, c, zero);
        ok = s.b.ins().band(ok, holds);
    }
    Ok(ok)
}

/// The failure codes as the IR numbers them (kept here so tests can name them).
pub fn fail_code_value(c: FailCode) -> f64 {
    c as u32 as f64
}
