//! Which kernels assign a column on every run: a sensed value written into such a column from
//! outside (link.toml) would not last the step.

use super::ir::{Expr, KernelKind, Mechanism, Place, Stmt};

/// Calls are followed this many levels deep; deeper ones count as not writing.
const MAX_DEPTH: u32 = 8;

impl Mechanism {
    /// The per-step block (its NMODL name) that assigns column `col` on every path through it, if
    /// any: BEFORE BREAKPOINT, BREAKPOINT, the blocks it SOLVEs, AFTER SOLVE, BEFORE STEP. A write
    /// only under an IF taken one way, in a loop (which may run no time) or in a call more than
    /// [`MAX_DEPTH`] levels down is not seen: `None` may be a miss, `Some` is certain.
    pub fn assigns_every_step(&self, col: u32) -> Option<&'static str> {
        let blocks = [
            (KernelKind::BeforeBreakpoint, "BEFORE BREAKPOINT"),
            (KernelKind::Current, "BREAKPOINT"),
            (KernelKind::State, "BREAKPOINT (or a block it SOLVEs)"),
            (KernelKind::AfterSolve, "AFTER SOLVE"),
            (KernelKind::BeforeStep, "BEFORE STEP"),
        ];
        let (_, block) = blocks.into_iter().find(|(kind, _)| {
            self.kernel(*kind)
                .is_some_and(|k| always_writes(self, &k.body, col, 0))
        })?;
        Some(block)
    }
}

impl Mechanism {
    /// Whether the state update (the State kernel, with what it calls) assigns column `col`
    /// anywhere, on any path: for a STATE, that it has an equation there (a STATE solved inside a
    /// Newton loop or under an IF is not seen by [`Mechanism::assigns_every_step`]).
    pub fn state_update_may_assign(&self, col: u32) -> bool {
        self.kernel(KernelKind::State)
            .is_some_and(|k| may_write(self, &k.body, col, 0))
    }
}

/// Whether `stmts` assign column `col` on some path (calls followed [`MAX_DEPTH`] levels).
fn may_write(ir: &Mechanism, stmts: &[Stmt], col: u32, depth: u32) -> bool {
    let in_expr = |e: &Expr| expr_may_write(ir, e, col, depth);
    depth <= MAX_DEPTH
        && stmts.iter().any(|s| match s {
            Stmt::Assign(place, e) => *place == Place::Column(col) || in_expr(e),
            Stmt::Eval(e) => in_expr(e),
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                in_expr(cond)
                    || may_write(ir, then, col, depth)
                    || may_write(ir, otherwise, col, depth)
            }
            Stmt::While { cond, body } => in_expr(cond) || may_write(ir, body, col, depth),
            Stmt::SolveDense { .. } | Stmt::Return => false,
        })
}

/// Whether evaluating `e` may call a function that assigns column `col`.
fn expr_may_write(ir: &Mechanism, e: &Expr, col: u32, depth: u32) -> bool {
    match e {
        Expr::Const(_) | Expr::Load(_) => false,
        Expr::Unary(_, a) => expr_may_write(ir, a, col, depth),
        Expr::Binary(_, a, b) => {
            expr_may_write(ir, a, col, depth) || expr_may_write(ir, b, col, depth)
        }
        Expr::Select(c, a, b) => [c, a, b].iter().any(|x| expr_may_write(ir, x, col, depth)),
        Expr::Math(_, args) | Expr::Runtime(_, args) => {
            args.iter().any(|a| expr_may_write(ir, a, col, depth))
        }
        Expr::Call(f, args) => {
            args.iter().any(|a| expr_may_write(ir, a, col, depth))
                || (ir.functions.get(*f as usize))
                    .is_some_and(|f| may_write(ir, &f.body, col, depth + 1))
        }
    }
}

/// Whether running `stmts` to their end assigns column `col` on every path (a write inside an `if`
/// counts only when both branches make it).
fn always_writes(ir: &Mechanism, stmts: &[Stmt], col: u32, depth: u32) -> bool {
    if depth > MAX_DEPTH {
        return false;
    }
    for s in stmts {
        match s {
            Stmt::Assign(place, e) => {
                if *place == Place::Column(col) || expr_always_writes(ir, e, col, depth) {
                    return true;
                }
            }
            Stmt::Eval(e) => {
                if expr_always_writes(ir, e, col, depth) {
                    return true;
                }
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                if expr_always_writes(ir, cond, col, depth)
                    || (always_writes(ir, then, col, depth)
                        && always_writes(ir, otherwise, col, depth))
                {
                    return true;
                }
                if returns(then) || returns(otherwise) {
                    return false;
                }
            }
            Stmt::While { cond, body } => {
                if expr_always_writes(ir, cond, col, depth) {
                    return true;
                }
                if returns(body) {
                    return false;
                }
            }
            Stmt::SolveDense { .. } => {}
            Stmt::Return => return false,
        }
    }
    false
}

/// Whether `stmts` may return early (the statements after them then need not run).
fn returns(stmts: &[Stmt]) -> bool {
    stmts.iter().any(|s| match s {
        Stmt::Return => true,
        Stmt::If {
            then, otherwise, ..
        } => returns(then) || returns(otherwise),
        Stmt::While { body, .. } => returns(body),
        _ => false,
    })
}

/// Whether evaluating `e` always calls a function that always assigns column `col`.
fn expr_always_writes(ir: &Mechanism, e: &Expr, col: u32, depth: u32) -> bool {
    match e {
        Expr::Const(_) | Expr::Load(_) => false,
        Expr::Unary(_, a) => expr_always_writes(ir, a, col, depth),
        Expr::Binary(_, a, b) => {
            expr_always_writes(ir, a, col, depth) || expr_always_writes(ir, b, col, depth)
        }
        Expr::Math(_, args) | Expr::Runtime(_, args) => {
            args.iter().any(|a| expr_always_writes(ir, a, col, depth))
        }
        Expr::Call(f, args) => {
            args.iter().any(|a| expr_always_writes(ir, a, col, depth))
                || ir
                    .functions
                    .get(*f as usize)
                    .is_some_and(|f| always_writes(ir, &f.body, col, depth + 1))
        }
        // only the condition is evaluated every time
        Expr::Select(c, _, _) => expr_always_writes(ir, c, col, depth),
    }
}
