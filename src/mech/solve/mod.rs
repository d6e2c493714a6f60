//! Symbolic algebra on IR expressions for the solvers: building expressions with the trivial
//! simplifications nocmodl makes (`0 + a`, `1 * a`, …, all exact in floating point), the derivative
//! of an expression with respect to a variable (Jacobians for derivimplicit, sparse, NONLINEAR), and
//! the linear form `A + B·x` that `cnexp` needs.
//!
//! Dependence here is explicit only: an expression depends on `x` when it loads `x` itself; a LOCAL
//! or ASSIGNED computed earlier from `x`, or a FUNCTION reading `x` from the instance, does not count.
//! derivimplicit, whose NEURON Jacobian is a central difference over the whole block, first writes
//! each equation out through the block's assignments and FUNCTION bodies ([`derivimplicit`],
//! [`inline`]) so that the dependence is explicit, and falls back to NEURON's central difference
//! for a column where that is impossible.

pub mod cnexp;
pub mod derivimplicit;
pub mod inline;
pub mod newton;

use super::ir::{BinaryOp, Expr, MathFn, Place, UnaryOp};

pub fn c(x: f64) -> Expr {
    Expr::Const(x)
}

pub fn load(p: &Place) -> Expr {
    Expr::Load(p.clone())
}

fn is_const(e: &Expr, v: f64) -> bool {
    matches!(e, Expr::Const(x) if *x == v)
}

pub fn bin(op: BinaryOp, a: Expr, b: Expr) -> Expr {
    Expr::Binary(op, Box::new(a), Box::new(b))
}

/// `a + b`, dropping an exact zero term.
pub fn add(a: Expr, b: Expr) -> Expr {
    if is_const(&a, 0.0) {
        b
    } else if is_const(&b, 0.0) {
        a
    } else {
        bin(BinaryOp::Add, a, b)
    }
}

/// `a - b`, dropping an exact zero; `0 - b` is `-b`.
pub fn sub(a: Expr, b: Expr) -> Expr {
    if is_const(&b, 0.0) {
        a
    } else if is_const(&a, 0.0) {
        neg(b)
    } else {
        bin(BinaryOp::Sub, a, b)
    }
}

pub fn neg(a: Expr) -> Expr {
    match a {
        Expr::Const(x) => Expr::Const(-x),
        Expr::Unary(UnaryOp::Neg, inner) => *inner,
        other => Expr::Unary(UnaryOp::Neg, Box::new(other)),
    }
}

/// `a * b`, folding multiplication by exact 0 and 1 (exact for finite operands).
pub fn mul(a: Expr, b: Expr) -> Expr {
    if is_const(&a, 0.0) || is_const(&b, 0.0) {
        c(0.0)
    } else if is_const(&a, 1.0) {
        b
    } else if is_const(&b, 1.0) {
        a
    } else {
        bin(BinaryOp::Mul, a, b)
    }
}

pub fn div(a: Expr, b: Expr) -> Expr {
    if is_const(&a, 0.0) {
        c(0.0)
    } else if is_const(&b, 1.0) {
        a
    } else {
        bin(BinaryOp::Div, a, b)
    }
}

pub fn is_zero(e: &Expr) -> bool {
    is_const(e, 0.0)
}

/// Whether `e` loads `x` (explicitly; see the module doc).
pub fn depends_on(e: &Expr, x: &Place) -> bool {
    match e {
        Expr::Const(_) => false,
        Expr::Load(p) => place_depends(p, x),
        Expr::Unary(_, a) => depends_on(a, x),
        Expr::Binary(_, a, b) => depends_on(a, x) || depends_on(b, x),
        Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
            args.iter().any(|a| depends_on(a, x))
        }
        Expr::Select(a, b, d) => depends_on(a, x) || depends_on(b, x) || depends_on(d, x),
    }
}

fn place_depends(p: &Place, x: &Place) -> bool {
    if p == x {
        return true;
    }
    match p {
        Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } => {
            depends_on(index, x)
        }
        _ => false,
    }
}

/// d e / d x. A call of a FUNCTION whose arguments depend on `x` gets a forward difference (callers
/// that want it exact write the call out first with [`inline::inline_calls`]). Fails (with the
/// reason) on constructs without a derivative here: runtime functions whose arguments depend on `x`,
/// an array index that depends on `x`, atan2 and fmod of `x`.
pub fn diff(e: &Expr, x: &Place) -> Result<Expr, String> {
    if !depends_on(e, x) {
        return Ok(c(0.0));
    }
    Ok(match e {
        Expr::Const(_) => c(0.0),
        Expr::Load(p) => {
            if p == x {
                c(1.0)
            } else {
                return Err("an array index depends on the variable".into());
            }
        }
        Expr::Unary(UnaryOp::Neg, a) => neg(diff(a, x)?),
        Expr::Unary(UnaryOp::Not, _) => c(0.0),
        Expr::Binary(op, a, b) => {
            let (da, db) = (diff(a, x)?, diff(b, x)?);
            let (a, b) = ((**a).clone(), (**b).clone());
            match op {
                BinaryOp::Add => add(da, db),
                BinaryOp::Sub => sub(da, db),
                BinaryOp::Mul => add(mul(da, b.clone()), mul(a, db)),
                BinaryOp::Div => {
                    // (a/b)' = a'/b - a b' / b²
                    let first = div(da, b.clone());
                    if is_zero(&db) {
                        first
                    } else {
                        sub(first, div(mul(a, db), mul(b.clone(), b)))
                    }
                }
                BinaryOp::Pow => pow_diff(a, b, da, db),
                // Relational and logical values are piecewise constant.
                _ => c(0.0),
            }
        }
        Expr::Math(f, args) => math_diff(*f, args, x)?,
        Expr::Select(cond, a, b) => {
            Expr::Select(cond.clone(), Box::new(diff(a, x)?), Box::new(diff(b, x)?))
        }
        // A FUNCTION of the variable that `inline::inline_calls` could not write out (or that the
        // caller did not try to): a forward difference, one more call. Only the Jacobian is
        // approximate; the residual (and so the converged answer) is exact.
        Expr::Call(id, args) => {
            let h = add(
                mul(c(1e-7), Expr::Math(MathFn::Fabs, vec![load(x)])),
                c(1e-10),
            );
            let shifted = add(load(x), h.clone());
            let plus = Expr::Call(
                *id,
                args.iter().map(|a| substitute(a, x, &shifted)).collect(),
            );
            div(sub(plus, e.clone()), h)
        }
        Expr::Runtime(..) => {
            return Err("a runtime function's argument depends on the variable".into());
        }
    })
}

/// `e` with every load of `x` replaced by `by`.
pub fn substitute(e: &Expr, x: &Place, by: &Expr) -> Expr {
    match e {
        Expr::Load(p) if p == x => by.clone(),
        Expr::Const(_) | Expr::Load(_) => e.clone(),
        Expr::Unary(op, a) => Expr::Unary(*op, Box::new(substitute(a, x, by))),
        Expr::Binary(op, a, b) => Expr::Binary(
            *op,
            Box::new(substitute(a, x, by)),
            Box::new(substitute(b, x, by)),
        ),
        Expr::Math(f, args) => Expr::Math(*f, args.iter().map(|a| substitute(a, x, by)).collect()),
        Expr::Call(f, args) => Expr::Call(*f, args.iter().map(|a| substitute(a, x, by)).collect()),
        Expr::Runtime(f, args) => {
            Expr::Runtime(*f, args.iter().map(|a| substitute(a, x, by)).collect())
        }
        Expr::Select(a, b, d) => Expr::Select(
            Box::new(substitute(a, x, by)),
            Box::new(substitute(b, x, by)),
            Box::new(substitute(d, x, by)),
        ),
    }
}

fn pow_diff(a: Expr, b: Expr, da: Expr, db: Expr) -> Expr {
    // d(a^b) = b a^(b-1) a' + a^b ln(a) b'
    let mut out = c(0.0);
    if !is_zero(&da) {
        let expo = match &b {
            Expr::Const(k) => c(k - 1.0),
            _ => sub(b.clone(), c(1.0)),
        };
        out = mul(mul(b.clone(), bin(BinaryOp::Pow, a.clone(), expo)), da);
    }
    if !is_zero(&db) {
        let term = mul(
            mul(
                bin(BinaryOp::Pow, a.clone(), b),
                Expr::Math(MathFn::Log, vec![a]),
            ),
            db,
        );
        out = add(out, term);
    }
    out
}

fn math_diff(f: MathFn, args: &[Expr], x: &Place) -> Result<Expr, String> {
    let a = args.first().cloned().unwrap_or(c(0.0));
    let da = diff(&a, x)?;
    let m = |g: MathFn, e: Expr| Expr::Math(g, vec![e]);
    let inner = match f {
        MathFn::Exp => m(MathFn::Exp, a),
        MathFn::Log => div(c(1.0), a),
        MathFn::Log10 => div(c(1.0), mul(a, c(std::f64::consts::LN_10))),
        MathFn::Sqrt => div(c(0.5), m(MathFn::Sqrt, a)),
        MathFn::Fabs => Expr::Select(
            Box::new(bin(BinaryOp::Lt, a, c(0.0))),
            Box::new(c(-1.0)),
            Box::new(c(1.0)),
        ),
        MathFn::Floor | MathFn::Ceil => c(0.0),
        MathFn::Sin => m(MathFn::Cos, a),
        MathFn::Cos => neg(m(MathFn::Sin, a)),
        MathFn::Tan => {
            let cos = m(MathFn::Cos, a);
            div(c(1.0), mul(cos.clone(), cos))
        }
        MathFn::Sinh => m(MathFn::Cosh, a),
        MathFn::Cosh => m(MathFn::Sinh, a),
        MathFn::Tanh => {
            let t = m(MathFn::Tanh, a);
            sub(c(1.0), mul(t.clone(), t))
        }
        MathFn::Asin => div(c(1.0), m(MathFn::Sqrt, sub(c(1.0), mul(a.clone(), a)))),
        MathFn::Acos => neg(div(c(1.0), m(MathFn::Sqrt, sub(c(1.0), mul(a.clone(), a))))),
        MathFn::Atan => div(c(1.0), add(c(1.0), mul(a.clone(), a))),
        MathFn::Erf => mul(
            c(2.0 / std::f64::consts::PI.sqrt()),
            m(MathFn::Exp, neg(mul(a.clone(), a))),
        ),
        MathFn::Pow => {
            let b = args.get(1).cloned().unwrap_or(c(1.0));
            let db = diff(&b, x)?;
            return Ok(pow_diff(a, b, da, db));
        }
        MathFn::Atan2 | MathFn::Fmod => {
            return Err(format!("no derivative for {f:?} of the variable"));
        }
    };
    Ok(mul(inner, da))
}
