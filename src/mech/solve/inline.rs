//! FUNCTION calls written out as expressions, so that derivimplicit's Jacobian can differentiate
//! through them symbolically (issue 3).
//!
//! A call `minf(V)` of `FUNCTION minf(x) { minf = 0.5*(1 + tanh((x - E1)/E2)) }` becomes the
//! expression `0.5*(1 + tanh((V - E1)/E2))`: the body's assignments to its locals are substituted
//! forward, an `if`/`else` becomes a `Select` per local it assigns, and the FUNCTION's result local at
//! the end is the value. The derivative of the residual then contains `tanh((V - E1)/E2)` again, and
//! the IR optimiser's CSE (opt.rs) evaluates it once for both, where a finite difference would call
//! the FUNCTION again at a shifted argument.
//!
//! The expression computes the same f64 as the call: the same operations on the same operands in the
//! same order (locals the body reads before assigning are 0.0, as in a call frame, and a `Select`
//! picks the value of the branch an `if` would have run, with the same truth test `cond != 0`).
//!
//! Only bodies without effects and with a bounded expression form are written out. Any of these
//! leaves the call as it is (derivimplicit then falls back to a forward difference for it): a write to
//! anything but the FUNCTION's own locals, a `while` loop, `return`, a PROCEDURE call or other
//! statement evaluated for its effect, a runtime call (random numbers, events), an indexed load (it
//! may record an out-of-range failure; TABLE functions read their tables so), a call that cannot be
//! written out itself, recursion deeper than [`MAX_DEPTH`], or an expression larger than
//! [`MAX_NODES`]. Arguments that contain calls, runtime calls or indexed loads are not substituted
//! either (a parameter the body reads twice would evaluate them twice).

use super::depends_on;
use crate::mech::ir::{Expr, Function, FunctionId, Place, Stmt};

/// Nesting of FUNCTION calls written out inside one another (also stops recursion).
pub const MAX_DEPTH: usize = 8;
/// Largest expression (in nodes) a call is replaced by; forward substitution can grow a body that
/// reuses its locals exponentially, and CSE would have to fold it back.
pub const MAX_NODES: usize = 2000;

/// `e` with every call of a FUNCTION whose arguments (explicitly) depend on one of `vars` replaced by
/// the expression its body computes, where the body allows it (see the module doc). Calls whose
/// arguments do not depend on `vars` stay calls.
pub fn inline_calls(e: &Expr, functions: &[Function], vars: &[Place]) -> Expr {
    let rec = |a: &Expr| inline_calls(a, functions, vars);
    match e {
        Expr::Const(_) | Expr::Load(_) => e.clone(),
        Expr::Unary(op, a) => Expr::Unary(*op, Box::new(rec(a))),
        Expr::Binary(op, a, b) => Expr::Binary(*op, Box::new(rec(a)), Box::new(rec(b))),
        Expr::Math(f, args) => Expr::Math(*f, args.iter().map(rec).collect()),
        Expr::Runtime(f, args) => Expr::Runtime(*f, args.iter().map(rec).collect()),
        Expr::Select(a, b, d) => Expr::Select(Box::new(rec(a)), Box::new(rec(b)), Box::new(rec(d))),
        Expr::Call(id, args) => {
            let args: Vec<Expr> = args.iter().map(rec).collect();
            let of_vars = args.iter().any(|a| vars.iter().any(|x| depends_on(a, x)));
            if of_vars && let Some(body) = expression_form(functions, *id, &args, 0) {
                return body;
            }
            Expr::Call(*id, args)
        }
    }
}

/// The value of `functions[id](args)` as one expression, if its body can be written out.
pub fn expression_form(
    functions: &[Function],
    id: FunctionId,
    args: &[Expr],
    depth: usize,
) -> Option<Expr> {
    if depth >= MAX_DEPTH {
        return None;
    }
    let f = functions.get(id as usize)?;
    let result = f.result? as usize;
    if args.len() != f.params as usize || !args.iter().all(substitutable) {
        return None;
    }
    let mut frame = vec![Expr::Const(0.0); f.locals.len().max(args.len()).max(result + 1)];
    frame[..args.len()].clone_from_slice(args);
    let body = Body { functions, depth };
    body.stmts(&f.body, &mut frame)?;
    Some(frame.swap_remove(result))
}

struct Body<'a> {
    functions: &'a [Function],
    depth: usize,
}

impl Body<'_> {
    /// Runs `stmts` symbolically: `frame[l]` becomes the expression local `l` holds.
    fn stmts(&self, stmts: &[Stmt], frame: &mut [Expr]) -> Option<()> {
        for s in stmts {
            match s {
                Stmt::Assign(Place::Local(l), e) => {
                    let v = self.expr(e, frame)?;
                    if size(&v) > MAX_NODES {
                        return None;
                    }
                    *frame.get_mut(*l as usize)? = v;
                }
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    let cond = self.expr(cond, frame)?;
                    let mut when_true = frame.to_vec();
                    self.stmts(then, &mut when_true)?;
                    let mut when_false = frame.to_vec();
                    self.stmts(otherwise, &mut when_false)?;
                    for ((slot, t), f) in frame.iter_mut().zip(when_true).zip(when_false) {
                        *slot = if t == f {
                            t
                        } else {
                            let v = Expr::Select(Box::new(cond.clone()), Box::new(t), Box::new(f));
                            if size(&v) > MAX_NODES {
                                return None;
                            }
                            v
                        };
                    }
                }
                // Effects, loops, early returns, solves: not an expression.
                _ => return None,
            }
        }
        Some(())
    }

    fn expr(&self, e: &Expr, frame: &[Expr]) -> Option<Expr> {
        let all = |args: &[Expr]| -> Option<Vec<Expr>> {
            args.iter().map(|a| self.expr(a, frame)).collect()
        };
        Some(match e {
            Expr::Const(_) => e.clone(),
            Expr::Load(Place::Local(l)) => frame.get(*l as usize)?.clone(),
            Expr::Load(Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. }) => return None,
            Expr::Load(_) => e.clone(),
            Expr::Unary(op, a) => Expr::Unary(*op, Box::new(self.expr(a, frame)?)),
            Expr::Binary(op, a, b) => Expr::Binary(
                *op,
                Box::new(self.expr(a, frame)?),
                Box::new(self.expr(b, frame)?),
            ),
            Expr::Math(f, args) => Expr::Math(*f, all(args)?),
            Expr::Select(a, b, d) => Expr::Select(
                Box::new(self.expr(a, frame)?),
                Box::new(self.expr(b, frame)?),
                Box::new(self.expr(d, frame)?),
            ),
            Expr::Call(id, args) => {
                expression_form(self.functions, *id, &all(args)?, self.depth + 1)?
            }
            Expr::Runtime(..) => return None,
        })
    }
}

/// Whether an argument may be substituted for every read of its parameter: evaluating it again has
/// no effect and gives the same value.
fn substitutable(e: &Expr) -> bool {
    match e {
        Expr::Const(_) => true,
        Expr::Load(Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. }) => false,
        Expr::Load(_) => true,
        Expr::Unary(_, a) => substitutable(a),
        Expr::Binary(_, a, b) => substitutable(a) && substitutable(b),
        Expr::Math(_, args) => args.iter().all(substitutable),
        Expr::Select(a, b, d) => substitutable(a) && substitutable(b) && substitutable(d),
        Expr::Call(..) | Expr::Runtime(..) => false,
    }
}

/// Number of nodes of `e`.
pub fn size(e: &Expr) -> usize {
    1 + match e {
        Expr::Const(_) | Expr::Load(_) => 0,
        Expr::Unary(_, a) => size(a),
        Expr::Binary(_, a, b) => size(a) + size(b),
        Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
            args.iter().map(size).sum()
        }
        Expr::Select(a, b, d) => size(a) + size(b) + size(d),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mech::ir::{BinaryOp, MathFn};

    fn num(x: f64) -> Expr {
        Expr::Const(x)
    }
    fn local(l: u32) -> Expr {
        Expr::Load(Place::Local(l))
    }
    fn bin(op: BinaryOp, a: Expr, b: Expr) -> Expr {
        Expr::Binary(op, Box::new(a), Box::new(b))
    }
    fn function(params: u32, locals: u32, result: u32, body: Vec<Stmt>) -> Function {
        Function {
            name: "f".into(),
            params,
            locals: (0..locals).map(|k| format!("l{k}")).collect(),
            result: Some(result),
            body,
        }
    }

    #[test]
    fn a_straight_line_body_becomes_its_expression() {
        // f(x) = 0.5 * (1 + tanh(x / 15)), through a local.
        let f = function(
            1,
            3,
            2,
            vec![
                Stmt::Assign(
                    Place::Local(1),
                    Expr::Math(MathFn::Tanh, vec![bin(BinaryOp::Div, local(0), num(15.0))]),
                ),
                Stmt::Assign(
                    Place::Local(2),
                    bin(
                        BinaryOp::Mul,
                        num(0.5),
                        bin(BinaryOp::Add, num(1.0), local(1)),
                    ),
                ),
            ],
        );
        let v = Expr::Load(Place::Column(5));
        let call = Expr::Call(0, vec![v.clone()]);
        let got = inline_calls(&call, &[f], &[Place::Column(5)]);
        let want = bin(
            BinaryOp::Mul,
            num(0.5),
            bin(
                BinaryOp::Add,
                num(1.0),
                Expr::Math(MathFn::Tanh, vec![bin(BinaryOp::Div, v, num(15.0))]),
            ),
        );
        assert_eq!(got, want);
        // A call whose argument does not depend on the variables stays a call.
        let other = Expr::Call(0, vec![Expr::Load(Place::Column(1))]);
        let f = function(1, 1, 0, vec![]);
        assert_eq!(inline_calls(&other, &[f], &[Place::Column(5)]), other);
    }

    #[test]
    fn if_else_becomes_select_and_unassigned_locals_are_zero() {
        // f(x) { if (x < 0) { f = -x } else { l = x } ; f = f + l }
        let f = function(
            1,
            3,
            1,
            vec![
                Stmt::If {
                    cond: bin(BinaryOp::Lt, local(0), num(0.0)),
                    then: vec![Stmt::Assign(
                        Place::Local(1),
                        Expr::Unary(crate::mech::ir::UnaryOp::Neg, Box::new(local(0))),
                    )],
                    otherwise: vec![Stmt::Assign(Place::Local(2), local(0))],
                },
                Stmt::Assign(Place::Local(1), bin(BinaryOp::Add, local(1), local(2))),
            ],
        );
        let x = Expr::Load(Place::Column(0));
        let got = expression_form(&[f], 0, std::slice::from_ref(&x), 0).unwrap();
        let cond = bin(BinaryOp::Lt, x.clone(), num(0.0));
        let want = bin(
            BinaryOp::Add,
            Expr::Select(
                Box::new(cond.clone()),
                Box::new(Expr::Unary(
                    crate::mech::ir::UnaryOp::Neg,
                    Box::new(x.clone()),
                )),
                Box::new(num(0.0)),
            ),
            Expr::Select(Box::new(cond), Box::new(num(0.0)), Box::new(x)),
        );
        assert_eq!(got, want);
    }

    #[test]
    fn bodies_with_effects_loops_or_recursion_are_not_written_out() {
        let x = [Expr::Load(Place::Column(0))];
        let writes_a_column = function(1, 2, 1, vec![Stmt::Assign(Place::Column(3), local(0))]);
        assert_eq!(expression_form(&[writes_a_column], 0, &x, 0), None);
        let loops = function(
            1,
            2,
            1,
            vec![Stmt::While {
                cond: num(0.0),
                body: vec![],
            }],
        );
        assert_eq!(expression_form(&[loops], 0, &x, 0), None);
        let recursive = function(
            1,
            2,
            1,
            vec![Stmt::Assign(Place::Local(1), Expr::Call(0, vec![local(0)]))],
        );
        assert_eq!(expression_form(&[recursive], 0, &x, 0), None);
        // An argument with a call in it is not duplicated into the body.
        let identity = function(1, 2, 1, vec![Stmt::Assign(Place::Local(1), local(0))]);
        let nested = [Expr::Call(0, vec![num(1.0)])];
        assert_eq!(expression_form(&[identity], 0, &nested, 0), None);
    }
}
