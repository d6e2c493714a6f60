//! Newton's method on a small dense system `G(x) = 0`, lowered to IR: derivimplicit (backward Euler
//! on a DERIVATIVE block), sparse (backward Euler on a KINETIC scheme), NONLINEAR and LINEAR blocks
//! and STEADYSTATE all build a [`System`] and get one of two loops.
//!
//! [`newton_loop`] (NONLINEAR and LINEAR blocks) stops on the step size:
//!
//! ```text
//! iter = 0; done = 0
//! while done == 0 {
//!     <body>                      (the block's statements: fills the locals G and J read)
//!     solve J · delta = -G        (Stmt::SolveDense)
//!     x += delta
//!     iter += 1
//!     done = all |delta_i| <= TOL · (1 + |x_i|)
//!     if done == 0 && iter >= MAX_ITER { fail(NoConvergence, iter); done = 1 }
//! }
//! ```
//! A linear system converges after the second iteration (the first one solves it, the second sees a
//! zero step).
//!
//! [`sparse_loop`] (KINETIC blocks: METHOD sparse, and the pieces of STEADYSTATE sparse, which
//! lowering strings together as NEURON's `_ss_sparse_thread` does): one call of NEURON 9.0.2's
//! `sparse_thread` (sparse_thread.hpp, constants from errcodes.hpp). A scheme nocmodl calls linear
//! (`_linmat` 1: no reaction side with more than one molecule) gets exactly one update; any other
//! stops when the summed absolute change of the last update is at most CONVERGE, clamps a state
//! that went negative to 0 after each update, and fails after more than MAXSTEPS + 1 updates. The
//! block runs once more at the answer, as NEURON calls it once more after the loop, so what it
//! assigns (`cai = ca`, a pump current from f_flux) belongs to the final states:
//!
//! ```text
//! iter = 0; done = 0
//! while done == 0 {
//!     <body>; solve J · delta = -G
//!     err = 0
//!     for each i { x_i += delta_i; if !linear && x_i < 0 { x_i = 0 }; err += |delta_i| }
//!     iter += 1
//!     if linear { done = 1 }
//!     else if iter > MAXSTEPS + 1 { fail(NoConvergence, iter); done = 1 }
//!     else { done = !(err > CONVERGE) }
//! }
//! <body>
//! ```
//!
//! [`neuron_newton_loop`] (derivimplicit): the iteration of NEURON 9.0.2's `nrn_newton_thread`
//! (newton_thread.hpp, constants from errcodes.hpp). After each update G is evaluated at the new x,
//! and the loop stops when the update was small relative to x *and* the new residual is small; the
//! Jacobian is recomputed only when the last update changed some x_i by more than MAXCHANGE (chord
//! iterations otherwise):
//!
//! ```text
//! iter = 0; done = 0; change_ok = 0; rebuild = 1
//! while done == 0 {
//!     <body>                      (G at the current x)
//!     done = iter > 0 && change_ok && all |G_i| <= ZERO
//!     if done == 0 {
//!         if iter >= MAX_ITER { fail(NoConvergence, iter); done = 1 }
//!         else {
//!             if rebuild { <jacobian body> }          (J at the current x)
//!             solve J · delta = -G
//!             change_ok = all (|x_i| <= ZERO || |delta_i / x_i| <= CONVERGE)   (x before the update)
//!             rebuild = any (|x_i| > ZERO && !(|delta_i / x_i| <= MAXCHANGE))
//!             x += delta
//!             iter += 1
//!         }
//!     }
//! }
//! ```
//! For finite steps `change_ok` is NEURON's `max_i |Δx_i / x_i| (over |x_i| > ZERO) <= CONVERGE`. It
//! is written per element so that a NaN step fails it, which deliberately differs from NEURON: its
//! maximum is kept with `temp > change`, which a NaN never is, so NEURON ignores a NaN element (of
//! the change and of |G| alike) and can stop on a NaN x; sinew runs on to MAX_ITER and reports
//! `NoConvergence`. There is always at least one update, as in NEURON, and the body runs once more
//! than there are updates (the last run supplies the residual of the test). NEURON's Jacobian is a
//! central difference over the whole block; sinew's is symbolic where the block can be written out
//! as expressions, and NEURON's central difference per column where it cannot
//! (`super::derivimplicit`). The Jacobian's statements run only when the chord iteration rebuilds it.
//!
//! When every column is NEURON's central difference (a block that cannot be written out: one that
//! draws random numbers, through RANDOM variables or scop_random/normrand/..., or that counts its
//! runs), the block runs exactly as NEURON runs it, so that its draws and effects line up: NEURON's
//! first iteration builds the Jacobian before it runs the block at x (the last run of the last
//! column, at x, gives the residual it solves with), and nocmodl's generated function runs the
//! block's statements once more after `nrn_newton_thread` returns. So the body is skipped at the top
//! of the first iteration and runs once after the loop:
//!
//! ```text
//! while done == 0 {
//!     if iter > 0 { <body>; done = change_ok && all |G_i| <= ZERO }
//!     if done == 0 { ... as above ... }
//! }
//! <body>
//! ```
//! NEURON then runs the block 3·n times per Jacobian (at x_j + h, x_j + h - 2h and x_j + h - 2h + h
//! for each column j), once after each update and once after the loop: 3·n·(Jacobians) + updates + 1
//! times a step. Without effects the values are the same either way; with a symbolic column the
//! block runs at the top of every iteration and not after the loop.

use super::{bin, c, load, neg};
use crate::mech::ir::{BinaryOp, Expr, FailCode, LocalId, MathFn, Place, RuntimeFn, Stmt, UnaryOp};

/// Relative step size below which the step-size rule stops.
pub const TOL: f64 = 1e-10;
/// Iterations before giving up with `FailCode::NoConvergence`.
pub const MAX_ITER: f64 = 50.0;
/// NEURON's `CONVERGE`: the largest relative change of the last update for the NEURON rule.
pub const NEURON_CONVERGE: f64 = 1e-6;
/// NEURON's `MAXSTEPS`: sparse fails on the update after MAXSTEPS + 1 updates.
pub const NEURON_MAXSTEPS: f64 = 20.0;
/// NEURON's `ZERO`: the largest |G_i| at the new x, and the |x_i| below which an element's relative
/// change is not counted.
pub const NEURON_ZERO: f64 = 1e-8;
/// NEURON's `MAXCHANGE`: the Jacobian is rebuilt after an update that changed some x_i by more than
/// this fraction.
pub const NEURON_MAXCHANGE: f64 = 0.05;

pub struct System {
    pub unknowns: Vec<Place>,
    /// Statements run at the top of every iteration (they compute what `residual`/`jacobian` read).
    pub body: Vec<Stmt>,
    pub residual: Vec<Expr>,
    /// Row-major `n × n`: dG_i / dx_j.
    pub jacobian: Vec<Expr>,
}

/// NEURON's sparse loop (a KINETIC block's METHOD sparse); `linear` is nocmodl's `_linmat`.
pub fn sparse_loop(
    sys: System,
    linear: bool,
    new_local: &mut dyn FnMut(&str) -> LocalId,
) -> Vec<Stmt> {
    let n = sys.unknowns.len();
    let iter = new_local("_newton_iter");
    let done = new_local("_newton_done");
    let err = new_local("_sparse_err");
    let delta: Vec<LocalId> = (0..n).map(|i| new_local(&format!("_delta{i}"))).collect();
    let final_body = sys.body.clone();
    let mut body = sys.body;
    body.push(solve(sys.jacobian, sys.residual, &delta));
    body.push(Stmt::Assign(Place::Local(err), c(0.0)));
    for (x, d) in sys.unknowns.iter().zip(&delta) {
        body.push(Stmt::Assign(
            x.clone(),
            bin(BinaryOp::Add, load(x), local(*d)),
        ));
        if !linear {
            // As NEURON does: a Newton step of a nonlinear scheme can overshoot below zero.
            body.push(Stmt::If {
                cond: bin(BinaryOp::Lt, load(x), c(0.0)),
                then: vec![Stmt::Assign(x.clone(), c(0.0))],
                otherwise: vec![],
            });
        }
        body.push(Stmt::Assign(
            Place::Local(err),
            bin(BinaryOp::Add, local(err), fabs(local(*d))),
        ));
    }
    body.push(increment(iter));
    if linear {
        body.push(Stmt::Assign(Place::Local(done), c(1.0)));
    } else {
        body.push(Stmt::If {
            cond: bin(BinaryOp::Gt, local(iter), c(NEURON_MAXSTEPS + 1.0)),
            then: vec![
                no_convergence(iter),
                Stmt::Assign(Place::Local(done), c(1.0)),
            ],
            // Written as not(err > CONVERGE) so that a NaN change ends the loop, as in NEURON.
            otherwise: vec![Stmt::Assign(
                Place::Local(done),
                Expr::Unary(
                    UnaryOp::Not,
                    Box::new(bin(BinaryOp::Gt, local(err), c(NEURON_CONVERGE))),
                ),
            )],
        });
    }
    let mut out = vec![
        Stmt::Assign(Place::Local(iter), c(0.0)),
        Stmt::Assign(Place::Local(done), c(0.0)),
        Stmt::While {
            cond: bin(BinaryOp::Eq, local(done), c(0.0)),
            body,
        },
    ];
    out.extend(final_body);
    out
}

fn local(l: LocalId) -> Expr {
    load(&Place::Local(l))
}

fn fabs(e: Expr) -> Expr {
    Expr::Math(MathFn::Fabs, vec![e])
}

/// `a && b`, or `b` alone when there is no `a` yet.
fn and(a: Option<Expr>, b: Expr) -> Expr {
    match a {
        None => b,
        Some(a) => bin(BinaryOp::And, a, b),
    }
}

fn increment(l: LocalId) -> Stmt {
    Stmt::Assign(Place::Local(l), bin(BinaryOp::Add, local(l), c(1.0)))
}

fn solve(sys_jacobian: Vec<Expr>, residual: Vec<Expr>, delta: &[LocalId]) -> Stmt {
    Stmt::SolveDense {
        n: delta.len() as u32,
        a: sys_jacobian,
        b: residual.into_iter().map(neg).collect(),
        out: delta.to_vec(),
    }
}

fn no_convergence(iter: LocalId) -> Stmt {
    Stmt::Eval(Expr::Runtime(
        RuntimeFn::Fail,
        vec![c(FailCode::NoConvergence as u32 as f64), local(iter)],
    ))
}

/// The step-size loop (NONLINEAR and LINEAR blocks).
pub fn newton_loop(sys: System, new_local: &mut dyn FnMut(&str) -> LocalId) -> Vec<Stmt> {
    let n = sys.unknowns.len();
    let iter = new_local("_newton_iter");
    let done = new_local("_newton_done");
    let delta: Vec<LocalId> = (0..n).map(|i| new_local(&format!("_delta{i}"))).collect();
    let mut body = sys.body;
    body.push(solve(sys.jacobian, sys.residual, &delta));
    let mut converged: Option<Expr> = None;
    for (x, d) in sys.unknowns.iter().zip(&delta) {
        body.push(Stmt::Assign(
            x.clone(),
            bin(BinaryOp::Add, load(x), local(*d)),
        ));
        let small = bin(
            BinaryOp::Le,
            fabs(local(*d)),
            bin(
                BinaryOp::Mul,
                c(TOL),
                bin(BinaryOp::Add, c(1.0), fabs(load(x))),
            ),
        );
        converged = Some(and(converged, small));
    }
    body.push(increment(iter));
    body.push(Stmt::Assign(
        Place::Local(done),
        converged.unwrap_or(c(1.0)),
    ));
    body.push(Stmt::If {
        cond: bin(
            BinaryOp::And,
            bin(BinaryOp::Eq, local(done), c(0.0)),
            bin(BinaryOp::Ge, local(iter), c(MAX_ITER)),
        ),
        then: vec![
            no_convergence(iter),
            Stmt::Assign(Place::Local(done), c(1.0)),
        ],
        otherwise: vec![],
    });
    vec![
        Stmt::Assign(Place::Local(iter), c(0.0)),
        Stmt::Assign(Place::Local(done), c(0.0)),
        Stmt::While {
            cond: bin(BinaryOp::Eq, local(done), c(0.0)),
            body,
        },
    ]
}

/// NEURON's loop (derivimplicit). `jacobian_body` computes what `sys.jacobian` reads; it runs after
/// `sys.body` (so it may read what the body computed) and only when the Jacobian is rebuilt.
///
/// `as_neuron_runs`: every column of the Jacobian is NEURON's central difference
/// (`super::derivimplicit::fd_column`, which ends on a run of the block at x), and the block runs
/// exactly as often and in the same order as `nrn_newton_thread` runs it: not at the top of the
/// first iteration (NEURON's first Jacobian, whose last run gives the residual it solves with, comes
/// first), once after every update, and once more after the loop, as nocmodl's generated function
/// runs its own statements after `nrn_newton_thread` returns. A block that draws random numbers or
/// counts its runs then sees NEURON's sequence of runs; one with no effects gets the same values
/// either way.
pub fn neuron_newton_loop(
    sys: System,
    jacobian_body: Vec<Stmt>,
    as_neuron_runs: bool,
    new_local: &mut dyn FnMut(&str) -> LocalId,
) -> Vec<Stmt> {
    let n = sys.unknowns.len();
    let iter = new_local("_newton_iter");
    let done = new_local("_newton_done");
    let change_ok = new_local("_newton_change_ok");
    let rebuild = new_local("_newton_rebuild");
    let delta: Vec<LocalId> = (0..n).map(|i| new_local(&format!("_delta{i}"))).collect();

    // The test, on the residual the body just computed at the current x.
    let mut residual_ok = None;
    for g in &sys.residual {
        residual_ok = Some(and(
            residual_ok,
            bin(BinaryOp::Le, fabs(g.clone()), c(NEURON_ZERO)),
        ));
    }
    let converged = bin(
        BinaryOp::And,
        bin(
            BinaryOp::And,
            bin(BinaryOp::Gt, local(iter), c(0.0)),
            local(change_ok),
        ),
        residual_ok.unwrap_or(c(1.0)),
    );

    // One update: the relative change is measured against x before it moves, as NEURON does.
    let mut update = vec![];
    if !jacobian_body.is_empty() {
        update.push(Stmt::If {
            cond: bin(BinaryOp::Ne, local(rebuild), c(0.0)),
            then: jacobian_body,
            otherwise: vec![],
        });
    }
    update.push(solve(sys.jacobian, sys.residual, &delta));
    let mut small_change = None;
    let mut large_change = None;
    for (x, d) in sys.unknowns.iter().zip(&delta) {
        let counted = bin(BinaryOp::Gt, fabs(load(x)), c(NEURON_ZERO));
        let relative = fabs(bin(BinaryOp::Div, local(*d), load(x)));
        let small = bin(BinaryOp::Le, relative.clone(), c(NEURON_CONVERGE));
        small_change = Some(and(
            small_change,
            bin(
                BinaryOp::Or,
                Expr::Unary(UnaryOp::Not, Box::new(counted.clone())),
                small,
            ),
        ));
        let not_large = bin(BinaryOp::Le, relative, c(NEURON_MAXCHANGE));
        let large = bin(
            BinaryOp::And,
            counted,
            Expr::Unary(UnaryOp::Not, Box::new(not_large)),
        );
        large_change = Some(match large_change {
            None => large,
            Some(prev) => bin(BinaryOp::Or, prev, large),
        });
    }
    update.push(Stmt::Assign(
        Place::Local(change_ok),
        small_change.unwrap_or(c(1.0)),
    ));
    update.push(Stmt::Assign(
        Place::Local(rebuild),
        large_change.unwrap_or(c(0.0)),
    ));
    for (x, d) in sys.unknowns.iter().zip(&delta) {
        update.push(Stmt::Assign(
            x.clone(),
            bin(BinaryOp::Add, load(x), local(*d)),
        ));
    }
    update.push(increment(iter));

    // NEURON runs the block once more after the loop (see above).
    let after = if as_neuron_runs {
        sys.body.clone()
    } else {
        vec![]
    };
    let mut check = sys.body;
    check.push(Stmt::Assign(Place::Local(done), converged));
    let mut body = if as_neuron_runs {
        // Not before the first update: the first Jacobian's runs come first.
        vec![Stmt::If {
            cond: bin(BinaryOp::Gt, local(iter), c(0.0)),
            then: check,
            otherwise: vec![],
        }]
    } else {
        check
    };
    body.push(Stmt::If {
        cond: bin(BinaryOp::Eq, local(done), c(0.0)),
        then: vec![Stmt::If {
            cond: bin(BinaryOp::Ge, local(iter), c(MAX_ITER)),
            then: vec![
                no_convergence(iter),
                Stmt::Assign(Place::Local(done), c(1.0)),
            ],
            otherwise: update,
        }],
        otherwise: vec![],
    });
    let mut out = vec![
        Stmt::Assign(Place::Local(iter), c(0.0)),
        Stmt::Assign(Place::Local(done), c(0.0)),
        Stmt::Assign(Place::Local(change_ok), c(0.0)),
        Stmt::Assign(Place::Local(rebuild), c(1.0)),
        Stmt::While {
            cond: bin(BinaryOp::Eq, local(done), c(0.0)),
            body,
        },
    ];
    out.extend(after);
    out
}
