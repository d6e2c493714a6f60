//! Newton's method on a small dense system `G(x) = 0`, lowered to IR: derivimplicit (backward Euler
//! on a DERIVATIVE block), sparse (backward Euler on a KINETIC scheme), NONLINEAR and LINEAR blocks
//! and STEADYSTATE all build a [`System`] and get the same loop:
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

use super::{bin, c, load, neg};
use crate::mech::ir::{BinaryOp, Expr, FailCode, LocalId, MathFn, Place, RuntimeFn, Stmt};

/// Relative step size below which Newton stops.
pub const TOL: f64 = 1e-10;
/// Iterations before giving up with `FailCode::NoConvergence`.
pub const MAX_ITER: f64 = 50.0;

pub struct System {
    pub unknowns: Vec<Place>,
    /// Statements run at the top of every iteration (they compute what `residual`/`jacobian` read).
    pub body: Vec<Stmt>,
    pub residual: Vec<Expr>,
    /// Row-major `n × n`: dG_i / dx_j.
    pub jacobian: Vec<Expr>,
}

pub fn newton_loop(sys: System, new_local: &mut dyn FnMut(&str) -> LocalId) -> Vec<Stmt> {
    let n = sys.unknowns.len();
    let iter = new_local("_newton_iter");
    let done = new_local("_newton_done");
    let delta: Vec<LocalId> = (0..n).map(|i| new_local(&format!("_delta{i}"))).collect();
    let mut body = sys.body;
    body.push(Stmt::SolveDense {
        n: n as u32,
        a: sys.jacobian,
        b: sys.residual.into_iter().map(neg).collect(),
        out: delta.clone(),
    });
    let mut converged: Option<Expr> = None;
    for (x, d) in sys.unknowns.iter().zip(&delta) {
        body.push(Stmt::Assign(
            x.clone(),
            bin(BinaryOp::Add, load(x), load(&Place::Local(*d))),
        ));
        let small = bin(
            BinaryOp::Le,
            Expr::Math(MathFn::Fabs, vec![load(&Place::Local(*d))]),
            bin(
                BinaryOp::Mul,
                c(TOL),
                bin(
                    BinaryOp::Add,
                    c(1.0),
                    Expr::Math(MathFn::Fabs, vec![load(x)]),
                ),
            ),
        );
        converged = Some(match converged {
            None => small,
            Some(prev) => bin(BinaryOp::And, prev, small),
        });
    }
    body.push(Stmt::Assign(
        Place::Local(iter),
        bin(BinaryOp::Add, load(&Place::Local(iter)), c(1.0)),
    ));
    body.push(Stmt::Assign(
        Place::Local(done),
        converged.unwrap_or(c(1.0)),
    ));
    body.push(Stmt::If {
        cond: bin(
            BinaryOp::And,
            bin(BinaryOp::Eq, load(&Place::Local(done)), c(0.0)),
            bin(BinaryOp::Ge, load(&Place::Local(iter)), c(MAX_ITER)),
        ),
        then: vec![
            Stmt::Eval(Expr::Runtime(
                RuntimeFn::Fail,
                vec![
                    c(FailCode::NoConvergence as u32 as f64),
                    load(&Place::Local(iter)),
                ],
            )),
            Stmt::Assign(Place::Local(done), c(1.0)),
        ],
        otherwise: vec![],
    });
    vec![
        Stmt::Assign(Place::Local(iter), c(0.0)),
        Stmt::Assign(Place::Local(done), c(0.0)),
        Stmt::While {
            cond: bin(BinaryOp::Eq, load(&Place::Local(done)), c(0.0)),
            body,
        },
    ]
}
