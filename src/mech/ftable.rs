//! FUNCTION_TABLE: a function of one or two arguments whose values the model supplies at run time
//! (NEURON: `table_<name>(...)` from hoc/Python). It lowers to globals the model file fills and an IR
//! function that interpolates in them, so back ends need nothing new.
//!
//! Layout (the contract with the simulator, also described at [`crate::mech::ir::Global`]):
//!
//! - one argument `f(x)`: `_ft_f_n` (number of points; 0 = not supplied), `_ft_f_x[CAP_1D]`
//!   (increasing abscissae) and `_ft_f_y[CAP_1D]`; a constant table is `n = 1`;
//! - two arguments `f(x1, x2)`: `_ft_f_n1`, `_ft_f_n2`, `_ft_f_x1[CAP_2D]`, `_ft_f_x2[CAP_2D]` and
//!   `_ft_f_y[CAP_2D²]`, row-major (`y[i1·n2 + i2]`).
//!
//! Lookup: linear (bilinear) interpolation between the neighbouring points, the end values outside
//! the range (NEURON's behaviour). Calling a table that was never supplied records
//! `FailCode::IndexOutOfRange` with value 0 (an index into an empty table) and returns 0.

use super::ir::{
    BinaryOp, Expr, FailCode, Function, GlobalId, LocalId, MathFn, Place, RuntimeFn, Stmt,
};
use super::solve::{add, bin, c, load, mul, sub};

/// Points a one-argument table can hold.
pub const CAP_1D: u32 = 1000;
/// Points per axis of a two-argument table.
pub const CAP_2D: u32 = 100;

/// Where one axis lives: the point count, the abscissae.
pub struct Axis {
    pub n: GlobalId,
    pub x: GlobalId,
    pub cap: u32,
}

fn local(l: LocalId) -> Place {
    Place::Local(l)
}

fn at(base: GlobalId, cap: u32, index: Expr) -> Expr {
    Expr::Load(Place::GlobalIndexed {
        base,
        len: cap,
        index: Box::new(index),
    })
}

/// Statements that set `lo`, `hi` (point indices) and `f` (weight of `hi`, in [0, 1]) for `x` on
/// `axis`, clamped to the end points; `mid` is scratch.
fn locate(axis: &Axis, x: Expr, lo: LocalId, hi: LocalId, f: LocalId, mid: LocalId) -> Vec<Stmt> {
    let n = load(&Place::Global(axis.n));
    let xs = |i: Expr| at(axis.x, axis.cap, i);
    let set = |l: LocalId, e: Expr| Stmt::Assign(local(l), e);
    let last = sub(n.clone(), c(1.0));
    let search = vec![
        set(lo, c(0.0)),
        set(hi, last.clone()),
        Stmt::While {
            cond: bin(
                BinaryOp::Gt,
                sub(load(&local(hi)), load(&local(lo))),
                c(1.0),
            ),
            body: vec![
                set(
                    mid,
                    Expr::Math(
                        MathFn::Floor,
                        vec![bin(
                            BinaryOp::Div,
                            add(load(&local(lo)), load(&local(hi))),
                            c(2.0),
                        )],
                    ),
                ),
                Stmt::If {
                    cond: bin(BinaryOp::Le, xs(load(&local(mid))), x.clone()),
                    then: vec![set(lo, load(&local(mid)))],
                    otherwise: vec![set(hi, load(&local(mid)))],
                },
            ],
        },
        set(
            f,
            bin(
                BinaryOp::Div,
                sub(x.clone(), xs(load(&local(lo)))),
                sub(xs(load(&local(hi))), xs(load(&local(lo)))),
            ),
        ),
    ];
    vec![Stmt::If {
        cond: bin(BinaryOp::Le, n.clone(), c(1.0)),
        then: vec![set(lo, c(0.0)), set(hi, c(0.0)), set(f, c(0.0))],
        otherwise: vec![Stmt::If {
            cond: bin(BinaryOp::Le, x.clone(), xs(c(0.0))),
            then: vec![set(lo, c(0.0)), set(hi, c(1.0)), set(f, c(0.0))],
            otherwise: vec![Stmt::If {
                cond: bin(BinaryOp::Ge, x, xs(last.clone())),
                then: vec![set(lo, sub(n, c(2.0))), set(hi, last), set(f, c(1.0))],
                otherwise: search,
            }],
        }],
    }]
}

/// `if any axis has no points { fail; result = 0; return }`.
fn guard(axes: &[&Axis], result: LocalId) -> Stmt {
    let empty = axes
        .iter()
        .map(|a| bin(BinaryOp::Lt, load(&Place::Global(a.n)), c(1.0)))
        .reduce(|a, b| bin(BinaryOp::Or, a, b))
        .unwrap_or(c(0.0));
    Stmt::If {
        cond: empty,
        then: vec![
            Stmt::Eval(Expr::Runtime(
                RuntimeFn::Fail,
                vec![c(FailCode::IndexOutOfRange as u32 as f64), c(0.0)],
            )),
            Stmt::Assign(local(result), c(0.0)),
            Stmt::Return,
        ],
        otherwise: vec![],
    }
}

/// `(1 - f)·a + f·b`, exact at f = 0 and f = 1.
fn lerp(a: Expr, b: Expr, f: Expr) -> Expr {
    add(mul(sub(c(1.0), f.clone()), a), mul(f, b))
}

/// The IR function of a one-argument FUNCTION_TABLE.
pub fn table_1d(name: &str, axis: &Axis, y: GlobalId) -> Function {
    // Locals: 0 x, 1 result, 2 lo, 3 hi, 4 f, 5 mid.
    let ys = |l: LocalId| at(y, axis.cap, load(&local(l)));
    let mut body = vec![guard(&[axis], 1)];
    body.extend(locate(axis, load(&local(0)), 2, 3, 4, 5));
    // (1 - f)·y_lo + f·y_hi with f = (x - x_lo)/(x_hi - x_lo): NEURON's arithmetic (bit-identical
    // on the test table), exact at the ends.
    body.push(Stmt::Assign(local(1), lerp(ys(2), ys(3), load(&local(4)))));
    Function {
        name: name.to_string(),
        params: 1,
        locals: ["x", name, "_lo", "_hi", "_f", "_mid"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        result: Some(1),
        body,
    }
}

/// The IR function of a two-argument FUNCTION_TABLE (bilinear interpolation).
pub fn table_2d(name: &str, a1: &Axis, a2: &Axis, y: GlobalId) -> Function {
    // Locals: 0 x1, 1 x2, 2 result, 3 lo1, 4 hi1, 5 f1, 6 lo2, 7 hi2, 8 f2, 9 mid.
    let n2 = load(&Place::Global(a2.n));
    let cap = a1.cap * a2.cap;
    let y_at = |i: LocalId, j: LocalId| {
        at(
            y,
            cap,
            add(mul(load(&local(i)), n2.clone()), load(&local(j))),
        )
    };
    let mut body = vec![guard(&[a1, a2], 2)];
    body.extend(locate(a1, load(&local(0)), 3, 4, 5, 9));
    body.extend(locate(a2, load(&local(1)), 6, 7, 8, 9));
    let along2 = |i: LocalId| lerp(y_at(i, 6), y_at(i, 7), load(&local(8)));
    body.push(Stmt::Assign(
        local(2),
        lerp(along2(3), along2(4), load(&local(5))),
    ));
    Function {
        name: name.to_string(),
        params: 2,
        locals: [
            "x1", "x2", name, "_lo1", "_hi1", "_f1", "_lo2", "_hi2", "_f2", "_mid",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        result: Some(2),
        body,
    }
}
