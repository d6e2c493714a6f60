//! `cnexp`: each ODE `x' = f` must be linear in its own state, `f = A + B·x`. The linear form is taken
//! term by term, the way nocmodl's `diffeq` does, so that for `x' = (xinf - x)/xtau` we get
//! `B = (-1.0)/xtau` and `A = xinf/xtau` and then emit, exactly as nocmodl,
//! `x = x + (1 - exp(dt*B)) * (-(A)/(B) - x)`; with `B ≡ 0`, forward Euler `x = x + dt*A`.

use super::{add, c, depends_on, div, mul, neg, sub};
use crate::mech::ir::{BinaryOp, Expr, MathFn, Place};

/// `f = konst + coef·x`, `None` meaning an exact zero part.
#[derive(Clone, Debug, PartialEq)]
pub struct Linear {
    pub coef: Option<Expr>,
    pub konst: Option<Expr>,
}

fn opt_add(a: Option<Expr>, b: Option<Expr>) -> Option<Expr> {
    match (a, b) {
        (None, b) => b,
        (a, None) => a,
        (Some(a), Some(b)) => Some(add(a, b)),
    }
}

fn opt_sub(a: Option<Expr>, b: Option<Expr>) -> Option<Expr> {
    match (a, b) {
        (a, None) => a,
        (None, Some(b)) => Some(neg(b)),
        (Some(a), Some(b)) => Some(sub(a, b)),
    }
}

/// The linear form of `e` in `x`, or `None` when `e` is not linear in `x`.
pub fn linear_form(e: &Expr, x: &Place) -> Option<Linear> {
    if !depends_on(e, x) {
        return Some(Linear {
            coef: None,
            konst: Some(e.clone()),
        });
    }
    match e {
        Expr::Load(p) if p == x => Some(Linear {
            coef: Some(c(1.0)),
            konst: None,
        }),
        Expr::Unary(crate::mech::ir::UnaryOp::Neg, a) => {
            let l = linear_form(a, x)?;
            Some(Linear {
                coef: l.coef.map(neg),
                konst: l.konst.map(neg),
            })
        }
        Expr::Binary(op, a, b) => {
            let (da, db) = (depends_on(a, x), depends_on(b, x));
            match op {
                BinaryOp::Add => {
                    let (la, lb) = (linear_form(a, x)?, linear_form(b, x)?);
                    Some(Linear {
                        coef: opt_add(la.coef, lb.coef),
                        konst: opt_add(la.konst, lb.konst),
                    })
                }
                BinaryOp::Sub => {
                    let (la, lb) = (linear_form(a, x)?, linear_form(b, x)?);
                    Some(Linear {
                        coef: opt_sub(la.coef, lb.coef),
                        konst: opt_sub(la.konst, lb.konst),
                    })
                }
                BinaryOp::Mul if da && db => None,
                BinaryOp::Mul if da => {
                    let la = linear_form(a, x)?;
                    let k = (**b).clone();
                    Some(Linear {
                        coef: la.coef.map(|e| mul(e, k.clone())),
                        konst: la.konst.map(|e| mul(e, k)),
                    })
                }
                BinaryOp::Mul => {
                    let lb = linear_form(b, x)?;
                    let k = (**a).clone();
                    Some(Linear {
                        coef: lb.coef.map(|e| mul(k.clone(), e)),
                        konst: lb.konst.map(|e| mul(k, e)),
                    })
                }
                BinaryOp::Div if db => None,
                BinaryOp::Div => {
                    let la = linear_form(a, x)?;
                    let k = (**b).clone();
                    Some(Linear {
                        coef: la.coef.map(|e| div(e, k.clone())),
                        konst: la.konst.map(|e| div(e, k)),
                    })
                }
                _ => None,
            }
        }
        _ => None,
    }
}

/// The cnexp update of `x` for `x' = f`, or `None` when `f` is not linear in `x`.
pub fn update(f: &Expr, x: &Place, dt: Expr) -> Option<Expr> {
    let l = linear_form(f, x)?;
    let konst = l.konst.unwrap_or(c(0.0));
    let xe = Expr::Load(x.clone());
    Some(match l.coef {
        None => add(xe, mul(dt, konst)),
        Some(b) => {
            // x + (1 - exp(dt*B)) * (-(A)/(B) - x)
            let decay = sub(c(1.0), Expr::Math(MathFn::Exp, vec![mul(dt, b.clone())]));
            let target = Expr::Binary(BinaryOp::Div, Box::new(neg_keep(konst)), Box::new(b));
            let gap = Expr::Binary(BinaryOp::Sub, Box::new(target), Box::new(xe.clone()));
            Expr::Binary(
                BinaryOp::Add,
                Box::new(xe),
                Box::new(Expr::Binary(BinaryOp::Mul, Box::new(decay), Box::new(gap))),
            )
        }
    })
}

/// Negation that never cancels with an inner negation (nocmodl writes `-(A)` literally; both forms are
/// the same value, this one is just closer to the generated C).
fn neg_keep(a: Expr) -> Expr {
    match a {
        Expr::Const(x) => Expr::Const(-x),
        other => Expr::Unary(crate::mech::ir::UnaryOp::Neg, Box::new(other)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mech::ir::Place;

    fn col(i: u32) -> Expr {
        Expr::Load(Place::Column(i))
    }

    #[test]
    fn hh_form_matches_nocmodl() {
        // (minf - m)/mtau with m = col 0, minf = col 1, mtau = col 2
        let f = div(sub(col(1), col(0)), col(2));
        let l = linear_form(&f, &Place::Column(0)).unwrap();
        assert_eq!(
            l.coef,
            Some(Expr::Binary(
                BinaryOp::Div,
                Box::new(c(-1.0)),
                Box::new(col(2))
            ))
        );
        assert_eq!(
            l.konst,
            Some(Expr::Binary(
                BinaryOp::Div,
                Box::new(col(1)),
                Box::new(col(2))
            ))
        );
    }

    #[test]
    fn nonlinear_is_refused() {
        let m = Place::Column(0);
        assert!(linear_form(&mul(col(0), col(0)), &m).is_none());
        assert!(linear_form(&div(c(1.0), col(0)), &m).is_none());
        assert!(linear_form(&Expr::Math(MathFn::Exp, vec![col(0)]), &m).is_none());
        // alpha*(1-m) - beta*m is linear
        let f = sub(mul(col(1), sub(c(1.0), col(0))), mul(col(2), col(0)));
        let l = linear_form(&f, &m).unwrap();
        assert!(l.coef.is_some() && l.konst.is_some());
    }
}
