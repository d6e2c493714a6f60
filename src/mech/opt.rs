//! IR optimisation that keeps every result bit-identical: common-subexpression elimination (CSE) and
//! loop-invariant code motion (LICM) of pure expressions into new locals.
//!
//! Nothing is reassociated or rewritten algebraically: a repeated expression is evaluated once, with
//! exactly the operations of its first occurrence, and later occurrences load that value. Both back
//! ends execute the optimised IR, so the interpreter and the JIT still agree, and they agree with the
//! unoptimised IR because every replaced value is the same f64.
//!
//! What may be shared or moved ("pure"): arithmetic, comparisons, `Math` calls (libm functions have
//! no side effects and never trap), `Select`, loads of non-indexed places, and calls of FUNCTIONs whose
//! bodies only write their own locals and contain none of: runtime calls, indexed places (they may
//! record an out-of-range failure), `SolveDense` (it may record a singular matrix), impure calls,
//! recursion. Indexed loads and runtime calls are never shared.
//!
//! Value numbering: every pure expression gets a number from its operator and its operands' numbers;
//! a load's number includes the *version* of its place, and every write (or possible write) of a place
//! gives that place a fresh version, so a value computed before a write is never reused after it.
//! A POINTER may point to any variable, so writing any non-local place gives every pointer a fresh
//! version, and writing through a pointer (or calling an impure FUNCTION/PROCEDURE) refreshes every
//! non-local place.
//!
//! Each statement list is walked twice with identical decisions: the first walk counts how often each
//! value is met where its first computation is still valid; the second puts a value met at least
//! twice into a new local `_cse<k>` right before the statement of its first occurrence (only where it
//! is evaluated unconditionally: not inside a `Select` branch, not in a `while` condition) and loads
//! that local afterwards. An assignment `%l = e` makes `%l` the holder of `e`'s value while `%l` keeps
//! its version. Inside a `while` body (its own statements, not nested `if`s) a value whose operands
//! are not written anywhere in the loop is computed once into `_inv<k>` before the loop.
//!
//! Statements that contain an impure call are left as they are (the call may write what the rest of
//! the statement reads).
//!
//! Two rewrites check at run time that a value may be reused, so they keep the bits too: libm calls
//! and FUNCTIONs of a POINTER inside a `while` loop use a value saved before the loop while the
//! pointers still hold the same values ([`guard_pointer_values`]), and a libm call whose argument
//! equals an earlier call's (same function, same bits) takes that call's result
//! ([`share_equal_libm_arguments`]).

use super::ir::*;
use std::collections::HashMap;

/// Optimises every kernel and FUNCTION/PROCEDURE body of `mech` in place.
pub fn optimize(mech: &mut Mechanism) {
    let purity = Purity::of(mech);
    for id in 0..mech.functions.len() {
        let body = std::mem::take(&mut mech.functions[id].body);
        let mut locals = std::mem::take(&mut mech.functions[id].locals);
        mech.functions[id].body = optimize_body(&body, &mut locals, &purity);
        mech.functions[id].locals = locals;
    }
    for (_, kernel) in &mut mech.kernels {
        let body = std::mem::take(&mut kernel.body);
        kernel.body = optimize_body(&body, &mut kernel.locals, &purity);
    }
}

/// Runs the two walks over one body; `locals` gets the names of the new locals.
fn optimize_body(body: &[Stmt], locals: &mut Vec<String>, purity: &Purity) -> Vec<Stmt> {
    let body = &guard_pointer_values(body, locals, purity);
    let mut counting = Walker::new(purity, Mode::Count, locals.len() as u32);
    counting.block(body);
    let counts = counting.counts;
    let mut rewriting = Walker::new(purity, Mode::Rewrite(counts), locals.len() as u32);
    let out = rewriting.block(body);
    locals.extend(rewriting.new_locals);
    let out = share_equal_libm_arguments(&out, locals);
    inline_small_solves(&out, locals)
}

/// `SolveDense` of size 1 and 2 written out as statements, with exactly the arithmetic of
/// [`crate::mech::solve_dense`] (same pivot, same operations in the same order, the same failure and
/// NaN outputs for a singular matrix), so no call, no matrix in memory and no pivot loop remain.
///
/// The pivot of a column is the last row of largest magnitude in `f64::total_cmp` order, in which a
/// NaN is above everything: so a NaN in the column makes the chosen pivot NaN (singular), and without
/// NaNs the order is `>` on magnitudes.
fn inline_small_solves(body: &[Stmt], locals: &mut Vec<String>) -> Vec<Stmt> {
    rewrite_blocks(body, &mut |s, out| match s {
        Stmt::SolveDense { n, a, b, out: x }
            if (*n == 1 || *n == 2)
                && a.len() == (*n * *n) as usize
                && b.len() == *n as usize
                && x.len() == *n as usize =>
        {
            out.extend(small_solve(*n, a, b, x, locals));
            true
        }
        _ => false,
    })
}

/// Rebuilds `body` statement by statement, the frame of the rewriting passes: `leaf` may replace a
/// statement (it pushes the replacement onto `out` and returns true); otherwise an `if` or `while` is
/// rebuilt with its blocks rewritten the same way, and any other statement is kept.
fn rewrite_blocks(body: &[Stmt], leaf: &mut dyn FnMut(&Stmt, &mut Vec<Stmt>) -> bool) -> Vec<Stmt> {
    let mut out = Vec::with_capacity(body.len());
    for s in body {
        if leaf(s, &mut out) {
            continue;
        }
        match s {
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let then = rewrite_blocks(then, leaf);
                let otherwise = rewrite_blocks(otherwise, leaf);
                out.push(Stmt::If {
                    cond: cond.clone(),
                    then,
                    otherwise,
                });
            }
            Stmt::While { cond, body } => {
                let body = rewrite_blocks(body, leaf);
                out.push(Stmt::While {
                    cond: cond.clone(),
                    body,
                });
            }
            other => out.push(other.clone()),
        }
    }
    out
}

fn small_solve(
    n: u32,
    a: &[Expr],
    b: &[Expr],
    x: &[LocalId],
    locals: &mut Vec<String>,
) -> Vec<Stmt> {
    let mut new = |name: &str| {
        locals.push(format!("_sd_{name}"));
        (locals.len() - 1) as LocalId
    };
    let ld = |l: LocalId| Expr::Load(Place::Local(l));
    let bin = |op, p: Expr, q: Expr| Expr::Binary(op, Box::new(p), Box::new(q));
    let abs = |e: Expr| Expr::Math(MathFn::Fabs, vec![e]);
    // Zero or not finite (NaN fails `|p| < inf` too).
    let bad = |p: LocalId| {
        bin(
            BinaryOp::Or,
            bin(BinaryOp::Eq, ld(p), Expr::Const(0.0)),
            Expr::Unary(
                UnaryOp::Not,
                Box::new(bin(BinaryOp::Lt, abs(ld(p)), Expr::Const(f64::INFINITY))),
            ),
        )
    };
    let singular = || {
        let mut s = vec![Stmt::Eval(Expr::Runtime(
            RuntimeFn::Fail,
            vec![
                Expr::Const(FailCode::SingularMatrix as u32 as f64),
                Expr::Const(0.0),
            ],
        ))];
        s.extend(
            x.iter()
                .map(|l| Stmt::Assign(Place::Local(*l), Expr::Const(f64::NAN))),
        );
        s
    };
    let set = |l: LocalId, e: Expr| Stmt::Assign(Place::Local(l), e);
    // The entries are evaluated in the order SolveDense evaluates them: the matrix, then b.
    let mut stmts = Vec::new();
    let names: &[&str] = if n == 1 {
        &["a00", "b0"]
    } else {
        &["a00", "a01", "a10", "a11", "b0", "b1"]
    };
    let vals: Vec<LocalId> = names.iter().map(|nm| new(nm)).collect();
    for (l, e) in vals.iter().zip(a.iter().chain(b)) {
        stmts.push(set(*l, e.clone()));
    }
    if n == 1 {
        let (a00, b0) = (vals[0], vals[1]);
        stmts.push(Stmt::If {
            cond: bad(a00),
            then: singular(),
            otherwise: vec![set(x[0], bin(BinaryOp::Div, ld(b0), ld(a00)))],
        });
        return stmts;
    }
    let [a00, a01, a10, a11, b0, b1] = [vals[0], vals[1], vals[2], vals[3], vals[4], vals[5]];
    let (m0, m1, keep) = (new("m0"), new("m1"), new("keep"));
    let (r00, r01, r10, r11, c0, c1, f) = (
        new("r00"),
        new("r01"),
        new("r10"),
        new("r11"),
        new("c0"),
        new("c1"),
        new("f"),
    );
    stmts.push(set(m0, abs(ld(a00))));
    stmts.push(set(m1, abs(ld(a10))));
    // Row 0 stays the pivot only when strictly larger (max_by keeps the last of equals).
    stmts.push(set(keep, bin(BinaryOp::Gt, ld(m0), ld(m1))));
    let pick = |k: LocalId, p: LocalId, q: LocalId| {
        Expr::Select(Box::new(ld(k)), Box::new(ld(p)), Box::new(ld(q)))
    };
    stmts.push(set(r00, pick(keep, a00, a10)));
    stmts.push(set(r01, pick(keep, a01, a11)));
    stmts.push(set(r10, pick(keep, a10, a00)));
    stmts.push(set(r11, pick(keep, a11, a01)));
    stmts.push(set(c0, pick(keep, b0, b1)));
    stmts.push(set(c1, pick(keep, b1, b0)));
    let nan = |m: LocalId| bin(BinaryOp::Ne, ld(m), ld(m));
    let column0_singular = bin(BinaryOp::Or, bin(BinaryOp::Or, nan(m0), nan(m1)), bad(r00));
    let eliminate = vec![
        set(f, bin(BinaryOp::Div, ld(r10), ld(r00))),
        Stmt::If {
            cond: bin(BinaryOp::Ne, ld(f), Expr::Const(0.0)),
            then: vec![
                set(
                    r11,
                    bin(BinaryOp::Sub, ld(r11), bin(BinaryOp::Mul, ld(f), ld(r01))),
                ),
                set(
                    c1,
                    bin(BinaryOp::Sub, ld(c1), bin(BinaryOp::Mul, ld(f), ld(c0))),
                ),
            ],
            otherwise: vec![],
        },
        Stmt::If {
            cond: bad(r11),
            then: singular(),
            otherwise: vec![
                set(x[1], bin(BinaryOp::Div, ld(c1), ld(r11))),
                set(
                    x[0],
                    bin(
                        BinaryOp::Div,
                        bin(BinaryOp::Sub, ld(c0), bin(BinaryOp::Mul, ld(r01), ld(x[1]))),
                        ld(r00),
                    ),
                ),
            ],
        },
    ];
    stmts.push(Stmt::If {
        cond: column0_singular,
        then: singular(),
        otherwise: eliminate,
    });
    stmts
}

/// Which FUNCTIONs are pure, and the non-local places each one reads (including through callees).
pub struct Purity {
    reads: Vec<Option<Vec<PlaceKey>>>,
    /// Whether a function may call libm (not `fabs`/`floor`/`ceil`) when it runs: anywhere in its
    /// body or its callees' (a Yu-Thomas muscle's `drive` calls `exp` above a threshold only).
    may_call_libm: Vec<bool>,
}

impl Purity {
    pub fn of(mech: &Mechanism) -> Purity {
        let n = mech.functions.len();
        let mut reads: Vec<Option<Vec<PlaceKey>>> = Vec::with_capacity(n);
        let mut calls: Vec<Vec<FunctionId>> = Vec::with_capacity(n);
        for f in &mech.functions {
            let (mut found, mut callees) = (Vec::new(), Vec::new());
            let pure = stmts_pure(&f.body, &mut found, &mut callees);
            reads.push(pure.then_some(found));
            calls.push(callees);
        }
        // Recursion is not pure: sharing a call could change how often a deep or endless recursion
        // runs.
        for (id, r) in reads.iter_mut().enumerate() {
            if reaches(&calls, id, id) {
                *r = None;
            }
        }
        // A caller of an impure function is impure, and reads what its callees read: repeat until
        // nothing changes.
        loop {
            let mut changed = false;
            for id in 0..n {
                let Some(mine) = reads[id].clone() else {
                    continue;
                };
                let mut grown = mine.clone();
                let mut pure = true;
                for &c in &calls[id] {
                    match reads.get(c as usize) {
                        Some(Some(theirs)) => {
                            for p in theirs {
                                if !grown.contains(p) {
                                    grown.push(*p);
                                }
                            }
                        }
                        _ => pure = false,
                    }
                }
                if !pure {
                    reads[id] = None;
                    changed = true;
                } else if grown.len() != mine.len() {
                    reads[id] = Some(grown);
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        // A function may call libm when its body does anywhere (any branch), directly or through a
        // callee: repeat until nothing changes.
        let mut may_call_libm: Vec<bool> = mech
            .functions
            .iter()
            .map(|f| stmts_call_libm(&f.body, &[]))
            .collect();
        loop {
            let mut changed = false;
            for (id, f) in mech.functions.iter().enumerate() {
                if !may_call_libm[id] && stmts_call_libm(&f.body, &may_call_libm) {
                    may_call_libm[id] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        Purity {
            reads,
            may_call_libm,
        }
    }

    pub fn is_pure(&self, id: FunctionId) -> bool {
        matches!(self.reads.get(id as usize), Some(Some(_)))
    }

    fn reads(&self, id: FunctionId) -> Option<&[PlaceKey]> {
        self.reads.get(id as usize)?.as_deref()
    }
}

/// Whether `from` calls `target` directly or indirectly.
fn reaches(calls: &[Vec<FunctionId>], from: usize, target: usize) -> bool {
    let mut seen = vec![false; calls.len()];
    let mut work = vec![from];
    while let Some(f) = work.pop() {
        for &c in &calls[f] {
            let c = c as usize;
            if c == target {
                return true;
            }
            if c < seen.len() && !seen[c] {
                seen[c] = true;
                work.push(c);
            }
        }
    }
    false
}

/// Whether a function body is pure apart from its calls (collected into `callees`); the non-local
/// places it reads go to `reads`.
fn stmts_pure(body: &[Stmt], reads: &mut Vec<PlaceKey>, callees: &mut Vec<FunctionId>) -> bool {
    let mut pure = true;
    for s in body {
        pure &= match s {
            Stmt::Assign(Place::Local(_), e) | Stmt::Eval(e) => expr_pure(e, reads, callees),
            Stmt::Assign(..) | Stmt::SolveDense { .. } => false,
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                expr_pure(cond, reads, callees)
                    & stmts_pure(then, reads, callees)
                    & stmts_pure(otherwise, reads, callees)
            }
            Stmt::While { cond, body } => {
                expr_pure(cond, reads, callees) & stmts_pure(body, reads, callees)
            }
            Stmt::Return => true,
        };
    }
    pure
}

fn expr_pure(e: &Expr, reads: &mut Vec<PlaceKey>, callees: &mut Vec<FunctionId>) -> bool {
    match e {
        Expr::Const(_) => true,
        Expr::Load(p) => match PlaceKey::of(p) {
            Some(PlaceKey::Local(_)) => true,
            Some(k) => {
                if !reads.contains(&k) {
                    reads.push(k);
                }
                true
            }
            None => false,
        },
        Expr::Unary(_, a) => expr_pure(a, reads, callees),
        Expr::Binary(_, a, b) => expr_pure(a, reads, callees) & expr_pure(b, reads, callees),
        Expr::Math(_, args) => args
            .iter()
            .fold(true, |ok, a| expr_pure(a, reads, callees) & ok),
        Expr::Call(id, args) => {
            callees.push(*id);
            args.iter()
                .fold(true, |ok, a| expr_pure(a, reads, callees) & ok)
        }
        Expr::Select(a, b, c) => {
            expr_pure(a, reads, callees)
                & expr_pure(b, reads, callees)
                & expr_pure(c, reads, callees)
        }
        Expr::Runtime(..) => false,
    }
}

/// A non-indexed place, hashable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlaceKey {
    Local(LocalId),
    Column(ColumnId),
    Global(GlobalId),
    Node(u8),
    Ion(u32, u32),
    Pointer(u32),
    NetArg(u32),
    Time,
    Dt,
    Celsius,
    Flag,
}

impl PlaceKey {
    fn of(p: &Place) -> Option<PlaceKey> {
        Some(match p {
            Place::Local(l) => PlaceKey::Local(*l),
            Place::Column(c) => PlaceKey::Column(*c),
            Place::Global(g) => PlaceKey::Global(*g),
            Place::Node(f) => PlaceKey::Node(*f as u8),
            Place::Ion { slot, field } => PlaceKey::Ion(*slot, *field as u32),
            Place::Pointer(k) => PlaceKey::Pointer(*k),
            Place::NetArg(k) => PlaceKey::NetArg(*k),
            Place::Time => PlaceKey::Time,
            Place::Dt => PlaceKey::Dt,
            Place::Celsius => PlaceKey::Celsius,
            Place::Flag => PlaceKey::Flag,
            Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. } => return None,
        })
    }
}

/// What a write may change.
#[derive(Clone, Copy, Debug)]
enum Target {
    Local(LocalId),
    /// Columns `base..base + len`.
    Columns(u32, u32),
    /// Globals `base..base + len`.
    Globals(u32, u32),
    Other(PlaceKey),
    /// Anything that is not a local (a write through a POINTER, an impure call).
    AllNonLocal,
}

impl Target {
    fn of(p: &Place) -> Target {
        match p {
            Place::Local(l) => Target::Local(*l),
            Place::Column(c) => Target::Columns(*c, 1),
            Place::ColumnIndexed { base, len, .. } => Target::Columns(*base, *len),
            Place::Global(g) => Target::Globals(*g, 1),
            Place::GlobalIndexed { base, len, .. } => Target::Globals(*base, *len),
            Place::Pointer(_) => Target::AllNonLocal,
            other => Target::Other(PlaceKey::of(other).expect("non-indexed place")),
        }
    }

    /// Whether writing `self` may change the value read from `read` (a non-local place).
    fn may_change(&self, read: &PlaceKey) -> bool {
        let within = |x: u32, base: u32, len: u32| x >= base && x - base < len;
        match (self, read) {
            (Target::Local(_), _) => false,
            (Target::AllNonLocal, _) => true,
            // A POINTER may point to any variable of any mechanism or node.
            (_, PlaceKey::Pointer(_)) => true,
            (Target::Columns(base, len), PlaceKey::Column(c)) => within(*c, *base, *len),
            (Target::Globals(base, len), PlaceKey::Global(g)) => within(*g, *base, *len),
            (Target::Other(w), r) => w == r,
            _ => false,
        }
    }
}

/// A value number.
type Vn = u32;

#[derive(Clone, PartialEq, Eq, Hash)]
enum Key {
    Const(u64),
    Load(PlaceKey, u64),
    Unary(u32, Vn),
    Binary(u32, Vn, Vn),
    Math(u32, Vec<Vn>),
    /// Function, argument values, versions of the places the function reads.
    Call(FunctionId, Vec<Vn>, Vec<u64>),
    Select(Vn, Vn, Vn),
}

#[derive(Clone, Copy)]
enum Holder {
    /// Met once so far, evaluated in place (its definition number indexes the counts).
    Pending(usize),
    /// In a local, valid while the local keeps this version.
    Local(LocalId, u64),
}

enum Mode {
    Count,
    /// With the counts of the counting walk.
    Rewrite(Vec<u32>),
}

#[derive(Clone, Copy, PartialEq)]
enum Ctx {
    /// Evaluated whenever its statement runs: may start sharing.
    Always,
    /// Maybe not evaluated (a `Select` branch) or evaluated repeatedly (a `while` condition): may
    /// only use values already available.
    ReuseOnly,
}

struct LoopFrame {
    /// Versions issued from here on belong to places the loop may change.
    marker: u64,
    /// Scope level of the loop's preheader.
    level: usize,
    /// Invariant computations to put before the loop.
    preheader: Vec<Stmt>,
}

struct Walker<'a> {
    purity: &'a Purity,
    mode: Mode,
    first_new_local: u32,
    new_locals: Vec<String>,
    interned: HashMap<Key, Vn>,
    /// Per value number: the newest version any of its loads depends on.
    newest: Vec<u64>,
    versions: HashMap<PlaceKey, u64>,
    /// Version component shared by every non-local place (refreshed by writes that may change any).
    epoch: u64,
    next_version: u64,
    available: HashMap<Vn, Holder>,
    /// Per scope level: what to restore when it ends.
    undo: Vec<Vec<(Vn, Option<Holder>)>>,
    counts: Vec<u32>,
    next_def: usize,
    loops: Vec<LoopFrame>,
    /// Whether the statements being walked are the top level of the innermost loop's body.
    at_loop_top: bool,
    /// Statements to put before the statement being walked.
    pre: Vec<Stmt>,
    /// Version of the latest non-local write: a POINTER first read after it may point to what it
    /// wrote.
    pointers_written: u64,
}

impl<'a> Walker<'a> {
    fn new(purity: &'a Purity, mode: Mode, first_new_local: u32) -> Walker<'a> {
        Walker {
            purity,
            mode,
            first_new_local,
            new_locals: Vec::new(),
            interned: HashMap::new(),
            newest: Vec::new(),
            versions: HashMap::new(),
            epoch: 0,
            next_version: 1,
            available: HashMap::new(),
            undo: vec![Vec::new()],
            counts: Vec::new(),
            next_def: 0,
            loops: Vec::new(),
            at_loop_top: false,
            pre: Vec::new(),
            pointers_written: 0,
        }
    }

    fn fresh(&mut self) -> u64 {
        let v = self.next_version;
        self.next_version += 1;
        v
    }

    fn version(&self, p: &PlaceKey) -> u64 {
        let own = self.versions.get(p).copied().unwrap_or(0);
        match p {
            PlaceKey::Local(_) => own,
            _ => own.max(self.epoch),
        }
    }

    fn intern(&mut self, key: Key, newest: u64) -> Vn {
        if let Some(&vn) = self.interned.get(&key) {
            return vn;
        }
        let vn = self.newest.len() as Vn;
        self.newest.push(newest);
        self.interned.insert(key, vn);
        vn
    }

    fn write(&mut self, target: Target) {
        match target {
            Target::Local(l) => {
                let v = self.fresh();
                self.versions.insert(PlaceKey::Local(l), v);
            }
            Target::AllNonLocal => self.epoch = self.fresh(),
            _ => {
                let changed: Vec<PlaceKey> = self
                    .versions
                    .keys()
                    .filter(|k| !matches!(k, PlaceKey::Local(_)) && target.may_change(k))
                    .copied()
                    .collect();
                for k in changed {
                    let v = self.fresh();
                    self.versions.insert(k, v);
                }
                // Places not seen yet: record the write for them too, so a later read inside a loop
                // body is not taken for invariant.
                let own = match target {
                    Target::Columns(base, 1) => Some(PlaceKey::Column(base)),
                    Target::Globals(base, 1) => Some(PlaceKey::Global(base)),
                    Target::Other(k) => Some(k),
                    _ => None,
                };
                if let Some(k) = own {
                    let v = self.fresh();
                    self.versions.insert(k, v);
                } else if let Target::Columns(base, len) | Target::Globals(base, len) = target {
                    for x in base..base + len {
                        let k = match target {
                            Target::Columns(..) => PlaceKey::Column(x),
                            _ => PlaceKey::Global(x),
                        };
                        let v = self.fresh();
                        self.versions.insert(k, v);
                    }
                }
                // Pointers not seen yet may point to what was written.
                self.pointer_epoch_bump();
            }
        }
    }

    /// After a non-local write, pointers read later must not match values from before it; pointers
    /// already seen were refreshed by `write`, and an unseen pointer gets its first version now.
    fn pointer_epoch_bump(&mut self) {
        self.pointers_written = self.fresh();
    }

    fn valid(&self, h: Holder) -> bool {
        match h {
            Holder::Pending(_) => true,
            Holder::Local(l, v) => self.version(&PlaceKey::Local(l)) == v,
        }
    }

    fn register(&mut self, level: usize, vn: Vn, holder: Holder) {
        let prev = self.available.insert(vn, holder);
        self.undo[level].push((vn, prev));
    }

    fn push_scope(&mut self) {
        self.undo.push(Vec::new());
    }

    fn pop_scope(&mut self) {
        let log = self.undo.pop().unwrap_or_default();
        for (vn, prev) in log.into_iter().rev() {
            match prev {
                Some(h) => self.available.insert(vn, h),
                None => self.available.remove(&vn),
            };
        }
    }

    fn new_local(&mut self, prefix: &str) -> LocalId {
        let id = self.first_new_local + self.new_locals.len() as u32;
        self.new_locals
            .push(format!("{prefix}{}", self.new_locals.len()));
        id
    }

    fn block(&mut self, stmts: &[Stmt]) -> Vec<Stmt> {
        let mut out = Vec::with_capacity(stmts.len());
        for s in stmts {
            let done = self.stmt(s);
            out.append(&mut self.pre);
            out.extend(done);
        }
        out
    }

    fn has_impure_call(&self, e: &Expr) -> bool {
        match e {
            Expr::Const(_) => false,
            Expr::Load(p) => match p {
                Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } => {
                    self.has_impure_call(index)
                }
                _ => false,
            },
            Expr::Unary(_, a) => self.has_impure_call(a),
            Expr::Binary(_, a, b) => self.has_impure_call(a) || self.has_impure_call(b),
            Expr::Math(_, args) | Expr::Runtime(_, args) => {
                args.iter().any(|a| self.has_impure_call(a))
            }
            Expr::Call(id, args) => {
                !self.purity.is_pure(*id) || args.iter().any(|a| self.has_impure_call(a))
            }
            Expr::Select(a, b, c) => {
                self.has_impure_call(a) || self.has_impure_call(b) || self.has_impure_call(c)
            }
        }
    }

    fn place_has_impure_call(&self, p: &Place) -> bool {
        match p {
            Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } => {
                self.has_impure_call(index)
            }
            _ => false,
        }
    }

    /// One statement, rewritten; statements it needs first go to `self.pre`.
    fn stmt(&mut self, s: &Stmt) -> Vec<Stmt> {
        match s {
            Stmt::Assign(place, e) => {
                if self.has_impure_call(e) || self.place_has_impure_call(place) {
                    self.write(Target::AllNonLocal);
                    self.write(Target::of(place));
                    return vec![s.clone()];
                }
                let is_local = matches!(place, Place::Local(_));
                let (e2, vn) = if is_local {
                    self.top_expr(e)
                } else {
                    self.expr(e, Ctx::Always)
                };
                self.write(Target::of(place));
                if let (Place::Local(l), Some(vn)) = (place, vn)
                    && !self.is_available(vn)
                {
                    let v = self.version(&PlaceKey::Local(*l));
                    let level = self.undo.len() - 1;
                    self.register(level, vn, Holder::Local(*l, v));
                }
                vec![Stmt::Assign(place.clone(), e2)]
            }
            Stmt::Eval(e) => {
                if self.has_impure_call(e) {
                    self.write(Target::AllNonLocal);
                    return vec![s.clone()];
                }
                let (e2, _) = self.expr(e, Ctx::Always);
                vec![Stmt::Eval(e2)]
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let cond2 = if self.has_impure_call(cond) {
                    self.write(Target::AllNonLocal);
                    cond.clone()
                } else {
                    self.expr(cond, Ctx::Always).0
                };
                let pre = std::mem::take(&mut self.pre);
                let at_top = std::mem::replace(&mut self.at_loop_top, false);
                let before = (self.versions.clone(), self.epoch, self.pointers_written);
                self.push_scope();
                let then2 = self.block(then);
                self.pop_scope();
                let after_then = (
                    std::mem::replace(&mut self.versions, before.0.clone()),
                    self.epoch,
                    self.pointers_written,
                );
                self.epoch = before.1;
                self.pointers_written = before.2;
                self.push_scope();
                let otherwise2 = self.block(otherwise);
                self.pop_scope();
                self.merge(&before, &after_then);
                self.at_loop_top = at_top;
                self.pre = pre;
                vec![Stmt::If {
                    cond: cond2,
                    then: then2,
                    otherwise: otherwise2,
                }]
            }
            Stmt::While { cond, body } => self.while_loop(cond, body),
            Stmt::SolveDense { n, a, b, out } => {
                if a.iter().chain(b).any(|e| self.has_impure_call(e)) {
                    self.write(Target::AllNonLocal);
                    out.iter().for_each(|l| self.write(Target::Local(*l)));
                    return vec![s.clone()];
                }
                let a2 = a.iter().map(|e| self.expr(e, Ctx::Always).0).collect();
                let b2 = b.iter().map(|e| self.expr(e, Ctx::Always).0).collect();
                out.iter().for_each(|l| self.write(Target::Local(*l)));
                vec![Stmt::SolveDense {
                    n: *n,
                    a: a2,
                    b: b2,
                    out: out.clone(),
                }]
            }
            Stmt::Return => vec![Stmt::Return],
        }
    }

    /// After an `if`: a place keeps its version only if neither branch changed it.
    fn merge(
        &mut self,
        before: &(HashMap<PlaceKey, u64>, u64, u64),
        then: &(HashMap<PlaceKey, u64>, u64, u64),
    ) {
        let mut keys: Vec<PlaceKey> = self.versions.keys().copied().collect();
        keys.extend(then.0.keys().copied());
        for k in keys {
            let b = before.0.get(&k);
            if then.0.get(&k) != b || self.versions.get(&k) != b {
                let v = self.fresh();
                self.versions.insert(k, v);
            }
        }
        if then.1 != before.1 || self.epoch != before.1 {
            self.epoch = self.fresh();
        }
        if then.2 != before.2 || self.pointers_written != before.2 {
            self.pointers_written = self.fresh();
        }
    }

    fn while_loop(&mut self, cond: &Expr, body: &[Stmt]) -> Vec<Stmt> {
        // Everything the loop may write gets a new version before the condition: values from before
        // the loop that depend on them are not reused, and values depending on them are not invariant.
        let marker = self.next_version;
        let mut writes = Vec::new();
        let mut impure = self.has_impure_call(cond);
        self.collect_writes(body, &mut writes, &mut impure);
        if impure {
            self.write(Target::AllNonLocal);
        }
        for t in writes {
            self.write(t);
        }
        let cond2 = if self.has_impure_call(cond) {
            cond.clone()
        } else {
            self.expr(cond, Ctx::ReuseOnly).0
        };
        let pre = std::mem::take(&mut self.pre);
        let head = (self.versions.clone(), self.epoch, self.pointers_written);
        let level = self.undo.len() - 1;
        self.loops.push(LoopFrame {
            marker,
            level,
            preheader: Vec::new(),
        });
        let at_top = std::mem::replace(&mut self.at_loop_top, true);
        self.push_scope();
        let body2 = self.block(body);
        self.pop_scope();
        self.at_loop_top = at_top;
        let frame = self.loops.pop().expect("pushed above");
        // The loop is left from its head: the versions are the head's.
        self.versions = head.0;
        self.epoch = head.1;
        self.pointers_written = head.2;
        self.pre = pre;
        self.pre.extend(frame.preheader);
        vec![Stmt::While {
            cond: cond2,
            body: body2,
        }]
    }

    fn collect_writes(&self, body: &[Stmt], writes: &mut Vec<Target>, impure: &mut bool) {
        for s in body {
            match s {
                Stmt::Assign(p, e) => {
                    *impure |= self.has_impure_call(e) || self.place_has_impure_call(p);
                    writes.push(Target::of(p));
                }
                Stmt::Eval(e) => *impure |= self.has_impure_call(e),
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    *impure |= self.has_impure_call(cond);
                    self.collect_writes(then, writes, impure);
                    self.collect_writes(otherwise, writes, impure);
                }
                Stmt::While { cond, body } => {
                    *impure |= self.has_impure_call(cond);
                    self.collect_writes(body, writes, impure);
                }
                Stmt::SolveDense { a, b, out, .. } => {
                    *impure |= a.iter().chain(b).any(|e| self.has_impure_call(e));
                    writes.extend(out.iter().map(|l| Target::Local(*l)));
                }
                Stmt::Return => {}
            }
        }
    }

    fn is_available(&self, vn: Vn) -> bool {
        matches!(self.available.get(&vn), Some(&h) if self.valid(h))
    }

    /// The right-hand side of `%l = e`: its parts are shared as usual, but `e` itself is not put into
    /// a new local (`%l` becomes its holder).
    fn top_expr(&mut self, e: &Expr) -> (Expr, Option<Vn>) {
        self.node(e, Ctx::Always, false)
    }

    fn expr(&mut self, e: &Expr, ctx: Ctx) -> (Expr, Option<Vn>) {
        self.node(e, ctx, true)
    }

    /// The value number `e` already has, without numbering anything new (None: not numbered yet,
    /// so certainly not available).
    fn peek(&self, e: &Expr) -> Option<Vn> {
        let key = match e {
            Expr::Const(x) => Key::Const(x.to_bits()),
            Expr::Load(p) => {
                let k = PlaceKey::of(p)?;
                Key::Load(k, self.load_version(&k))
            }
            Expr::Unary(op, a) => Key::Unary(*op as u32, self.peek(a)?),
            Expr::Binary(op, a, b) => Key::Binary(*op as u32, self.peek(a)?, self.peek(b)?),
            Expr::Math(f, args) => Key::Math(
                *f as u32,
                args.iter().map(|a| self.peek(a)).collect::<Option<_>>()?,
            ),
            Expr::Call(id, args) => {
                let reads = self.purity.reads(*id)?;
                Key::Call(
                    *id,
                    args.iter().map(|a| self.peek(a)).collect::<Option<_>>()?,
                    reads.iter().map(|k| self.load_version(k)).collect(),
                )
            }
            Expr::Select(c, a, b) => Key::Select(self.peek(c)?, self.peek(a)?, self.peek(b)?),
            Expr::Runtime(..) => return None,
        };
        self.interned.get(&key).copied()
    }

    /// The version a load of `k` sees now.
    fn load_version(&self, k: &PlaceKey) -> u64 {
        let v = self.version(k);
        match k {
            PlaceKey::Pointer(_) => v.max(self.pointers_written),
            _ => v,
        }
    }

    fn node(&mut self, e: &Expr, ctx: Ctx, may_define: bool) -> (Expr, Option<Vn>) {
        // Already available: use it without visiting the parts (they are available too, and counting
        // them here would give them locals of their own for nothing).
        if !matches!(e, Expr::Const(_) | Expr::Load(_))
            && let Some(vn) = self.peek(e)
            && let Some(&h) = self.available.get(&vn)
            && self.valid(h)
        {
            return match h {
                Holder::Local(l, _) => (Expr::Load(Place::Local(l)), Some(vn)),
                Holder::Pending(def) => {
                    if let Mode::Count = self.mode {
                        self.counts[def] += 1;
                    }
                    (e.clone(), Some(vn))
                }
            };
        }
        let (rebuilt, key, newest) = match e {
            Expr::Const(x) => {
                let vn = self.intern(Key::Const(x.to_bits()), 0);
                return (e.clone(), Some(vn));
            }
            Expr::Load(p) => {
                return match PlaceKey::of(p) {
                    Some(k) => {
                        let v = self.load_version(&k);
                        (e.clone(), Some(self.intern(Key::Load(k, v), v)))
                    }
                    None => (e.clone(), None),
                };
            }
            Expr::Unary(op, a) => {
                let (a2, va) = self.expr(a, ctx);
                let key = va.map(|va| Key::Unary(*op as u32, va));
                let newest = self.newest_of(&[va]);
                (Expr::Unary(*op, Box::new(a2)), key, newest)
            }
            Expr::Binary(op, a, b) => {
                let (a2, va) = self.expr(a, ctx);
                let (b2, vb) = self.expr(b, ctx);
                let key = match (va, vb) {
                    (Some(va), Some(vb)) => Some(Key::Binary(*op as u32, va, vb)),
                    _ => None,
                };
                let newest = self.newest_of(&[va, vb]);
                (Expr::Binary(*op, Box::new(a2), Box::new(b2)), key, newest)
            }
            Expr::Math(f, args) => {
                let (args2, vns) = self.args(args, ctx);
                let newest = self.newest_of(&vns);
                let key = vns
                    .into_iter()
                    .collect::<Option<Vec<Vn>>>()
                    .map(|v| Key::Math(*f as u32, v));
                (Expr::Math(*f, args2), key, newest)
            }
            Expr::Call(id, args) => {
                let (args2, vns) = self.args(args, ctx);
                let mut newest = self.newest_of(&vns);
                let key = match (
                    self.purity.reads(*id),
                    vns.into_iter().collect::<Option<Vec<Vn>>>(),
                ) {
                    (Some(reads), Some(v)) => {
                        let mut read_versions = Vec::with_capacity(reads.len());
                        for k in reads {
                            let ver = self.load_version(k);
                            newest = newest.max(ver);
                            read_versions.push(ver);
                        }
                        Some(Key::Call(*id, v, read_versions))
                    }
                    _ => None,
                };
                (Expr::Call(*id, args2), key, newest)
            }
            Expr::Select(c, a, b) => {
                let (c2, vc) = self.expr(c, ctx);
                let (a2, va) = self.expr(a, Ctx::ReuseOnly);
                let (b2, vb) = self.expr(b, Ctx::ReuseOnly);
                let key = match (vc, va, vb) {
                    (Some(vc), Some(va), Some(vb)) => Some(Key::Select(vc, va, vb)),
                    _ => None,
                };
                let newest = self.newest_of(&[vc, va, vb]);
                (
                    Expr::Select(Box::new(c2), Box::new(a2), Box::new(b2)),
                    key,
                    newest,
                )
            }
            Expr::Runtime(f, args) => {
                let (args2, _) = self.args(args, ctx);
                return (Expr::Runtime(*f, args2), None);
            }
        };
        let Some(key) = key else {
            return (rebuilt, None);
        };
        let vn = self.intern(key, newest);
        if let Some(&h) = self.available.get(&vn)
            && self.valid(h)
        {
            return match h {
                Holder::Local(l, _) => (Expr::Load(Place::Local(l)), Some(vn)),
                Holder::Pending(def) => {
                    if let Mode::Count = self.mode {
                        self.counts[def] += 1;
                    }
                    (rebuilt, Some(vn))
                }
            };
        }
        if ctx != Ctx::Always || !may_define {
            return (rebuilt, Some(vn));
        }
        // Invariant in the innermost loop, met at the top level of its body: compute before the loop.
        if self.at_loop_top
            && let Some(frame) = self.loops.last()
            && self.newest[vn as usize] < frame.marker
        {
            let level = frame.level;
            let tmp = match self.mode {
                Mode::Count => u32::MAX,
                Mode::Rewrite(_) => {
                    let tmp = self.new_local("_inv");
                    let frame = self.loops.last_mut().expect("checked above");
                    frame
                        .preheader
                        .push(Stmt::Assign(Place::Local(tmp), rebuilt));
                    tmp
                }
            };
            self.register(level, vn, Holder::Local(tmp, 0));
            return (Expr::Load(Place::Local(tmp)), Some(vn));
        }
        let def = self.next_def;
        self.next_def += 1;
        let level = self.undo.len() - 1;
        match &self.mode {
            Mode::Count => {
                self.counts.push(1);
                self.register(level, vn, Holder::Pending(def));
                (rebuilt, Some(vn))
            }
            Mode::Rewrite(counts) => {
                if counts.get(def).copied().unwrap_or(0) >= 2 {
                    let tmp = self.new_local("_cse");
                    self.pre.push(Stmt::Assign(Place::Local(tmp), rebuilt));
                    self.register(level, vn, Holder::Local(tmp, 0));
                    (Expr::Load(Place::Local(tmp)), Some(vn))
                } else {
                    self.register(level, vn, Holder::Pending(def));
                    (rebuilt, Some(vn))
                }
            }
        }
    }

    fn args(&mut self, args: &[Expr], ctx: Ctx) -> (Vec<Expr>, Vec<Option<Vn>>) {
        args.iter().map(|a| self.expr(a, ctx)).unzip()
    }

    fn newest_of(&self, vns: &[Option<Vn>]) -> u64 {
        vns.iter()
            .flatten()
            .map(|&v| self.newest[v as usize])
            .max()
            .unwrap_or(0)
    }
}

/// A libm call whose argument may equal an earlier call's at run time reuses that call's result when
/// it does: Morris-Lecar's `minf(V)` and `winf(V)` are `tanh((V - E1)/E2)` and `tanh((V - E3)/E4)`,
/// the same value whenever E1 = E3 and E2 = E4 (as in the shipped parameters), which the IR cannot
/// know. Both calls must be statements `%l = f(x)` of a local assigned nowhere else, the earlier one
/// dominating the later (earlier in the same statement list, or in a list around it); the arguments
/// must have the same shape (same operators, after putting back the single definitions of locals)
/// and differ only in loaded places, not in constants or not at all (those are equal rarely or were
/// already shared). Then
///
/// ```text
/// %_arg<a> = x; %l = f(%_arg<a>)  …  %_arg<b> = y;
/// %m = ((%_arg<b> == %_arg<a>) && (%_arg<a> != 0)) ? %l : f(%_arg<b>)
/// ```
/// Equal, not zero (so not ±0 of different signs) and not NaN means the same bits, so `f` gives the
/// same result; the check costs a compare where it fails.
fn share_equal_libm_arguments(body: &[Stmt], locals: &mut Vec<String>) -> Vec<Stmt> {
    let mut counts = HashMap::new();
    count_local_writes(body, &mut counts);
    let mut defs = HashMap::new();
    collect_single_defs(body, &counts, &mut defs);
    let mut finder = EqualArgs {
        counts: &counts,
        defs: &defs,
        pairs: HashMap::new(),
        firsts: Vec::new(),
    };
    finder.find(body, &mut Vec::new());
    if finder.pairs.is_empty() {
        return body.to_vec();
    }
    let (pairs, firsts) = (finder.pairs, finder.firsts);
    let mut args = HashMap::new();
    rewrite_equal_args(body, &pairs, &firsts, &mut args, locals)
}

fn count_local_writes(body: &[Stmt], counts: &mut HashMap<LocalId, u32>) {
    for s in body {
        match s {
            Stmt::Assign(Place::Local(l), _) => *counts.entry(*l).or_insert(0) += 1,
            Stmt::Assign(..) | Stmt::Eval(_) | Stmt::Return => {}
            Stmt::If {
                then, otherwise, ..
            } => {
                count_local_writes(then, counts);
                count_local_writes(otherwise, counts);
            }
            Stmt::While { body, .. } => count_local_writes(body, counts),
            Stmt::SolveDense { out, .. } => {
                for l in out {
                    *counts.entry(*l).or_insert(0) += 2;
                }
            }
        }
    }
}

fn collect_single_defs<'a>(
    body: &'a [Stmt],
    counts: &HashMap<LocalId, u32>,
    defs: &mut HashMap<LocalId, &'a Expr>,
) {
    for s in body {
        match s {
            Stmt::Assign(Place::Local(l), e) if counts.get(l) == Some(&1) => {
                defs.insert(*l, e);
            }
            Stmt::If {
                then, otherwise, ..
            } => {
                collect_single_defs(then, counts, defs);
                collect_single_defs(otherwise, counts, defs);
            }
            Stmt::While { body, .. } => collect_single_defs(body, counts, defs),
            _ => {}
        }
    }
}

/// A statement `%l = f(x)` with `%l` assigned only there and `f` a one-argument libm function.
fn single_libm_call<'a>(
    s: &'a Stmt,
    counts: &HashMap<LocalId, u32>,
) -> Option<(LocalId, MathFn, &'a Expr)> {
    match s {
        Stmt::Assign(Place::Local(l), Expr::Math(f, args))
            if counts.get(l) == Some(&1) && args.len() == 1 && math_is_libm_unary(*f) =>
        {
            Some((*l, *f, &args[0]))
        }
        _ => None,
    }
}

fn math_is_libm_unary(f: MathFn) -> bool {
    !matches!(
        f,
        MathFn::Sqrt
            | MathFn::Fabs
            | MathFn::Floor
            | MathFn::Ceil
            | MathFn::Pow
            | MathFn::Atan2
            | MathFn::Fmod
    )
}

struct EqualArgs<'a> {
    counts: &'a HashMap<LocalId, u32>,
    defs: &'a HashMap<LocalId, &'a Expr>,
    /// Later call's result local → earlier call's result local.
    pairs: HashMap<LocalId, LocalId>,
    /// Result locals of earlier calls some later call compares with.
    firsts: Vec<LocalId>,
}

/// How two argument expressions compare in shape.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Shape {
    Identical,
    /// Same operators; some loaded places differ.
    DifferentLoads,
    Unlike,
}

impl EqualArgs<'_> {
    /// `available`: (function, argument, result local) of the calls dominating the list.
    fn find<'e>(&mut self, body: &'e [Stmt], available: &mut Vec<(MathFn, &'e Expr, LocalId)>) {
        let depth = available.len();
        for s in body {
            match s {
                Stmt::If {
                    then, otherwise, ..
                } => {
                    self.find(then, available);
                    self.find(otherwise, available);
                }
                Stmt::While { body, .. } => self.find(body, available),
                _ => {
                    if let Some((l, f, x)) = single_libm_call(s, self.counts) {
                        let earlier = available.iter().find(|(g, y, _)| {
                            *g == f && self.shape(x, y, 0) == Shape::DifferentLoads
                        });
                        if let Some(&(_, _, first)) = earlier {
                            self.pairs.insert(l, first);
                            if !self.firsts.contains(&first) {
                                self.firsts.push(first);
                            }
                        }
                        available.push((f, x, l));
                    }
                }
            }
        }
        available.truncate(depth);
    }

    fn shape(&self, a: &Expr, b: &Expr, depth: u32) -> Shape {
        // Deep or endless (a local defined from itself in a loop) chains are just unlike.
        if depth > 16 {
            return Shape::Unlike;
        }
        let defined = |e: &Expr| match e {
            Expr::Load(Place::Local(l)) => self.defs.get(l).copied(),
            _ => None,
        };
        if a == b {
            return Shape::Identical;
        }
        if let Some(d) = defined(a) {
            return self.shape(d, b, depth + 1);
        }
        if let Some(d) = defined(b) {
            return self.shape(a, d, depth + 1);
        }
        let both = |x: Shape, y: Shape| match (x, y) {
            (Shape::Unlike, _) | (_, Shape::Unlike) => Shape::Unlike,
            (Shape::Identical, Shape::Identical) => Shape::Identical,
            _ => Shape::DifferentLoads,
        };
        match (a, b) {
            (Expr::Load(p), Expr::Load(q)) => {
                let plain = |p: &Place| {
                    !matches!(p, Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. })
                };
                if p == q {
                    Shape::Identical
                } else if plain(p) && plain(q) {
                    Shape::DifferentLoads
                } else {
                    Shape::Unlike
                }
            }
            (Expr::Unary(o, x), Expr::Unary(p, y)) if o == p => self.shape(x, y, depth + 1),
            (Expr::Binary(o, x1, x2), Expr::Binary(p, y1, y2)) if o == p => {
                both(self.shape(x1, y1, depth + 1), self.shape(x2, y2, depth + 1))
            }
            (Expr::Math(f, xs), Expr::Math(g, ys)) if f == g && xs.len() == ys.len() => {
                xs.iter().zip(ys).fold(Shape::Identical, |s, (x, y)| {
                    both(s, self.shape(x, y, depth + 1))
                })
            }
            _ => Shape::Unlike,
        }
    }
}

fn rewrite_equal_args(
    body: &[Stmt],
    pairs: &HashMap<LocalId, LocalId>,
    firsts: &[LocalId],
    args: &mut HashMap<LocalId, LocalId>,
    locals: &mut Vec<String>,
) -> Vec<Stmt> {
    rewrite_blocks(body, &mut |s, out| {
        let Stmt::Assign(Place::Local(l), Expr::Math(f, x)) = s else {
            return false;
        };
        if x.len() != 1 || !(firsts.contains(l) || pairs.contains_key(l)) {
            return false;
        }
        locals.push(format!("_arg{}", locals.len()));
        let a = (locals.len() - 1) as LocalId;
        out.push(Stmt::Assign(Place::Local(a), x[0].clone()));
        let call = Expr::Math(*f, vec![Expr::Load(Place::Local(a))]);
        let value = match pairs
            .get(l)
            .and_then(|first| Some((*first, *args.get(first)?)))
        {
            Some((first, first_arg)) => {
                let same = same_bits(
                    Expr::Load(Place::Local(a)),
                    Expr::Load(Place::Local(first_arg)),
                );
                Expr::Select(
                    Box::new(same),
                    Box::new(Expr::Load(Place::Local(first))),
                    Box::new(call),
                )
            }
            None => call,
        };
        out.push(Stmt::Assign(Place::Local(*l), value));
        args.insert(*l, a);
        true
    })
}

/// How a loop sees an expression.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum LoopClass {
    /// Reads nothing the loop writes.
    Invariant,
    /// Also reads POINTERs, which the loop may change only through the columns/nodes/... it writes.
    InvariantButPointers,
    Variant,
}

/// Values that depend on a POINTER and otherwise only on what a `while` loop does not write (a
/// synapse's `s(Vpre)` in a Newton loop) are computed once before the loop, with the pointers' values
/// saved; inside the loop the saved value is used while every pointer still holds the same value
/// (equal, not zero, not NaN: so the same bits), else the expression is evaluated as before:
///
/// ```text
/// %_ptr0 = ptr.Vj; %_guarded0 = sinf(%_ptr0)
/// while … { … ((ptr.Vj == %_ptr0) && (%_ptr0 != 0)) ? %_guarded0 : sinf(ptr.Vj) … }
/// ```
/// A POINTER may point to a variable the loop writes (its own instance's state), so it cannot simply
/// be taken for invariant; the check costs a load and two compares instead of the libm calls.
fn guard_pointer_values(body: &[Stmt], locals: &mut Vec<String>, purity: &Purity) -> Vec<Stmt> {
    rewrite_blocks(body, &mut |s, out| {
        let Stmt::While { cond, body } = s else {
            return false;
        };
        let inner = guard_pointer_values(body, locals, purity);
        let mut loop_guard = LoopGuard {
            purity,
            writes: Vec::new(),
            locals,
            saved_pointers: Vec::new(),
            preheader: Vec::new(),
            done: Vec::new(),
        };
        let mut impure = has_impure(cond, purity);
        collect_loop_writes(&inner, purity, &mut loop_guard.writes, &mut impure);
        let inner = if impure {
            inner
        } else {
            // Saved values are made for the loop's own statements (they run every
            // iteration); then nested statements (a Newton Jacobian rebuild) use the saved
            // values already made, which cost nothing more before the loop.
            let own: Vec<Stmt> = inner.iter().map(|s| loop_guard.stmt(s)).collect();
            own.iter().map(|s| loop_guard.nested_stmt(s)).collect()
        };
        out.append(&mut loop_guard.preheader);
        out.push(Stmt::While {
            cond: cond.clone(),
            body: inner,
        });
        true
    })
}

fn has_impure(e: &Expr, purity: &Purity) -> bool {
    match e {
        Expr::Const(_) => false,
        Expr::Load(Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. }) => {
            has_impure(index, purity)
        }
        Expr::Load(_) => false,
        Expr::Unary(_, a) => has_impure(a, purity),
        Expr::Binary(_, a, b) => has_impure(a, purity) || has_impure(b, purity),
        Expr::Math(_, args) | Expr::Runtime(_, args) => args.iter().any(|a| has_impure(a, purity)),
        Expr::Call(id, args) => !purity.is_pure(*id) || args.iter().any(|a| has_impure(a, purity)),
        Expr::Select(a, b, c) => {
            has_impure(a, purity) || has_impure(b, purity) || has_impure(c, purity)
        }
    }
}

/// Everything `body` may write; `impure` when it calls an impure function or writes via a POINTER.
fn collect_loop_writes(
    body: &[Stmt],
    purity: &Purity,
    writes: &mut Vec<Target>,
    impure: &mut bool,
) {
    for s in body {
        match s {
            Stmt::Assign(p, e) => {
                *impure |= has_impure(e, purity) || matches!(p, Place::Pointer(_));
                if let Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } = p {
                    *impure |= has_impure(index, purity);
                }
                writes.push(Target::of(p));
            }
            Stmt::Eval(e) => *impure |= has_impure(e, purity),
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                *impure |= has_impure(cond, purity);
                collect_loop_writes(then, purity, writes, impure);
                collect_loop_writes(otherwise, purity, writes, impure);
            }
            Stmt::While { cond, body } => {
                *impure |= has_impure(cond, purity);
                collect_loop_writes(body, purity, writes, impure);
            }
            Stmt::SolveDense { a, b, out, .. } => {
                *impure |= a.iter().chain(b).any(|e| has_impure(e, purity));
                writes.extend(out.iter().map(|l| Target::Local(*l)));
            }
            Stmt::Return => {}
        }
    }
}

struct LoopGuard<'a, 'b> {
    purity: &'a Purity,
    writes: Vec<Target>,
    locals: &'b mut Vec<String>,
    /// (pointer slot, local holding its value before the loop).
    saved_pointers: Vec<(u32, LocalId)>,
    preheader: Vec<Stmt>,
    /// Expressions already given a saved value in this loop, with their replacement.
    done: Vec<(Expr, Expr)>,
}

impl LoopGuard<'_, '_> {
    fn written(&self, k: &PlaceKey) -> bool {
        self.writes.iter().any(|w| match (w, k) {
            (Target::Local(a), PlaceKey::Local(b)) => a == b,
            (Target::Local(_), _) | (_, PlaceKey::Local(_)) => false,
            _ => w.may_change(k),
        })
    }

    fn class(&self, e: &Expr) -> LoopClass {
        match e {
            Expr::Const(_) => LoopClass::Invariant,
            Expr::Load(p) => match PlaceKey::of(p) {
                None => LoopClass::Variant,
                Some(PlaceKey::Pointer(_)) => LoopClass::InvariantButPointers,
                Some(k) if self.written(&k) => LoopClass::Variant,
                Some(_) => LoopClass::Invariant,
            },
            Expr::Unary(_, a) => self.class(a),
            Expr::Binary(_, a, b) => self.class(a).max(self.class(b)),
            Expr::Math(_, args) => args
                .iter()
                .map(|a| self.class(a))
                .max()
                .unwrap_or(LoopClass::Invariant),
            Expr::Call(id, args) => {
                // The function's own reads must be invariant outright: the check only covers the
                // pointers the expression reads itself.
                let Some(reads) = self.purity.reads(*id) else {
                    return LoopClass::Variant;
                };
                if reads
                    .iter()
                    .any(|k| matches!(k, PlaceKey::Pointer(_)) || self.written(k))
                {
                    return LoopClass::Variant;
                }
                args.iter()
                    .map(|a| self.class(a))
                    .max()
                    .unwrap_or(LoopClass::Invariant)
            }
            Expr::Select(a, b, c) => self.class(a).max(self.class(b)).max(self.class(c)),
            Expr::Runtime(..) => LoopClass::Variant,
        }
    }

    fn stmt(&mut self, s: &Stmt) -> Stmt {
        match s {
            Stmt::Assign(p, e) => Stmt::Assign(p.clone(), self.expr(e)),
            Stmt::Eval(e) => Stmt::Eval(self.expr(e)),
            Stmt::SolveDense { n, a, b, out } => Stmt::SolveDense {
                n: *n,
                a: a.iter().map(|e| self.expr(e)).collect(),
                b: b.iter().map(|e| self.expr(e)).collect(),
                out: out.clone(),
            },
            // Nested statements may not run every iteration.
            other => other.clone(),
        }
    }

    /// `e` with its largest pointer-dependent, otherwise invariant parts that call libm or a FUNCTION
    /// replaced by guarded saved values.
    fn expr(&mut self, e: &Expr) -> Expr {
        if self.class(e) == LoopClass::InvariantButPointers
            && calls_libm(e, &self.purity.may_call_libm)
        {
            return self.guarded(e);
        }
        match e {
            Expr::Unary(op, a) => Expr::Unary(*op, Box::new(self.expr(a))),
            Expr::Binary(op, a, b) => {
                Expr::Binary(*op, Box::new(self.expr(a)), Box::new(self.expr(b)))
            }
            Expr::Math(f, args) => Expr::Math(*f, args.iter().map(|a| self.expr(a)).collect()),
            Expr::Call(id, args) if self.purity.is_pure(*id) => {
                Expr::Call(*id, args.iter().map(|a| self.expr(a)).collect())
            }
            // Select branches may not run; runtime and impure calls are left as they are.
            other => other.clone(),
        }
    }

    /// In the statements nested in `s` (not `s` itself when it is one of the loop's own), every
    /// expression that already has a saved value replaced by its guarded select.
    fn nested_stmt(&self, s: &Stmt) -> Stmt {
        match s {
            Stmt::If {
                cond,
                then,
                otherwise,
            } => Stmt::If {
                cond: cond.clone(),
                then: then.iter().map(|s| self.reuse_stmt(s)).collect(),
                otherwise: otherwise.iter().map(|s| self.reuse_stmt(s)).collect(),
            },
            Stmt::While { cond, body } => Stmt::While {
                cond: cond.clone(),
                body: body.iter().map(|s| self.reuse_stmt(s)).collect(),
            },
            other => other.clone(),
        }
    }

    /// `s` with saved values used wherever they exist. The guard checks the pointers' values where
    /// the select is evaluated, so this is right anywhere in the loop (the saved locals are assigned
    /// before it and never written again).
    fn reuse_stmt(&self, s: &Stmt) -> Stmt {
        match s {
            Stmt::Assign(p, e) => Stmt::Assign(p.clone(), self.reuse(e)),
            Stmt::Eval(e) => Stmt::Eval(self.reuse(e)),
            Stmt::SolveDense { n, a, b, out } => Stmt::SolveDense {
                n: *n,
                a: a.iter().map(|e| self.reuse(e)).collect(),
                b: b.iter().map(|e| self.reuse(e)).collect(),
                out: out.clone(),
            },
            Stmt::If {
                cond,
                then,
                otherwise,
            } => Stmt::If {
                cond: self.reuse(cond),
                then: then.iter().map(|s| self.reuse_stmt(s)).collect(),
                otherwise: otherwise.iter().map(|s| self.reuse_stmt(s)).collect(),
            },
            Stmt::While { cond, body } => Stmt::While {
                cond: self.reuse(cond),
                body: body.iter().map(|s| self.reuse_stmt(s)).collect(),
            },
            Stmt::Return => Stmt::Return,
        }
    }

    /// `e` with every part that already has a saved value replaced by its guarded select (runtime
    /// and impure calls are left as they are).
    fn reuse(&self, e: &Expr) -> Expr {
        if let Some((_, select)) = self.done.iter().find(|(x, _)| x == e) {
            return select.clone();
        }
        match e {
            Expr::Unary(op, a) => Expr::Unary(*op, Box::new(self.reuse(a))),
            Expr::Binary(op, a, b) => {
                Expr::Binary(*op, Box::new(self.reuse(a)), Box::new(self.reuse(b)))
            }
            Expr::Math(f, args) => Expr::Math(*f, args.iter().map(|a| self.reuse(a)).collect()),
            Expr::Call(id, args) if self.purity.is_pure(*id) => {
                Expr::Call(*id, args.iter().map(|a| self.reuse(a)).collect())
            }
            Expr::Select(a, b, c) => Expr::Select(
                Box::new(self.reuse(a)),
                Box::new(self.reuse(b)),
                Box::new(self.reuse(c)),
            ),
            other => other.clone(),
        }
    }

    fn new_local(&mut self, name: String) -> LocalId {
        self.locals.push(name);
        (self.locals.len() - 1) as LocalId
    }

    fn guarded(&mut self, e: &Expr) -> Expr {
        if let Some((_, select)) = self.done.iter().find(|(x, _)| x == e) {
            return select.clone();
        }
        let mut slots = Vec::new();
        pointer_slots(e, &mut slots);
        let mut guard: Option<Expr> = None;
        let mut saved = Vec::new();
        for slot in slots {
            let local = match self.saved_pointers.iter().find(|(s, _)| *s == slot) {
                Some(&(_, l)) => l,
                None => {
                    let l = self.new_local(format!("_ptr{slot}_{}", self.locals.len()));
                    self.preheader.push(Stmt::Assign(
                        Place::Local(l),
                        Expr::Load(Place::Pointer(slot)),
                    ));
                    self.saved_pointers.push((slot, l));
                    l
                }
            };
            saved.push((slot, local));
            let same = same_bits(
                Expr::Load(Place::Pointer(slot)),
                Expr::Load(Place::Local(local)),
            );
            guard = Some(match guard {
                None => same,
                Some(g) => Expr::Binary(BinaryOp::And, Box::new(g), Box::new(same)),
            });
        }
        let value = self.new_local(format!("_guarded{}", self.locals.len()));
        self.preheader.push(Stmt::Assign(
            Place::Local(value),
            with_saved_pointers(e, &saved),
        ));
        let select = Expr::Select(
            Box::new(guard.expect("a pointer-dependent expression reads a pointer")),
            Box::new(Expr::Load(Place::Local(value))),
            Box::new(e.clone()),
        );
        self.done.push((e.clone(), select.clone()));
        select
    }
}

/// `now == saved && saved != 0`: true only when `now` has the bits of `saved` (equal non-zero
/// numbers have the same bits; ±0 compare equal but differ, NaN equals nothing), so a value computed
/// from `saved` may stand for one computed from `now`.
fn same_bits(now: Expr, saved: Expr) -> Expr {
    let bin = |op, x, y| Expr::Binary(op, Box::new(x), Box::new(y));
    bin(
        BinaryOp::And,
        bin(BinaryOp::Eq, now, saved.clone()),
        bin(BinaryOp::Ne, saved, Expr::Const(0.0)),
    )
}

/// Whether evaluating `e` always calls libm (not the cheap `fabs`/`floor`/`ceil`) directly, or calls a
/// FUNCTION marked in `functions` (one that may call libm), so a saved value is worth its check.
fn calls_libm(e: &Expr, functions: &[bool]) -> bool {
    libm_calls(e, functions, false)
}

/// Whether any statement of `body`, in any branch, may call libm (as [`expr_may_call_libm`]).
fn stmts_call_libm(body: &[Stmt], functions: &[bool]) -> bool {
    body.iter().any(|s| match s {
        Stmt::Assign(p, e) => {
            expr_may_call_libm(e, functions)
                || matches!(p, Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. }
                    if expr_may_call_libm(index, functions))
        }
        Stmt::Eval(e) => expr_may_call_libm(e, functions),
        Stmt::If {
            cond,
            then,
            otherwise,
        } => {
            expr_may_call_libm(cond, functions)
                || stmts_call_libm(then, functions)
                || stmts_call_libm(otherwise, functions)
        }
        Stmt::While { cond, body } => {
            expr_may_call_libm(cond, functions) || stmts_call_libm(body, functions)
        }
        Stmt::SolveDense { a, b, .. } => a
            .iter()
            .chain(b)
            .any(|e| expr_may_call_libm(e, functions)),
        Stmt::Return => false,
    })
}

/// Whether evaluating `e` may call libm (not `fabs`/`floor`/`ceil`): anywhere in it, `Select`
/// branches included, or through a FUNCTION marked in `functions`.
fn expr_may_call_libm(e: &Expr, functions: &[bool]) -> bool {
    libm_calls(e, functions, true)
}

/// The walk behind [`calls_libm`] and [`expr_may_call_libm`]: with `in_branches`, a `Select`'s
/// branches count too (the call may happen); without, only what is always evaluated.
fn libm_calls(e: &Expr, functions: &[bool], in_branches: bool) -> bool {
    let walk = |x: &Expr| libm_calls(x, functions, in_branches);
    match e {
        Expr::Const(_) => false,
        Expr::Load(Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. }) => {
            walk(index)
        }
        Expr::Load(_) => false,
        Expr::Math(MathFn::Fabs | MathFn::Floor | MathFn::Ceil, args) => args.iter().any(walk),
        Expr::Math(..) => true,
        Expr::Call(id, args) => {
            functions.get(*id as usize).copied().unwrap_or(false) || args.iter().any(walk)
        }
        Expr::Runtime(_, args) => args.iter().any(walk),
        Expr::Unary(_, a) => walk(a),
        Expr::Binary(_, a, b) => walk(a) || walk(b),
        Expr::Select(a, b, c) => walk(a) || (in_branches && (walk(b) || walk(c))),
    }
}

fn pointer_slots(e: &Expr, out: &mut Vec<u32>) {
    match e {
        Expr::Load(Place::Pointer(k)) => {
            if !out.contains(k) {
                out.push(*k);
            }
        }
        Expr::Const(_) | Expr::Load(_) => {}
        Expr::Unary(_, a) => pointer_slots(a, out),
        Expr::Binary(_, a, b) => {
            pointer_slots(a, out);
            pointer_slots(b, out);
        }
        Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
            args.iter().for_each(|a| pointer_slots(a, out))
        }
        Expr::Select(a, b, c) => {
            pointer_slots(a, out);
            pointer_slots(b, out);
            pointer_slots(c, out);
        }
    }
}

fn with_saved_pointers(e: &Expr, saved: &[(u32, LocalId)]) -> Expr {
    let again = |a: &Expr| with_saved_pointers(a, saved);
    match e {
        Expr::Load(Place::Pointer(k)) => match saved.iter().find(|(s, _)| s == k) {
            Some(&(_, l)) => Expr::Load(Place::Local(l)),
            None => e.clone(),
        },
        Expr::Const(_) | Expr::Load(_) => e.clone(),
        Expr::Unary(op, a) => Expr::Unary(*op, Box::new(again(a))),
        Expr::Binary(op, a, b) => Expr::Binary(*op, Box::new(again(a)), Box::new(again(b))),
        Expr::Math(f, args) => Expr::Math(*f, args.iter().map(again).collect()),
        Expr::Call(f, args) => Expr::Call(*f, args.iter().map(again).collect()),
        Expr::Runtime(f, args) => Expr::Runtime(*f, args.iter().map(again).collect()),
        Expr::Select(a, b, c) => {
            Expr::Select(Box::new(again(a)), Box::new(again(b)), Box::new(again(c)))
        }
    }
}
