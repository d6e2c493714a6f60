//! The f64x2 path: two instances per iteration, for kernels whose lanes cannot interfere.
//!
//! A kernel qualifies ([`plan`]) when it makes no runtime calls, has no loops or solves, and writes
//! only its locals, its columns and globals it writes before reading on every path (hh's `minf`…:
//! each lane keeps a private copy and the second lane's value is stored back, as sequential execution
//! would leave it). Node and ion arrays, which instances can share, are read (gathered) and written
//! only by accumulations `p = p ± e` (a `current` kernel's rhs, d, ion currents and conductances), each
//! place at most once and read nowhere else: `e` is computed for both lanes and the read-add-store
//! runs for lane 0's instance, then lane 1's, as the scalar loop would.
//! `if`s on lane-varying conditions run only the taken side, unmasked, when both lanes agree, and are
//! if-converted (both sides computed, results blended by a lane mask) for a pair that disagrees;
//! `Select`s are always if-converted. `if`s on lane-uniform conditions (globals the loop does not
//! write, t, dt, celsius) become real branches, or, when one branch cannot be vectorised (hh's table
//! construction), a guard checked before each pair (only where the enclosing uniform branches lead to
//! it) that sends the pair through the scalar code instead. FUNCTION calls are
//! inlined (non-recursive ones whose only `return` is the last statement); array reads with varying
//! indices are gathered lane by lane with the scalar path's bounds check (a failing lane records
//! `IndexOutOfRange` for its instance; with both lanes failing, lane 0's report comes first even if
//! sequential code would have reported something else in between). A run of assignments whose
//! array reads share indices that the run does not change (hh's rate tables at `i` and `i + 1`)
//! checks every index once per pair and, when all are in range, reads each element once with plain
//! loads; a pair with any index out of range runs the usual lane-by-lane checked code. libm calls other than `exp` run
//! per lane and `exp` uses [`super::math::vector_exp`], so everything but `exp` is bit-identical to
//! the scalar path. Kernels that accumulate into no node or ion place (state updates) run two
//! pairs per step, their statements interleaved ([`Vector::stmts_interleaved`]), so the core
//! overlaps the two pairs' long dependency chains; a remaining pair, then single instances, follow.
//! (Out-of-range reports of such a step come statement by statement, pair A's then pair B's.)

use super::JitError;
use super::codegen::{Bases, Op, Shared, mem, rezero_locals, ro, zeroed_locals};
use super::module::{fold_math, libm_symbol, math_arity};
use crate::mech::ir::{
    BinaryOp, Expr, FailCode, Function as IrFunction, Kernel, KernelKind, MathFn, Mechanism, Place,
    Stmt, UnaryOp,
};
use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{BlockArg, Endianness, InstBuilder, MemFlagsData, Value, types};
use cranelift_frontend::{FunctionBuilder, Variable};
use std::collections::{BTreeSet, HashMap};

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
    let x = const_eval(index)?;
    if x.is_nan() {
        // Out of range; left to the checked path, which reports it.
        return None;
    }
    let k = x as i64;
    (0..len as i64).contains(&k).then_some(k as u32)
}

/// How the f64x2 loop treats an `if` whose condition is the same for both lanes (it reads only
/// constants, t, dt, celsius and globals the vector code never writes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    /// Both branches qualify: a real branch on lane 0's condition.
    Branch,
    /// Only this branch qualifies: the loop checks the condition before each pair (a guard) and
    /// runs the pair through the scalar code when it has the other value.
    Assume(bool),
}

/// What the f64x2 loop of a kernel needs to know beyond the IR.
#[derive(Clone, Debug, Default)]
pub struct Plan {
    /// Lane-uniform `if`s, keyed by the statement's address in the IR.
    pub decisions: HashMap<usize, Decision>,
    /// Conditions checked before each pair, with the value they must have.
    pub guards: Vec<(Expr, bool)>,
    /// Globals the kernel writes (hh's `minf`, …): each lane keeps its own copy during the pair and
    /// the second lane's value is written back, as if the two instances had run one after the other.
    pub private: Vec<u32>,
    /// Whether the loop runs two pairs per step, interleaved: for kernels that accumulate into
    /// no node or ion place (state updates, whose long dependency chains the interleaving
    /// overlaps); a `current` kernel's lane-by-lane accumulations measured slower with it.
    pub two_pairs: bool,
}

/// Why a kernel cannot take the f64x2 path, or `Ok` when it can.
pub fn eligible(mech: &Mechanism, kind: KernelKind, k: &Kernel) -> Result<(), String> {
    plan(mech, kind, k).map(|_| ())
}

/// Plans the f64x2 loop of a kernel, or says why it cannot have one.
pub fn plan(mech: &Mechanism, kind: KernelKind, k: &Kernel) -> Result<Plan, String> {
    if super::codegen::single_instance(kind) {
        return Err("runs for one instance".into());
    }
    if matches!(
        kind,
        KernelKind::Init | KernelKind::BeforeInitial | KernelKind::AfterInitial
    ) {
        // Once per simulation: a second copy of the code would cost more compile time than it saves.
        return Err("runs once per simulation".into());
    }
    let mut check = Check {
        mech,
        masked: 0,
        stack: Vec::new(),
        path: Vec::new(),
        varying_ifs: 0,
        accumulated: Vec::new(),
        shared_reads: Vec::new(),
        st: State::default(),
        plan: Plan::default(),
    };
    check.stmts(&k.body, false)?;
    let st = std::mem::take(&mut check.st);
    // A private global must be written before it is read on every path (so no lane sees the other
    // lane's value, which sequential execution would show it), and be written on every path (so
    // the second lane's copy is the value the sequential loop leaves behind).
    for (g, definite) in &st.reads {
        if st.written.contains(g) && !definite {
            return Err(format!(
                "reads global {} before writing it",
                mech.globals[*g as usize].name
            ));
        }
    }
    for g in &st.written {
        if !st.definite.contains(g) {
            return Err(format!(
                "writes global {} on some paths only",
                mech.globals[*g as usize].name
            ));
        }
        if st.uniform_reads.contains(g) {
            return Err(format!(
                "branches on global {}, which it writes",
                mech.globals[*g as usize].name
            ));
        }
    }
    for p in &check.accumulated {
        if check.shared_reads.contains(p) {
            return Err(format!("reads {p:?} besides accumulating into it"));
        }
    }
    let mut plan = check.plan;
    plan.private = st.written.into_iter().collect();
    plan.two_pairs = check.accumulated.is_empty();
    Ok(plan)
}

/// The part of the analysis that depends on the path taken.
#[derive(Clone, Default)]
struct State {
    /// Globals written by code the f64x2 loop runs.
    written: BTreeSet<u32>,
    /// Globals written on every path so far.
    definite: BTreeSet<u32>,
    /// Every global read, and whether it was certainly written before.
    reads: Vec<(u32, bool)>,
    /// Globals lane-uniform conditions read.
    uniform_reads: BTreeSet<u32>,
}

struct Check<'m> {
    mech: &'m Mechanism,
    /// Depth of if-converted `Select`s around the code being analysed.
    masked: u32,
    /// Functions being inlined (to refuse recursion).
    stack: Vec<u32>,
    /// The lane-uniform `if` branches around the code being analysed: condition, and whether it is
    /// the `then` side.
    path: Vec<(Expr, bool)>,
    /// Depth of lane-varying `if`s around the code being analysed.
    varying_ifs: u32,
    /// Node and ion places the kernel accumulates into (`rhs = rhs - i`), once each.
    accumulated: Vec<Place>,
    /// Node and ion places the kernel reads other than in those accumulations.
    shared_reads: Vec<Place>,
    st: State,
    plan: Plan,
}

/// Whether an expression is the same for both lanes; collects the globals it reads.
fn uniform(e: &Expr, globals: &mut BTreeSet<u32>) -> bool {
    match e {
        Expr::Const(_) => true,
        Expr::Load(Place::Time | Place::Dt | Place::Celsius) => true,
        Expr::Load(Place::Global(g)) => {
            globals.insert(*g);
            true
        }
        Expr::Unary(_, a) => uniform(a, globals),
        Expr::Binary(_, a, b) => uniform(a, globals) && uniform(b, globals),
        Expr::Math(_, args) => args.iter().all(|a| uniform(a, globals)),
        _ => false,
    }
}

impl Check<'_> {
    /// Analyses a branch on a copy of the state; returns the branch's outcome and end state.
    fn branch(&mut self, body: &[Stmt]) -> (Result<(), String>, State, Plan) {
        let saved_st = self.st.clone();
        let saved_plan = self.plan.clone();
        let r = self.stmts(body, false);
        let st = std::mem::replace(&mut self.st, saved_st);
        let plan = std::mem::replace(&mut self.plan, saved_plan);
        (r, st, plan)
    }

    /// The guard "`cond` is `want`" for an `if` inside lane-uniform branches: it only has to hold
    /// when those branches are taken (hh's table refresh check matters only with usetable on).
    fn guard_on_path(&self, cond: &Expr, want: bool) -> (Expr, bool) {
        if self.path.is_empty() {
            return (cond.clone(), want);
        }
        let zero = || Box::new(Expr::Const(0.0));
        let holds = |c: &Expr, want: bool| {
            if want {
                Expr::Binary(BinaryOp::Ne, Box::new(c.clone()), zero())
            } else {
                Expr::Unary(UnaryOp::Not, Box::new(c.clone()))
            }
        };
        let mut g = holds(cond, want);
        for (c, side) in self.path.iter().rev() {
            // Off this path (the enclosing condition has the other value) the guard holds.
            g = Expr::Binary(BinaryOp::Or, Box::new(holds(c, !side)), Box::new(g));
        }
        (g, true)
    }

    fn join(&mut self, a: State, b: State) {
        self.st.written = a.written.union(&b.written).copied().collect();
        self.st.definite = a.definite.intersection(&b.definite).copied().collect();
        self.st.reads = a.reads;
        self.st.reads.extend(b.reads);
        self.st.uniform_reads = a.uniform_reads.union(&b.uniform_reads).copied().collect();
    }

    fn stmts(&mut self, body: &[Stmt], in_function: bool) -> Result<(), String> {
        for (n, s) in body.iter().enumerate() {
            match s {
                Stmt::Assign(p, e) => {
                    if let Some(added) = accumulation(p, e) {
                        // Lane by lane at the store, so instances sharing a node add up in order.
                        if self.varying_ifs > 0 || self.masked > 0 {
                            return Err(format!(
                                "accumulates into {p:?} under a lane-varying condition"
                            ));
                        }
                        if self.accumulated.contains(p) {
                            return Err(format!("accumulates into {p:?} twice"));
                        }
                        self.accumulated.push(p.clone());
                        self.expr(added)?;
                        continue;
                    }
                    self.expr(e)?;
                    self.store(p)?;
                }
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    let mut globals = BTreeSet::new();
                    let is_uniform = uniform(cond, &mut globals);
                    self.expr(cond)?;
                    if is_uniform {
                        self.path.push((cond.clone(), true));
                    } else {
                        self.varying_ifs += 1;
                    }
                    let (rt, st_t, plan_t) = self.branch(then);
                    if is_uniform {
                        self.path.last_mut().unwrap().1 = false;
                    }
                    let (re, st_e, plan_e) = self.branch(otherwise);
                    if is_uniform {
                        self.path.pop();
                    } else {
                        self.varying_ifs -= 1;
                    }
                    let key = s as *const Stmt as usize;
                    match (rt, re) {
                        (Ok(()), Ok(())) => {
                            merge_plans(&mut self.plan, plan_t, plan_e);
                            self.join(st_t, st_e);
                            if is_uniform {
                                self.plan.decisions.insert(key, Decision::Branch);
                                self.st.uniform_reads.extend(globals);
                            }
                        }
                        (rt, re) if is_uniform && (rt.is_ok() || re.is_ok()) => {
                            let take_then = rt.is_ok();
                            let (st, plan) = if take_then {
                                (st_t, plan_t)
                            } else {
                                (st_e, plan_e)
                            };
                            self.plan = plan;
                            self.st = st;
                            self.plan.decisions.insert(key, Decision::Assume(take_then));
                            let guard = self.guard_on_path(cond, take_then);
                            self.plan.guards.push(guard);
                            self.st.uniform_reads.extend(globals);
                        }
                        (Err(e), _) | (_, Err(e)) => return Err(e),
                    }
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
            Place::Global(g) => {
                self.st.written.insert(*g);
                self.st.definite.insert(*g);
                Ok(())
            }
            Place::GlobalIndexed { base, index, len } if const_index(index, *len).is_some() => {
                let g = base + const_index(index, *len).unwrap();
                self.st.written.insert(g);
                self.st.definite.insert(g);
                Ok(())
            }
            _ => Err(format!(
                "writes {p:?}, which instances may share or which needs a checked index"
            )),
        }
    }

    fn read_global(&mut self, g: u32) {
        let definite = self.st.definite.contains(&g);
        self.st.reads.push((g, definite));
    }

    fn load(&mut self, p: &Place) -> Result<(), String> {
        if matches!(p, Place::Node(_) | Place::Ion { .. }) {
            self.shared_reads.push(p.clone());
        }
        match p {
            Place::Local(_)
            | Place::Column(_)
            | Place::Node(_)
            | Place::Ion { .. }
            | Place::Pointer(_)
            | Place::Time
            | Place::Dt
            | Place::Celsius => Ok(()),
            Place::Global(g) => {
                self.read_global(*g);
                Ok(())
            }
            // A lane-varying index costs two checked scalar loads; inside an if-converted `Select`
            // both sides pay them (slower than scalar code), so not there. (Lane-varying `if`
            // statements run only the taken side when both lanes agree, so they do not count.)
            Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. }
                if self.masked > 0
                    && !matches!(p, Place::ColumnIndexed { index, len, .. } | Place::GlobalIndexed { index, len, .. } if const_index(index, *len).is_some()) =>
            {
                Err("indexes an array by a lane-varying value inside a lane-varying branch".into())
            }
            Place::ColumnIndexed { index, len, .. } => match const_index(index, *len) {
                Some(_) => Ok(()),
                None => self.expr(index),
            },
            Place::GlobalIndexed { base, index, len } => match const_index(index, *len) {
                Some(k) => {
                    self.read_global(base + k);
                    Ok(())
                }
                None => {
                    // A lane-varying index may reach any element: none of them may be private.
                    for g in *base..base + len {
                        self.st.reads.push((g, false));
                    }
                    self.expr(index)
                }
            },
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
                // Both sides run (if-converted); writes inside them are not certain.
                let saved = self.st.definite.clone();
                self.masked += 1;
                let r = self.expr(a).and_then(|()| {
                    self.st.definite = saved.clone();
                    self.expr(b)
                });
                self.masked -= 1;
                self.st.definite = saved;
                r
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

/// `p = p + e` or `p = p - e` into a node or ion place (a current or conductance accumulated by
/// `current`): the added expression `e`.
fn accumulation<'e>(p: &Place, e: &'e Expr) -> Option<&'e Expr> {
    if !matches!(p, Place::Node(_) | Place::Ion { .. }) {
        return None;
    }
    match e {
        Expr::Binary(BinaryOp::Add | BinaryOp::Sub, a, added) if matches!(&**a, Expr::Load(q) if q == p) => {
            Some(added)
        }
        _ => None,
    }
}

/// A table run at the start of `body`: the longest prefix of assignments (no calls, selects or
/// runtime calls) whose non-constant array indices read only locals, globals, columns, t, dt and
/// celsius that no assignment of the prefix writes, so each index has one value over the run.
/// Returns the prefix length (0 when it holds fewer than two such reads: no gain) and the distinct
/// (index expression, array length) pairs. hh's table lookup: six tables read at `i` and `i + 1`.
fn table_run(body: &[Stmt]) -> (usize, Vec<(Expr, u32)>) {
    let mut groups: Vec<(Expr, u32)> = Vec::new();
    let mut deps: Vec<Place> = Vec::new();
    let mut written: Vec<Place> = Vec::new();
    let mut reads = 0;
    let (mut n, mut last_read) = (0, 0);
    for s in body {
        let Stmt::Assign(target, e) = s else { break };
        let mut found = Vec::new();
        if !indexed_reads(e, &mut found) {
            break;
        }
        if n == 0 && found.is_empty() {
            // A run starts at an array read (which also keeps the scans short).
            break;
        }
        let mut new_deps = Vec::new();
        if !found
            .iter()
            .all(|(index, _)| index_deps(index, &mut new_deps))
        {
            break;
        }
        if new_deps.iter().any(|d| written.contains(d)) {
            break;
        }
        deps.extend(new_deps);
        // Writing an index's input (even after this statement's reads) ends the run before it.
        let wrote = match target {
            Place::GlobalIndexed { base, len, index }
            | Place::ColumnIndexed { base, len, index } => match const_index(index, *len) {
                Some(k) if matches!(target, Place::GlobalIndexed { .. }) => Place::Global(base + k),
                Some(k) => Place::Column(base + k),
                None => break,
            },
            Place::Local(_)
            | Place::Global(_)
            | Place::Column(_)
            | Place::Node(_)
            | Place::Ion { .. } => target.clone(),
            _ => break,
        };
        if deps.contains(&wrote) {
            break;
        }
        written.push(wrote);
        n += 1;
        if !found.is_empty() {
            // Trailing statements without array reads stay outside (no code to duplicate).
            last_read = n;
        }
        for (index, len) in found {
            reads += 1;
            if !groups.iter().any(|(e, l)| *l == len && *e == index) {
                groups.push((index, len));
            }
        }
    }
    if reads < 2 {
        (0, Vec::new())
    } else {
        (last_read, groups)
    }
}

/// Collects the (index, length) of the non-constant array reads of `e`; false when `e` has a call,
/// select or runtime call (statements, masks or effects a table run does not reason about).
fn indexed_reads(e: &Expr, out: &mut Vec<(Expr, u32)>) -> bool {
    match e {
        Expr::Const(_) => true,
        Expr::Load(
            Place::ColumnIndexed { len, index, .. } | Place::GlobalIndexed { len, index, .. },
        ) => {
            if const_index(index, *len).is_none() {
                out.push(((**index).clone(), *len));
            }
            true
        }
        Expr::Load(_) => true,
        Expr::Unary(_, a) => indexed_reads(a, out),
        Expr::Binary(_, a, b) => indexed_reads(a, out) && indexed_reads(b, out),
        Expr::Math(_, args) => args.iter().all(|a| indexed_reads(a, out)),
        Expr::Call(..) | Expr::Select(..) | Expr::Runtime(..) => false,
    }
}

/// The places an array index reads; false when it reads anything but locals, globals, columns, t,
/// dt and celsius, or has a call, select or array read of its own.
fn index_deps(e: &Expr, out: &mut Vec<Place>) -> bool {
    match e {
        Expr::Const(_) => true,
        Expr::Load(p @ (Place::Local(_) | Place::Global(_) | Place::Column(_))) => {
            out.push(p.clone());
            true
        }
        Expr::Load(Place::Time | Place::Dt | Place::Celsius) => true,
        Expr::Load(_) => false,
        Expr::Unary(_, a) => index_deps(a, out),
        Expr::Binary(_, a, b) => index_deps(a, out) && index_deps(b, out),
        Expr::Math(_, args) => args.iter().all(|a| index_deps(a, out)),
        Expr::Call(..) | Expr::Select(..) | Expr::Runtime(..) => false,
    }
}

fn merge_plans(into: &mut Plan, a: Plan, b: Plan) {
    // Both branch plans started from `into`; keep everything either added.
    for p in [a, b] {
        into.decisions.extend(p.decisions);
        for g in p.guards {
            if !into.guards.contains(&g) {
                into.guards.push(g);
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
    plan: &'s Plan,
    /// The lanes' copies of the private globals.
    private: HashMap<u32, Variable>,
    /// Loop-invariant libm calls computed once before the loop (splatted).
    hoisted: &'s [(Expr, Value)],
    /// Inside the fast copy of a table run ([`table_run`]): the array indices (index expression,
    /// array length) already checked in range for both lanes, with the lanes' integer indices.
    proven: Vec<(Expr, u32, [Value; 2])>,
    /// Global-array reads done in the fast copy of a table run (base, index expression): the
    /// vector path keeps written globals in variables, so these memory reads cannot change.
    table_loads: Vec<(u32, Expr, Value)>,
    /// Emitting a table run's statements (either copy): no nested run.
    in_run: bool,
    /// The fast copy's element addresses `globals + 8 k` by lane index `k`.
    proven_at: Vec<(Value, Value)>,
}

/// One pair's share of the emitter state: what differs between the two pairs of a quad step.
struct PairState {
    i: Value,
    locals: Vec<Variable>,
    private: HashMap<u32, Variable>,
    proven: Vec<(Expr, u32, [Value; 2])>,
    table_loads: Vec<(u32, Expr, Value)>,
    proven_at: Vec<(Value, Value)>,
}

/// Emits one step of the kernel loop for instance `i`: when four instances fit and the plan's
/// guards hold, instances i..i+4 run as two interleaved f64x2 pairs ([`Vector::stmts_interleaved`])
/// and the loop continues at i+4; otherwise, when a pair fits, instances i and i+1 run as f64x2 and
/// the loop continues at i+2; otherwise control goes to `scalar_body`, which runs instance i alone.
#[allow(clippy::too_many_arguments)]
pub fn build_pair_step(
    sh: &mut Shared,
    b: &mut FunctionBuilder,
    k: &Kernel,
    plan: &Plan,
    n_locals: usize,
    data: Value,
    count: Value,
    i: Value,
    bases: &Bases,
    fma: bool,
    scalar_body: cranelift_codegen::ir::Block,
    header: cranelift_codegen::ir::Block,
    hoisted: &[(Expr, Value)],
    guards_hold: Option<Variable>,
) -> Result<(), JitError> {
    let locals = zeroed_locals(b, n_locals, types::F64X2);
    let mut v = Vector {
        sh,
        b,
        data,
        i,
        bases,
        locals,
        fma,
        plan,
        private: HashMap::new(),
        hoisted,
        proven: Vec::new(),
        table_loads: Vec::new(),
        in_run: false,
        proven_at: Vec::new(),
    };
    // Two pairs per step: each pair runs exactly the code of the single-pair step below (so the
    // lanes' results are the same bit for bit), but the statements of the two pairs alternate, so
    // that the out-of-order core overlaps their long dependency chains (interpolation, 1/tau,
    // exp, division) instead of waiting on one pair's chain at a time.
    if plan.two_pairs {
        let locals_b = zeroed_locals(v.b, n_locals, types::F64X2);
        let i4 = v.b.ins().iadd_imm_s(i, 4);
        let fits = v.b.ins().icmp(IntCC::SignedLessThanOrEqual, i4, count);
        let (quad, pair_step) = (v.b.create_block(), v.b.create_block());
        let ok = v.pair_guards(fits, guards_hold)?;
        v.b.ins().brif(ok, quad, &[], pair_step, &[]);
        v.b.switch_to_block(quad);
        let i_b = v.b.ins().iadd_imm_s(i, 2);
        let mut other = PairState {
            i: i_b,
            locals: locals_b,
            private: HashMap::new(),
            proven: Vec::new(),
            table_loads: Vec::new(),
            proven_at: Vec::new(),
        };
        rezero_locals(v.b, &v.locals, types::F64X2);
        rezero_locals(v.b, &other.locals, types::F64X2);
        v.load_private();
        v.swap_pair(&mut other);
        v.load_private();
        v.swap_pair(&mut other);
        v.stmts_interleaved(&k.body, &mut other)?;
        // The second pair ran last: its private values are what the globals hold afterwards.
        v.swap_pair(&mut other);
        v.store_private();
        v.swap_pair(&mut other);
        v.b.ins().jump(header, &[BlockArg::Value(i4)]);

        v.b.switch_to_block(pair_step);
        v.private.clear();
    }
    // One pair.
    let i2 = v.b.ins().iadd_imm_s(i, 2);
    let fits = v.b.ins().icmp(IntCC::SignedLessThanOrEqual, i2, count);
    let body = v.b.create_block();
    let ok = v.pair_guards(fits, guards_hold)?;
    v.b.ins().brif(ok, body, &[], scalar_body, &[]);
    v.b.switch_to_block(body);
    rezero_locals(v.b, &v.locals, types::F64X2);
    v.load_private();
    v.stmts(&k.body, None)?;
    // The second instance ran last: its private values are what the globals hold afterwards.
    v.store_private();
    v.b.ins().jump(header, &[BlockArg::Value(i2)]);
    Ok(())
}

impl Vector<'_, '_, '_> {
    /// `fits` and the plan's guards: whether the next pair (or pairs) may run as f64x2.
    fn pair_guards(
        &mut self,
        fits: Value,
        guards_hold: Option<Variable>,
    ) -> Result<Value, JitError> {
        let mut ok = fits;
        if let Some(var) = guards_hold {
            // The plan's guards, evaluated by the caller where their inputs may have changed.
            let holds = self.b.use_var(var);
            ok = self.b.ins().band(ok, holds);
            return Ok(ok);
        }
        let plan = self.plan;
        for (cond, want) in &plan.guards {
            let c = self.expr(cond, None)?;
            let c = self.val(c);
            let c0 = self.b.ins().extractlane(c, 0);
            let zero = self.b.ins().f64const(0.0);
            let cc = if *want {
                FloatCC::NotEqual
            } else {
                FloatCC::Equal
            };
            let holds = self.b.ins().fcmp(cc, c0, zero);
            ok = self.b.ins().band(ok, holds);
        }
        Ok(ok)
    }

    /// The current pair's copies of the private globals, from the globals.
    fn load_private(&mut self) {
        let globals = self.bases.globals;
        for &g in &self.plan.private {
            let var = self.b.declare_var(types::F64X2);
            let x = self.load_scalar_splat(globals.unwrap(), g as i32 * 8);
            self.b.def_var(var, x);
            self.private.insert(g, var);
        }
    }

    /// The current pair's second lane's private values, back into the globals.
    fn store_private(&mut self) {
        let globals = self.bases.globals;
        for &g in &self.plan.private {
            let x = self.b.use_var(self.private[&g]);
            let x1 = self.b.ins().extractlane(x, 1);
            self.b
                .ins()
                .store(mem(), x1, globals.unwrap(), g as i32 * 8);
        }
    }

    /// Makes `other` the pair being emitted (and the current one `other`).
    fn swap_pair(&mut self, other: &mut PairState) {
        std::mem::swap(&mut self.i, &mut other.i);
        std::mem::swap(&mut self.locals, &mut other.locals);
        std::mem::swap(&mut self.private, &mut other.private);
        std::mem::swap(&mut self.proven, &mut other.proven);
        std::mem::swap(&mut self.table_loads, &mut other.table_loads);
        std::mem::swap(&mut self.proven_at, &mut other.proven_at);
    }

    /// The kernel body for two pairs, the current one (A, instances i, i+1) and `other` (B,
    /// i+2, i+3): each top-level statement (or table run) is emitted for A, then for B. Each pair
    /// runs the single-pair code, so its lanes compute what they would alone; the pairs' locals
    /// and private globals are their own. (Only kernels without node or ion accumulations take
    /// this path, [`Plan::two_pairs`]; with them, doing each accumulation for A's instances and
    /// then B's would still keep every place's writes in sequential order, as a place is
    /// accumulated into once and read nowhere else.)
    fn stmts_interleaved(&mut self, body: &[Stmt], other: &mut PairState) -> Result<(), JitError> {
        let mut at = 0;
        while at < body.len() {
            let (n, groups) = table_run(&body[at..]);
            for _pair in 0..2 {
                if n > 0 {
                    self.emit_table_run(&body[at..at + n], &groups)?;
                } else {
                    self.stmt(&body[at], None)?;
                }
                self.swap_pair(other);
            }
            at += n.max(1);
        }
        Ok(())
    }

    fn splat(&mut self, k: f64) -> Value {
        super::math::splat(self.b, k)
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

    /// The lane mask of a condition. Comparisons, and `&&`, `||`, `!` of conditions, give their
    /// masks directly; the general route, the value (1.0 or 0.0 for a comparison) compared with 0,
    /// gives the same lanes at several times the instructions. Operands are evaluated in the same
    /// order as by [`Vector::expr`].
    fn condition(&mut self, e: &Expr, mask: Option<Value>) -> Result<Value, JitError> {
        let compare = |op| match op {
            BinaryOp::Lt => Some(FloatCC::LessThan),
            BinaryOp::Le => Some(FloatCC::LessThanOrEqual),
            BinaryOp::Gt => Some(FloatCC::GreaterThan),
            BinaryOp::Ge => Some(FloatCC::GreaterThanOrEqual),
            BinaryOp::Eq => Some(FloatCC::Equal),
            BinaryOp::Ne => Some(FloatCC::NotEqual),
            _ => None,
        };
        let general = const_eval(e).is_some() || self.hoisted.iter().any(|(h, _)| h == e);
        match e {
            Expr::Binary(op, a, b) if !general && compare(*op).is_some() => {
                let a = self.expr(a, mask)?;
                let b = self.expr(b, mask)?;
                let (a, b) = (self.val(a), self.val(b));
                Ok(self.b.ins().fcmp(compare(*op).unwrap(), a, b))
            }
            Expr::Binary(op @ (BinaryOp::And | BinaryOp::Or), a, b) if !general => {
                let ma = self.condition(a, mask)?;
                let mb = self.condition(b, mask)?;
                Ok(if *op == BinaryOp::And {
                    self.b.ins().band(ma, mb)
                } else {
                    self.b.ins().bor(ma, mb)
                })
            }
            Expr::Unary(UnaryOp::Not, a) if !general => {
                let m = self.condition(a, mask)?;
                Ok(self.b.ins().bnot(m))
            }
            _ => {
                let v = self.expr(e, mask)?;
                let v = self.val(v);
                Ok(self.truth(v))
            }
        }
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
        let mut at = 0;
        while at < body.len() {
            if mask.is_none() && !self.in_run {
                let (n, groups) = table_run(&body[at..]);
                if n > 0 {
                    self.emit_table_run(&body[at..at + n], &groups)?;
                    at += n;
                    continue;
                }
            }
            self.stmt(&body[at], mask)?;
            at += 1;
        }
        Ok(())
    }

    /// One statement (no table run starts at it).
    fn stmt(&mut self, s: &Stmt, mask: Option<Value>) -> Result<(), JitError> {
        match s {
            Stmt::Assign(p, e) => {
                if let (Some(added), Expr::Binary(op, _, _)) = (accumulation(p, e), e) {
                    let v = self.expr(added, mask)?;
                    let v = self.val(v);
                    self.accumulate(p, *op, v)?;
                    return Ok(());
                }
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
                match self.plan.decisions.get(&(s as *const Stmt as usize)) {
                    Some(Decision::Assume(take_then)) => {
                        // The guard checked before the pair: the other branch cannot run.
                        self.stmts(if *take_then { then } else { otherwise }, mask)?;
                        return Ok(());
                    }
                    Some(Decision::Branch) => {
                        // Both lanes have the same condition: lane 0 decides.
                        let m = self.condition(cond, mask)?;
                        let m0 = self.b.ins().extractlane(m, 0);
                        let t = self.b.ins().icmp_imm_s(IntCC::NotEqual, m0, 0);
                        let (tb, eb, merge) = (
                            self.b.create_block(),
                            self.b.create_block(),
                            self.b.create_block(),
                        );
                        self.b.ins().brif(t, tb, &[], eb, &[]);
                        self.b.switch_to_block(tb);
                        self.stmts(then, mask)?;
                        self.b.ins().jump(merge, &[]);
                        self.b.switch_to_block(eb);
                        self.stmts(otherwise, mask)?;
                        self.b.ins().jump(merge, &[]);
                        self.b.switch_to_block(merge);
                        return Ok(());
                    }
                    None => {}
                }
                if let Some(k) = const_eval(cond) {
                    self.stmts(if k != 0.0 { then } else { otherwise }, mask)?;
                    return Ok(());
                }
                let t = self.condition(cond, mask)?;
                let merge = match mask {
                    Some(_) => None,
                    None => {
                        // Both lanes usually agree: then only the taken side runs, unmasked
                        // (what the scalar code does); the if-converted form below is for
                        // pairs that disagree.
                        let (all_then, check_else, all_else, mixed, merge) = (
                            self.b.create_block(),
                            self.b.create_block(),
                            self.b.create_block(),
                            self.b.create_block(),
                            self.b.create_block(),
                        );
                        let all = self.b.ins().vall_true(t);
                        self.b.ins().brif(all, all_then, &[], check_else, &[]);
                        self.b.switch_to_block(all_then);
                        self.stmts(then, None)?;
                        self.b.ins().jump(merge, &[]);
                        self.b.switch_to_block(check_else);
                        let any = self.b.ins().vany_true(t);
                        self.b.ins().brif(any, mixed, &[], all_else, &[]);
                        self.b.switch_to_block(all_else);
                        self.stmts(otherwise, None)?;
                        self.b.ins().jump(merge, &[]);
                        self.b.switch_to_block(mixed);
                        self.b.set_cold_block(mixed);
                        Some(merge)
                    }
                };
                let m_then = self.and_mask(mask, t);
                let not_t = self.b.ins().bnot(t);
                let m_else = self.and_mask(mask, not_t);
                self.stmts(then, Some(m_then))?;
                self.stmts(otherwise, Some(m_else))?;
                if let Some(merge) = merge {
                    self.b.ins().jump(merge, &[]);
                    self.b.switch_to_block(merge);
                }
            }
            // The last statement of an inlined function (eligibility refused every other).
            Stmt::Return => {}
            Stmt::While { .. } | Stmt::SolveDense { .. } => {
                return Err(self.sh.err("a loop or solve reached the f64x2 path"));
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
            Place::Global(_) | Place::GlobalIndexed { .. } => {
                let g = match p {
                    Place::Global(g) => *g,
                    Place::GlobalIndexed { base, len, index } => {
                        base + const_index(index, *len).unwrap()
                    }
                    _ => unreachable!(),
                };
                let var = self.private[&g];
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

    /// The address of a node or ion place for instance `i` (i64).
    fn shared_address(&mut self, p: &Place, i: Value) -> Result<Value, JitError> {
        let (index, base) = match p {
            Place::Node(f) => (
                self.bases.node_index.unwrap(),
                self.bases.node_fields[&(*f as u8)],
            ),
            Place::Ion { slot, field } => (
                self.bases.ion_index[slot],
                self.bases.ion_fields[&(*slot, *field as u32)],
            ),
            _ => return Err(self.sh.err(format!("f64x2 accumulation into {p:?}"))),
        };
        let o = self.b.ins().ishl_imm_u(i, 2);
        let at = self.b.ins().iadd(index, o);
        let k = self.b.ins().uload32(mem(), at, 0);
        let k8 = self.b.ins().ishl_imm_u(k, 3);
        Ok(self.b.ins().iadd(base, k8))
    }

    /// `p = p op v` for lane 0's instance, then lane 1's: what the scalar loop does, so instances
    /// on the same node accumulate in order and bit for bit.
    fn accumulate(&mut self, p: &Place, op: BinaryOp, v: Value) -> Result<(), JitError> {
        for lane in 0..2u8 {
            let i = self.b.ins().iadd_imm_s(self.i, lane as i64);
            let at = self.shared_address(p, i)?;
            let old = self.b.ins().load(types::F64, mem(), at, 0);
            let x = self.b.ins().extractlane(v, lane);
            let new = if op == BinaryOp::Add {
                self.b.ins().fadd(old, x)
            } else {
                self.b.ins().fsub(old, x)
            };
            self.b.ins().store(mem(), new, at, 0);
        }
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

    /// The address of array element `k` (i64) for instance `i + lane`.
    fn element_address(&mut self, base: u32, column: bool, k: Value, lane: u8) -> Value {
        let slot = self.b.ins().iadd_imm_s(k, base as i64);
        let slot8 = self.b.ins().ishl_imm_u(slot, 3);
        if column {
            let table = self.bases.columns_table.unwrap();
            let at = self.b.ins().iadd(table, slot8);
            let col = self.b.ins().load(self.sh.ptr, ro(), at, 0);
            let inst = self.b.ins().iadd_imm_s(self.i, lane as i64);
            let o = self.b.ins().ishl_imm_u(inst, 3);
            self.b.ins().iadd(col, o)
        } else {
            self.b.ins().iadd(self.bases.globals.unwrap(), slot8)
        }
    }

    /// A run of assignments whose array reads all have indices fixed over the run ([`table_run`]):
    /// one branch on every index being in range for both lanes (the usual case) to a copy with
    /// plain loads, each global element read once; otherwise (cold) the statements as usual, with
    /// their lane-by-lane checks and reports in order.
    fn emit_table_run(&mut self, run: &[Stmt], groups: &[(Expr, u32)]) -> Result<(), JitError> {
        let mut ok = None;
        let mut proven = Vec::with_capacity(groups.len());
        for (index, len) in groups {
            let x = self.expr(index, None)?;
            let x = self.val(x);
            // The scalar path's index is x truncated toward zero, in range when 0 <= k < len:
            // exactly when -1 < x < len (NaN is neither). Both lanes are checked with two compares,
            // and k comes out of trunc(x) + 2^52, whose low mantissa bits are k (0 <= k < 2^31), in
            // place of a saturating conversion and its fix-ups per lane.
            let (above, below) = (self.splat(-1.0), self.splat(*len as f64));
            let gt = self.b.ins().fcmp(FloatCC::GreaterThan, x, above);
            let lt = self.b.ins().fcmp(FloatCC::LessThan, x, below);
            let in_range = self.b.ins().band(gt, lt);
            ok = Some(match ok {
                Some(o) => self.b.ins().band(o, in_range),
                None => in_range,
            });
            let whole = self.b.ins().trunc(x);
            let two52 = self.splat(4503599627370496.0);
            let shifted = self.b.ins().fadd(whole, two52);
            let bits = self.b.ins().bitcast(types::I64X2, lanes_le(), shifted);
            let offset = self
                .b
                .ins()
                .iconst(types::I64, 4503599627370496.0f64.to_bits() as i64);
            let offset = self.b.ins().splat(types::I64X2, offset);
            let k = self.b.ins().isub(bits, offset);
            let ks = [
                self.b.ins().extractlane(k, 0),
                self.b.ins().extractlane(k, 1),
            ];
            proven.push((index.clone(), *len, ks));
        }
        let ok = ok.map(|m| self.b.ins().vall_true(m));
        let (fast, slow, merge) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        self.b.ins().brif(ok.unwrap(), fast, &[], slow, &[]);
        self.in_run = true;
        self.b.switch_to_block(fast);
        self.proven = proven;
        let r = self.stmts(run, None);
        self.proven.clear();
        self.table_loads.clear();
        self.proven_at.clear();
        r?;
        self.b.ins().jump(merge, &[]);
        self.b.switch_to_block(slow);
        self.b.set_cold_block(slow);
        self.stmts(run, None)?;
        self.b.ins().jump(merge, &[]);
        self.in_run = false;
        self.b.switch_to_block(merge);
        Ok(())
    }

    /// An array read whose index the enclosing table run proved in range: plain loads.
    fn proven_gather(&mut self, base: u32, len: u32, index: &Expr, column: bool) -> Option<Value> {
        let ks = self
            .proven
            .iter()
            .find(|(e, l, _)| *l == len && e == index)?
            .2;
        if !column
            && let Some((_, _, v)) = self
                .table_loads
                .iter()
                .find(|(b, e, _)| *b == base && e == index)
        {
            return Some(*v);
        }
        let mut vs = [ks[0]; 2];
        for (lane, v) in vs.iter_mut().enumerate() {
            *v = if column {
                let at = self.element_address(base, column, ks[lane], lane as u8);
                self.b.ins().load(types::F64, mem(), at, 0)
            } else {
                // `at` is the lane's element `k` of the globals; the array's base is the offset.
                let at = self.proven_global_at(ks[lane]);
                self.b.ins().load(types::F64, mem(), at, base as i32 * 8)
            };
        }
        let v = self.b.ins().splat(types::F64X2, vs[0]);
        let v = self.b.ins().insertlane(v, vs[1], 1);
        if !column {
            self.table_loads.push((base, index.clone(), v));
        }
        Some(v)
    }

    /// `globals + 8 k` for a proven lane index `k`, computed once per table run and shared by
    /// every array read at that index (each adds its base as a constant offset).
    fn proven_global_at(&mut self, k: Value) -> Value {
        if let Some((_, at)) = self.proven_at.iter().find(|(kk, _)| *kk == k) {
            return *at;
        }
        let k8 = self.b.ins().ishl_imm_u(k, 3);
        let at = self.b.ins().iadd(self.bases.globals.unwrap(), k8);
        self.proven_at.push((k, at));
        at
    }

    /// [`Self::checked_gather`] for both lanes active: one branch on both indices being in range
    /// (the usual case) to two plain loads; otherwise the lane-by-lane checks and reports.
    fn checked_gather_both(&mut self, x: Value, base: u32, len: u32, column: bool) -> Value {
        let mut ks = [None; 2];
        let mut ok = None;
        for (lane, k_out) in ks.iter_mut().enumerate() {
            let xl = self.b.ins().extractlane(x, lane as u8);
            let k = self.b.ins().fcvt_to_sint_sat(types::I64, xl);
            let in_len = self
                .b
                .ins()
                .icmp_imm_u(IntCC::UnsignedLessThan, k, len as i64);
            let not_nan = self.b.ins().fcmp(FloatCC::Ordered, xl, xl);
            let lane_ok = self.b.ins().band(in_len, not_nan);
            ok = Some(match ok {
                Some(o) => self.b.ins().band(o, lane_ok),
                None => lane_ok,
            });
            *k_out = Some(k);
        }
        let (fast, slow, merge) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        let result = self.b.append_block_param(merge, types::F64X2);
        self.b.ins().brif(ok.unwrap(), fast, &[], slow, &[]);
        self.b.switch_to_block(fast);
        let mut vs = [None; 2];
        for (lane, v) in vs.iter_mut().enumerate() {
            let at = self.element_address(base, column, ks[lane].unwrap(), lane as u8);
            *v = Some(self.b.ins().load(types::F64, mem(), at, 0));
        }
        let v = self.b.ins().splat(types::F64X2, vs[0].unwrap());
        let v = self.b.ins().insertlane(v, vs[1].unwrap(), 1);
        self.b.ins().jump(merge, &[BlockArg::Value(v)]);
        self.b.switch_to_block(slow);
        self.b.set_cold_block(slow);
        let v = self.checked_gather(x, base, len, column, None);
        self.b.ins().jump(merge, &[BlockArg::Value(v)]);
        self.b.switch_to_block(merge);
        result
    }

    /// A load through a lane-varying array index: each active lane's index is checked as the
    /// scalar code checks it (out of range records `IndexOutOfRange` for that instance and reads
    /// 0.0); inactive lanes read 0.0 without a check.
    fn checked_gather(
        &mut self,
        x: Value,
        base: u32,
        len: u32,
        column: bool,
        mask: Option<Value>,
    ) -> Value {
        let mut lanes = [None; 2];
        for (lane, out) in lanes.iter_mut().enumerate() {
            let xl = self.b.ins().extractlane(x, lane as u8);
            let (check, good, bad, merge) = (
                self.b.create_block(),
                self.b.create_block(),
                self.b.create_block(),
                self.b.create_block(),
            );
            let result = self.b.append_block_param(merge, types::F64);
            let zero = self.b.ins().f64const(0.0);
            match mask {
                Some(m) => {
                    let ml = self.b.ins().extractlane(m, lane as u8);
                    self.b
                        .ins()
                        .brif(ml, check, &[], merge, &[BlockArg::Value(zero)]);
                }
                None => {
                    self.b.ins().jump(check, &[]);
                }
            }
            self.b.switch_to_block(check);
            let k = self.b.ins().fcvt_to_sint_sat(types::I64, xl);
            let in_len = self
                .b
                .ins()
                .icmp_imm_u(IntCC::UnsignedLessThan, k, len as i64);
            let not_nan = self.b.ins().fcmp(FloatCC::Ordered, xl, xl);
            let ok = self.b.ins().band(in_len, not_nan);
            self.b.ins().brif(ok, good, &[], bad, &[]);
            self.b.switch_to_block(bad);
            self.b.set_cold_block(bad);
            let instance = self.b.ins().iadd_imm_s(self.i, lane as i64);
            let rt = self
                .b
                .ins()
                .load(self.sh.ptr, ro(), self.data, super::codegen::off::RUNTIME);
            let code = self
                .b
                .ins()
                .f64const(FailCode::IndexOutOfRange as u32 as f64);
            self.sh
                .call1(self.b, "sinew_fail", &[rt, instance, code, xl]);
            self.b.ins().jump(merge, &[BlockArg::Value(zero)]);
            self.b.switch_to_block(good);
            let slot = self.b.ins().iadd_imm_s(k, base as i64);
            let slot8 = self.b.ins().ishl_imm_u(slot, 3);
            let at = if column {
                let table = self.bases.columns_table.unwrap();
                let at = self.b.ins().iadd(table, slot8);
                let col = self.b.ins().load(self.sh.ptr, ro(), at, 0);
                let inst = self.b.ins().iadd_imm_s(self.i, lane as i64);
                let o = self.b.ins().ishl_imm_u(inst, 3);
                self.b.ins().iadd(col, o)
            } else {
                self.b.ins().iadd(self.bases.globals.unwrap(), slot8)
            };
            let v = self.b.ins().load(types::F64, mem(), at, 0);
            self.b.ins().jump(merge, &[BlockArg::Value(v)]);
            self.b.switch_to_block(merge);
            *out = Some(result);
        }
        let v = self.b.ins().splat(types::F64X2, lanes[0].unwrap());
        self.b.ins().insertlane(v, lanes[1].unwrap(), 1)
    }

    fn load_scalar_splat(&mut self, at: Value, offset: i32) -> Value {
        let v = self.b.ins().load(types::F64, mem(), at, offset);
        self.b.ins().splat(types::F64X2, v)
    }

    fn load(&mut self, p: &Place, mask: Option<Value>) -> Result<Value, JitError> {
        Ok(match p {
            Place::Local(l) => self.b.use_var(self.locals[*l as usize]),
            Place::Column(c) => {
                let at = self.column_addr(*c);
                self.b.ins().load(types::F64X2, vmem(), at, 0)
            }
            Place::ColumnIndexed { base, len, index } if const_index(index, *len).is_some() => {
                let at = self.column_addr(base + const_index(index, *len).unwrap());
                self.b.ins().load(types::F64X2, vmem(), at, 0)
            }
            Place::Global(g) => match self.private.get(g) {
                Some(&var) => self.b.use_var(var),
                None => self.load_scalar_splat(self.bases.globals.unwrap(), *g as i32 * 8),
            },
            Place::GlobalIndexed { base, len, index } if const_index(index, *len).is_some() => {
                let g = base + const_index(index, *len).unwrap();
                match self.private.get(&g) {
                    Some(&var) => self.b.use_var(var),
                    None => self.load_scalar_splat(self.bases.globals.unwrap(), g as i32 * 8),
                }
            }
            Place::ColumnIndexed { base, len, index }
            | Place::GlobalIndexed { base, len, index } => {
                let column = matches!(p, Place::ColumnIndexed { .. });
                if mask.is_none()
                    && let Some(v) = self.proven_gather(*base, *len, index, column)
                {
                    return Ok(v);
                }
                let x = self.expr(index, mask)?;
                let x = self.val(x);
                let column = matches!(p, Place::ColumnIndexed { .. });
                match mask {
                    None => self.checked_gather_both(x, *base, *len, column),
                    Some(_) => self.checked_gather(x, *base, *len, column, mask),
                }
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
        if let Some((_, v)) = self.hoisted.iter().find(|(h, _)| h == e) {
            return Ok(Op::V(*v));
        }
        Ok(Op::V(match e {
            Expr::Const(k) => return Ok(Op::K(*k)),
            Expr::Load(p) => self.load(p, mask)?,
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
                let t = self.condition(c, mask)?;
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
                // The IR itself, not a copy: the plan refers to statements by address.
                let mech = self.sh.mech;
                let f: &IrFunction = &mech.functions[*fid as usize];
                let mut vs = Vec::with_capacity(args.len());
                for a in args {
                    let v = self.expr(a, mask)?;
                    vs.push(self.val(v));
                }
                self.inline(f, &vs, mask)?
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

/// Whether an expression has the same value throughout a kernel call: constants, t, dt and celsius
/// (kernel inputs; writes to them are dropped) combined by arithmetic and libm.
fn invariant(e: &Expr) -> bool {
    match e {
        Expr::Const(_) | Expr::Load(Place::Time | Place::Dt | Place::Celsius) => true,
        Expr::Unary(_, a) => invariant(a),
        Expr::Binary(_, a, b) => invariant(a) && invariant(b),
        Expr::Math(_, args) => args.iter().all(invariant),
        _ => false,
    }
}

fn calls_libm(e: &Expr) -> bool {
    match e {
        Expr::Math(f, args) => libm_symbol(*f).is_some() || args.iter().any(calls_libm),
        Expr::Binary(op, a, b) => *op == BinaryOp::Pow || calls_libm(a) || calls_libm(b),
        Expr::Unary(_, a) => calls_libm(a),
        _ => false,
    }
}

/// The largest loop-invariant subexpressions that call libm (hh's `q10 = 3 ^ ((celsius - 6.3) / 10)`),
/// in the kernel and the functions the f64x2 loop inlines; each is computed once before the loop.
pub fn hoistable(mech: &Mechanism, body: &[Stmt]) -> Vec<Expr> {
    fn expr(mech: &Mechanism, e: &Expr, out: &mut Vec<Expr>, stack: &mut Vec<u32>) {
        if const_eval(e).is_none() && invariant(e) && calls_libm(e) {
            if !out.contains(e) {
                out.push(e.clone());
            }
            return;
        }
        match e {
            Expr::Const(_) => {}
            Expr::Load(p) => {
                if let Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } = p {
                    expr(mech, index, out, stack);
                }
            }
            Expr::Unary(_, a) => expr(mech, a, out, stack),
            Expr::Binary(_, a, b) => {
                expr(mech, a, out, stack);
                expr(mech, b, out, stack);
            }
            Expr::Math(_, args) | Expr::Runtime(_, args) => {
                args.iter().for_each(|a| expr(mech, a, out, stack))
            }
            Expr::Select(c, a, b) => {
                expr(mech, c, out, stack);
                expr(mech, a, out, stack);
                expr(mech, b, out, stack);
            }
            Expr::Call(f, args) => {
                args.iter().for_each(|a| expr(mech, a, out, stack));
                if !stack.contains(f)
                    && let Some(func) = mech.functions.get(*f as usize)
                {
                    stack.push(*f);
                    stmts(mech, &func.body, out, stack);
                    stack.pop();
                }
            }
        }
    }
    fn stmts(mech: &Mechanism, body: &[Stmt], out: &mut Vec<Expr>, stack: &mut Vec<u32>) {
        for s in body {
            match s {
                Stmt::Assign(p, e) => {
                    if let Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } =
                        p
                    {
                        expr(mech, index, out, stack);
                    }
                    expr(mech, e, out, stack);
                }
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    expr(mech, cond, out, stack);
                    stmts(mech, then, out, stack);
                    stmts(mech, otherwise, out, stack);
                }
                Stmt::While { cond, body } => {
                    expr(mech, cond, out, stack);
                    stmts(mech, body, out, stack);
                }
                Stmt::Eval(e) => expr(mech, e, out, stack),
                Stmt::SolveDense { a, b, .. } => {
                    a.iter().chain(b).for_each(|e| expr(mech, e, out, stack))
                }
                Stmt::Return => {}
            }
        }
    }
    let mut out = Vec::new();
    stmts(mech, body, &mut out, &mut Vec::new());
    out
}
