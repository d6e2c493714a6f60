//! derivimplicit's Jacobian. NEURON builds it by central differences over the whole DERIVATIVE block
//! (newton_thread.hpp), so it sees every way an equation depends on a state: directly, through a
//! LOCAL or ASSIGNED assigned earlier in the block (`a = exp(-m)  m' = a - m`), through a FUNCTION
//! or PROCEDURE that reads the state. sinew differentiates symbolically, which sees only what an
//! expression loads itself ([`super::diff`]); so before differentiating, [`block_values`] runs the
//! block symbolically and writes each `f_i` out in terms of places the block does not write:
//!
//! - an assignment's value replaces later loads of its place (LOCALs, ASSIGNED, ion and node fields);
//! - an `if`/`else` becomes a `Select` per place it assigns (the truth test `cond != 0` an `if` makes);
//! - a FUNCTION call of a state is written out ([`super::inline`]); a call that stays a call must
//!   not read a state (or a place the block computed from one) from the instance, nor write outside
//!   its frame;
//! - a statement that is not an expression (a PROCEDURE call such as `rates(v)`, a `while` loop) is
//!   kept as it is when it reads no state and nothing the block computed from one: what it writes
//!   is then independent of the states, and is read as it is. Not when it reads a place outside
//!   the block's locals before writing it (a PROCEDURE counting the runs, `calls = calls + 1`):
//!   what it leaves then depends on how often the block runs, which only NEURON's central
//!   differences reproduce.
//!
//! The expressions read only places the block leaves as it found them (checked: a place read as it
//! is may not be written later in the block), so the Jacobian computed from them after the block has
//! run is the Jacobian at the block's x. It runs only when the chord iteration rebuilds the Jacobian
//! ([`super::newton::neuron_newton_loop`]).
//!
//! Where that is impossible (a state written or read by a statement that is not an expression, a
//! runtime function, an array written in the block or indexed by a state, a FUNCTION reading a state
//! from the instance...), or where the written-out `f` has no derivative here, the Jacobian's column
//! is NEURON's: a central difference of the whole block's residual with NEURON's increment
//! `max(|0.02 x_j|, 1e-6)`, the block run at `x_j + h`, at `x_j + h - 2h`, and again at `x_j + h - 2h + h`
//! (the x NEURON continues from, and the residual it solves with) — [`fd_column`]. A block with no
//! column written out then runs exactly as often, in the same order, as NEURON runs it (see
//! [`super::newton`]), which is what a block that draws random numbers needs: a runtime call makes
//! [`block_values`] refuse, so every column of such a block is a central difference.

use super::{depends_on, inline};
use crate::mech::ir::{BinaryOp, Expr, Function, FunctionId, LocalId, MathFn, Place, Stmt};

/// NEURON's `STEP`: the smallest central-difference increment.
pub const FD_MIN_STEP: f64 = 1e-6;
/// NEURON's relative increment of a central-difference column.
pub const FD_RELATIVE_STEP: f64 = 0.02;

/// The value of each local in `outputs` after `body` has run, written out in places `body` does not
/// write (see the module doc); `None` when the block cannot be written out.
pub fn block_values(
    body: &[Stmt],
    outputs: &[LocalId],
    states: &[Place],
    functions: &[Function],
) -> Option<Vec<Expr>> {
    let mut run = Forward {
        states,
        functions,
        env: vec![],
        as_is: vec![],
    };
    run.stmts(body)?;
    outputs
        .iter()
        .map(|l| match run.lookup(&Place::Local(*l)) {
            Some(Some(e)) => Some(e.clone()),
            _ => None,
        })
        .collect()
}

/// The statements of one central-difference column `j` of NEURON's Jacobian of the residual
/// (`residual[i]` is `G_i`, read after `body` has run): `out[i]` receives `∂G_i/∂x_j`.
pub fn fd_column(
    body: &[Stmt],
    residual: &[Expr],
    xj: &Place,
    out: &[LocalId],
    new_local: &mut dyn FnMut(&str) -> LocalId,
) -> Vec<Stmt> {
    let load = |p: &Place| Expr::Load(p.clone());
    let local = |l: LocalId| Expr::Load(Place::Local(l));
    let bin = |op, a, b| Expr::Binary(op, Box::new(a), Box::new(b));
    let h = new_local("_fd_h");
    let high: Vec<LocalId> = (0..residual.len())
        .map(|i| new_local(&format!("_fd_high{i}")))
        .collect();
    // h = fmax(|0.02 x|, STEP), written as `a > STEP ? a : STEP` (fmax's value, NaN included).
    let mut s = vec![
        Stmt::Assign(
            Place::Local(h),
            Expr::Math(
                MathFn::Fabs,
                vec![bin(BinaryOp::Mul, Expr::Const(FD_RELATIVE_STEP), load(xj))],
            ),
        ),
        Stmt::Assign(
            Place::Local(h),
            Expr::Select(
                Box::new(bin(BinaryOp::Gt, local(h), Expr::Const(FD_MIN_STEP))),
                Box::new(local(h)),
                Box::new(Expr::Const(FD_MIN_STEP)),
            ),
        ),
    ];
    // x += h; G -> high
    s.push(Stmt::Assign(
        xj.clone(),
        bin(BinaryOp::Add, load(xj), local(h)),
    ));
    s.extend(body.iter().cloned());
    for (g, hi) in residual.iter().zip(&high) {
        s.push(Stmt::Assign(Place::Local(*hi), g.clone()));
    }
    // x -= 2h; column = (high - G) / (2h)
    let two_h = bin(BinaryOp::Mul, Expr::Const(2.0), local(h));
    s.push(Stmt::Assign(
        xj.clone(),
        bin(BinaryOp::Sub, load(xj), two_h.clone()),
    ));
    s.extend(body.iter().cloned());
    for ((g, hi), o) in residual.iter().zip(&high).zip(out) {
        s.push(Stmt::Assign(
            Place::Local(*o),
            bin(
                BinaryOp::Div,
                bin(BinaryOp::Sub, local(*hi), g.clone()),
                two_h.clone(),
            ),
        ));
    }
    // x += h, and the block once more there, as NEURON restores x and G.
    s.push(Stmt::Assign(
        xj.clone(),
        bin(BinaryOp::Add, load(xj), local(h)),
    ));
    s.extend(body.iter().cloned());
    s
}

/// The block run symbolically.
struct Forward<'a> {
    states: &'a [Place],
    functions: &'a [Function],
    /// Places the block has written so far: their value as an expression in places it does not
    /// write, or `None` when a statement that is not an expression wrote them (a value independent
    /// of the states, read as it is).
    env: Vec<(Place, Option<Expr>)>,
    /// Places read as they are: they must not be written after the read.
    as_is: Vec<Place>,
}

impl Forward<'_> {
    fn lookup(&self, p: &Place) -> Option<&Option<Expr>> {
        self.env.iter().rev().find(|(q, _)| q == p).map(|(_, v)| v)
    }

    fn of_states(&self, e: &Expr) -> bool {
        self.states.iter().any(|x| depends_on(e, x))
    }

    /// Whether a read of `r` may see a state, or a value the block computed from one.
    fn reads_state_dependent(&self, r: &Place) -> bool {
        self.states.iter().any(|x| overlaps(r, x))
            || self
                .env
                .iter()
                .any(|(p, v)| overlaps(p, r) && v.as_ref().is_some_and(|e| self.of_states(e)))
    }

    fn write(&mut self, p: &Place, v: Option<Expr>) -> Option<()> {
        let tracked = matches!(
            p,
            Place::Local(_)
                | Place::Column(_)
                | Place::Global(_)
                | Place::Node(_)
                | Place::Ion { .. }
        );
        if !tracked
            || self.states.iter().any(|x| overlaps(p, x))
            || self.as_is.iter().any(|r| overlaps(p, r))
        {
            return None;
        }
        if let Some(e) = &v
            && inline::size(e) > inline::MAX_NODES
        {
            return None;
        }
        self.env.retain(|(q, _)| q != p);
        self.env.push((p.clone(), v));
        Some(())
    }

    fn stmts(&mut self, stmts: &[Stmt]) -> Option<()> {
        for s in stmts {
            self.stmt(s)?;
        }
        Some(())
    }

    fn stmt(&mut self, s: &Stmt) -> Option<()> {
        match s {
            Stmt::Assign(p, e) => {
                let v = self.expr(e)?;
                self.write(p, Some(v))
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let cond = self.expr(cond)?;
                let before = self.env.clone();
                let as_is = self.as_is.clone();
                self.stmts(then)?;
                let when_true = std::mem::replace(&mut self.env, before.clone());
                let true_as_is = std::mem::replace(&mut self.as_is, as_is);
                self.stmts(otherwise)?;
                let when_false = std::mem::replace(&mut self.env, before);
                for r in true_as_is {
                    if !self.as_is.contains(&r) {
                        self.as_is.push(r);
                    }
                }
                let mut written: Vec<Place> = vec![];
                for (p, _) in when_true.iter().chain(&when_false) {
                    if !written.contains(p) {
                        written.push(p.clone());
                    }
                }
                for p in written {
                    let value_in = |env: &[(Place, Option<Expr>)]| {
                        env.iter()
                            .rev()
                            .find(|(q, _)| *q == p)
                            .map(|(_, v)| v.clone())
                    };
                    let (t, f) = (value_in(&when_true), value_in(&when_false));
                    if t == f {
                        let v = t.expect("written in a branch");
                        self.env.retain(|(q, _)| *q != p);
                        self.env.push((p, v));
                        continue;
                    }
                    let as_expr = |v: Option<Option<Expr>>, this: &mut Self| -> Option<Expr> {
                        match v {
                            Some(Some(e)) => Some(e),
                            Some(None) => None,
                            // Not written on this path: the value the place had before the `if`,
                            // which it still has after the block when nothing writes it later.
                            None => {
                                this.as_is.push(p.clone());
                                Some(Expr::Load(p.clone()))
                            }
                        }
                    };
                    let v = match (as_expr(t, self), as_expr(f, self)) {
                        (Some(t), Some(f)) => Some(Expr::Select(
                            Box::new(cond.clone()),
                            Box::new(t),
                            Box::new(f),
                        )),
                        // A value independent of the states on both paths, chosen by a condition
                        // independent of them.
                        _ if !self.of_states(&cond) => None,
                        _ => return None,
                    };
                    if let Some(e) = &v
                        && inline::size(e) > inline::MAX_NODES
                    {
                        return None;
                    }
                    self.env.retain(|(q, _)| *q != p);
                    self.env.push((p, v));
                }
                Some(())
            }
            Stmt::Return => None,
            // Not an expression: kept when it neither reads a state nor anything computed from one,
            // and does not carry a value over from one run of the block to the next (`count()`
            // with `calls = calls + 1`): NEURON's central difference runs the block more often
            // than sinew's symbolic Jacobian, so the number of runs would show.
            Stmt::Eval(_) | Stmt::While { .. } | Stmt::SolveDense { .. } => {
                let mut access = Access::default();
                access.stmt(s, self.functions, 0, true);
                if access.unknown
                    || access.accumulates()
                    || access.reads.iter().any(|r| self.reads_state_dependent(r))
                {
                    return None;
                }
                for w in access.writes {
                    self.write(&w, None)?;
                }
                Some(())
            }
        }
    }

    /// `e` written out in places the block does not write.
    fn expr(&mut self, e: &Expr) -> Option<Expr> {
        Some(match e {
            Expr::Const(_) => e.clone(),
            Expr::Load(p) => self.load(p)?,
            Expr::Unary(op, a) => Expr::Unary(*op, Box::new(self.expr(a)?)),
            Expr::Binary(op, a, b) => {
                Expr::Binary(*op, Box::new(self.expr(a)?), Box::new(self.expr(b)?))
            }
            Expr::Math(f, args) => Expr::Math(*f, self.all(args)?),
            Expr::Select(a, b, d) => Expr::Select(
                Box::new(self.expr(a)?),
                Box::new(self.expr(b)?),
                Box::new(self.expr(d)?),
            ),
            Expr::Call(id, args) => {
                let args = self.all(args)?;
                if args.iter().any(|a| self.of_states(a))
                    && let Some(body) = inline::expression_form(self.functions, *id, &args, 0)
                {
                    // What the body reads from the instance, written out too.
                    return self.expr(&body);
                }
                self.opaque_call(*id)?;
                Expr::Call(*id, args)
            }
            // Random numbers, events: NEURON's difference runs them again; so does sinew's.
            Expr::Runtime(..) => return None,
        })
    }

    fn all(&mut self, args: &[Expr]) -> Option<Vec<Expr>> {
        args.iter().map(|a| self.expr(a)).collect()
    }

    fn load(&mut self, p: &Place) -> Option<Expr> {
        let p = match p {
            Place::ColumnIndexed { base, len, index } => Place::ColumnIndexed {
                base: *base,
                len: *len,
                index: Box::new(self.expr(index)?),
            },
            Place::GlobalIndexed { base, len, index } => Place::GlobalIndexed {
                base: *base,
                len: *len,
                index: Box::new(self.expr(index)?),
            },
            _ => p.clone(),
        };
        match self.lookup(&p) {
            Some(Some(e)) => return Some(e.clone()),
            Some(None) => {}
            None => {
                let indexed =
                    matches!(p, Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. });
                // An element of an array that holds a state, or that the block wrote.
                if indexed
                    && (self.states.iter().any(|x| overlaps(&p, x))
                        || self.env.iter().any(|(q, _)| overlaps(q, &p)))
                {
                    return None;
                }
            }
        }
        self.as_is.push(p.clone());
        Some(Expr::Load(p))
    }

    /// A FUNCTION that stays a call: it must not write outside its frame, nor read a state or a
    /// place the block wrote (it would read the value at the time of the call, which the Jacobian,
    /// computed after the block, may not see).
    fn opaque_call(&mut self, id: FunctionId) -> Option<()> {
        let mut access = Access::default();
        access.call(id, self.functions, 0);
        if access.unknown || !access.writes.is_empty() {
            return None;
        }
        for r in access.reads {
            if self.states.iter().any(|x| overlaps(&r, x))
                || self.env.iter().any(|(q, _)| overlaps(q, &r))
            {
                return None;
            }
            self.as_is.push(r);
        }
        Some(())
    }
}

/// Whether a write of `a` may change what a read of `b` sees (or the other way round).
fn overlaps(a: &Place, b: &Place) -> bool {
    use Place::*;
    let in_range = |base: u32, len: u32, c: u32| c >= base && c < base + len;
    match (a, b) {
        (Local(x), Local(y)) => x == y,
        (Local(_), _) | (_, Local(_)) => false,
        // A POINTER is taken to point outside the instance's own variables (as the explicit rule
        // always took it); writes through one are not written out (`Forward::write`).
        (Pointer(x), Pointer(y)) => x == y,
        (Pointer(_), _) | (_, Pointer(_)) => false,
        (ColumnIndexed { base, len, .. }, Column(c))
        | (Column(c), ColumnIndexed { base, len, .. }) => in_range(*base, *len, *c),
        (GlobalIndexed { base, len, .. }, Global(g))
        | (Global(g), GlobalIndexed { base, len, .. }) => in_range(*base, *len, *g),
        (
            ColumnIndexed {
                base: b1, len: l1, ..
            },
            ColumnIndexed {
                base: b2, len: l2, ..
            },
        )
        | (
            GlobalIndexed {
                base: b1, len: l1, ..
            },
            GlobalIndexed {
                base: b2, len: l2, ..
            },
        ) => b1 < &(b2 + l2) && b2 < &(b1 + l1),
        _ => a == b,
    }
}

/// The places a statement or a call reads and writes: the caller's locals at the top level, and
/// everything outside the frame of the FUNCTIONs and PROCEDUREs it calls, transitively. `unknown`
/// when that cannot be told: a runtime call (random numbers, events), `return` at the top level,
/// calls nested deeper than [`inline::MAX_DEPTH`].
#[derive(Default)]
struct Access {
    reads: Vec<Place>,
    writes: Vec<Place>,
    unknown: bool,
    /// Places outside the block's locals written on every path so far, in the order of execution.
    written: Vec<Place>,
    /// Places outside the block's locals read before they were written on every path.
    read_first: Vec<Place>,
}

impl Access {
    /// Whether the statement reads a place outside the block's locals before writing it (the value
    /// an earlier run left there): running it more or fewer times then changes what it leaves.
    fn accumulates(&self) -> bool {
        (self.read_first.iter()).any(|r| self.writes.iter().any(|w| overlaps(w, r)))
    }

    /// Runs `f` as a branch that may not be taken: what it writes is not written on every path.
    fn branch(&mut self, f: impl FnOnce(&mut Self)) -> Vec<Place> {
        let before = self.written.clone();
        f(self);
        std::mem::replace(&mut self.written, before)
    }

    fn place(&mut self, p: &Place, top: bool, functions: &[Function], depth: usize, write: bool) {
        if let Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } = p {
            self.expr(index, functions, depth, top);
        }
        if matches!(p, Place::Local(_)) && !top {
            return;
        }
        if !matches!(p, Place::Local(_)) {
            if write {
                if !self.written.contains(p) {
                    self.written.push(p.clone());
                }
            } else if !self.written.contains(p) && !self.read_first.contains(p) {
                self.read_first.push(p.clone());
            }
        }
        let set = if write {
            &mut self.writes
        } else {
            &mut self.reads
        };
        if !set.contains(p) {
            set.push(p.clone());
        }
    }

    fn expr(&mut self, e: &Expr, functions: &[Function], depth: usize, top: bool) {
        match e {
            Expr::Const(_) => {}
            Expr::Load(p) => self.place(p, top, functions, depth, false),
            Expr::Unary(_, a) => self.expr(a, functions, depth, top),
            Expr::Binary(_, a, b) => {
                self.expr(a, functions, depth, top);
                self.expr(b, functions, depth, top);
            }
            Expr::Math(_, args) => args
                .iter()
                .for_each(|a| self.expr(a, functions, depth, top)),
            Expr::Select(a, b, d) => {
                self.expr(a, functions, depth, top);
                self.branch(|s| s.expr(b, functions, depth, top));
                self.branch(|s| s.expr(d, functions, depth, top));
            }
            Expr::Call(id, args) => {
                args.iter()
                    .for_each(|a| self.expr(a, functions, depth, top));
                self.call(*id, functions, depth + 1);
            }
            Expr::Runtime(..) => self.unknown = true,
        }
    }

    fn call(&mut self, id: FunctionId, functions: &[Function], depth: usize) {
        match functions.get(id as usize) {
            Some(f) if depth <= inline::MAX_DEPTH => {
                for s in &f.body {
                    self.stmt(s, functions, depth, false);
                }
            }
            _ => self.unknown = true,
        }
    }

    fn stmt(&mut self, s: &Stmt, functions: &[Function], depth: usize, top: bool) {
        match s {
            Stmt::Assign(p, e) => {
                self.expr(e, functions, depth, top);
                self.place(p, top, functions, depth, true);
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                self.expr(cond, functions, depth, top);
                let when_true =
                    self.branch(|a| then.iter().for_each(|s| a.stmt(s, functions, depth, top)));
                let when_false = self
                    .branch(|a| (otherwise.iter()).for_each(|s| a.stmt(s, functions, depth, top)));
                // Written on both paths: written after the `if`.
                for p in when_true {
                    if when_false.contains(&p) && !self.written.contains(&p) {
                        self.written.push(p);
                    }
                }
            }
            Stmt::While { cond, body } => {
                self.expr(cond, functions, depth, top);
                self.branch(|a| body.iter().for_each(|s| a.stmt(s, functions, depth, top)));
            }
            Stmt::Eval(e) => self.expr(e, functions, depth, top),
            Stmt::SolveDense { a, b, out, .. } => {
                for e in a.iter().chain(b) {
                    self.expr(e, functions, depth, top);
                }
                for l in out {
                    self.place(&Place::Local(*l), top, functions, depth, true);
                }
            }
            // A FUNCTION's `return` ends its own body; at the top level it would end the block.
            Stmt::Return => self.unknown |= top,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp(e: Expr) -> Expr {
        Expr::Math(MathFn::Exp, vec![e])
    }

    #[test]
    fn a_local_assigned_from_a_state_is_written_out() {
        // LOCAL a   a = exp(-m)   m' = a - m   (m: column 0, a: local 0, f: local 1)
        let m = Place::Column(0);
        let body = vec![
            Stmt::Assign(
                Place::Local(0),
                exp(Expr::Unary(
                    crate::mech::ir::UnaryOp::Neg,
                    Box::new(Expr::Load(m.clone())),
                )),
            ),
            Stmt::Assign(
                Place::Local(1),
                Expr::Binary(
                    BinaryOp::Sub,
                    Box::new(Expr::Load(Place::Local(0))),
                    Box::new(Expr::Load(m.clone())),
                ),
            ),
        ];
        let f =
            block_values(&body, &[1], std::slice::from_ref(&m), &[]).expect("straight-line block");
        assert!(depends_on(&f[0], &m));
        assert!(!depends_on(&f[0], &Place::Local(0)));
    }

    #[test]
    fn a_later_write_of_a_place_read_as_it_is_refuses() {
        // f = a (read as it is), then a = 1: the Jacobian after the block would see the new a.
        let m = Place::Column(0);
        let body = vec![
            Stmt::Assign(
                Place::Local(1),
                Expr::Binary(
                    BinaryOp::Mul,
                    Box::new(Expr::Load(Place::Column(3))),
                    Box::new(Expr::Load(m.clone())),
                ),
            ),
            Stmt::Assign(Place::Column(3), Expr::Const(1.0)),
        ];
        assert!(block_values(&body, &[1], std::slice::from_ref(&m), &[]).is_none());
        // Writing a state refuses too.
        let writes_state = vec![Stmt::Assign(m.clone(), Expr::Const(0.0))];
        assert!(block_values(&writes_state, &[], &[m], &[]).is_none());
    }
}
