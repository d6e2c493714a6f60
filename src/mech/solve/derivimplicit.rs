//! derivimplicit's Jacobian statements taken out of the loop body, so that NEURON's chord iteration
//! ([`super::newton::neuron_newton_loop`]) computes them only when it rebuilds the Jacobian, and the
//! last run of the body (which only supplies the residual for the stopping test) skips them.
//!
//! The lowering emits each Jacobian entry `_j<i>_<j> = ∂f_i/∂x_j` right after its equation's
//! `_f<i> = f_i`, in the middle of the block's statements. Running it after the whole body instead
//! gives the same value when nothing after it in the body writes a place it reads; [`split_jacobian`]
//! checks exactly that (conservatively: a call of a FUNCTION or PROCEDURE that may write, a runtime
//! call, an indexed place or a POINTER may alias too much) and otherwise leaves the body as it is.

use crate::mech::ir::{Expr, Function, FunctionId, LocalId, Place, Stmt};

/// `(body without the Jacobian statements, the Jacobian statements)` when every statement that
/// assigns one of `jacobian` is a top-level assignment of `body` that may run after all of `body`;
/// `(body, [])` otherwise.
pub fn split_jacobian(
    body: Vec<Stmt>,
    jacobian: &[LocalId],
    functions: &[Function],
) -> (Vec<Stmt>, Vec<Stmt>) {
    let is_entry = |s: &Stmt| matches!(s, Stmt::Assign(Place::Local(l), _) if jacobian.contains(l));
    let mut movable = true;
    for (k, s) in body.iter().enumerate() {
        if is_entry(s) {
            let Stmt::Assign(_, e) = s else {
                unreachable!()
            };
            let mut reads = vec![];
            if !collect_reads(e, &mut reads, functions) {
                movable = false;
            }
            for later in &body[k + 1..] {
                if !is_entry(later) && may_write_any(later, &reads, functions) {
                    movable = false;
                }
            }
        } else if assigns_any(s, jacobian) {
            // An entry inside an `if` or a loop, or written twice in an unexpected way.
            movable = false;
        }
    }
    if !movable {
        return (body, vec![]);
    }
    body.into_iter().partition(|s| !is_entry(s))
}

/// Stands for "any place outside the frame" in a read set: what a FUNCTION call may read. (A POINTER
/// load aliases every write outside the frame, which is what is wanted.)
const ANY_NON_LOCAL: Place = Place::Pointer(u32::MAX);

/// Pushes the places `e` loads; false if it loads an indexed place, makes a runtime call or calls a
/// FUNCTION that may write outside its frame (such an entry is left in the body).
fn collect_reads(e: &Expr, reads: &mut Vec<Place>, functions: &[Function]) -> bool {
    let mut rec = |a: &Expr| collect_reads(a, reads, functions);
    match e {
        Expr::Const(_) => true,
        Expr::Load(Place::ColumnIndexed { .. } | Place::GlobalIndexed { .. }) => false,
        Expr::Load(p) => {
            reads.push(p.clone());
            true
        }
        Expr::Unary(_, a) => rec(a),
        Expr::Binary(_, a, b) => rec(a) && rec(b),
        Expr::Math(_, args) => args.iter().all(rec),
        Expr::Select(a, b, d) => rec(a) && rec(b) && rec(d),
        // A FUNCTION's value (or a forward difference of one that could not be written out): it may
        // read anything outside the frame.
        Expr::Call(id, args) => {
            if writes_outside_frame(*id, functions, 0) || !args.iter().all(rec) {
                return false;
            }
            reads.push(ANY_NON_LOCAL);
            true
        }
        Expr::Runtime(..) => false,
    }
}

/// Whether `s` assigns one of the locals `ls` anywhere inside it.
fn assigns_any(s: &Stmt, ls: &[LocalId]) -> bool {
    match s {
        Stmt::Assign(Place::Local(l), _) => ls.contains(l),
        Stmt::Assign(..) | Stmt::Eval(_) | Stmt::Return => false,
        Stmt::If {
            then, otherwise, ..
        } => then.iter().chain(otherwise).any(|s| assigns_any(s, ls)),
        Stmt::While { body, .. } => body.iter().any(|s| assigns_any(s, ls)),
        Stmt::SolveDense { out, .. } => out.iter().any(|l| ls.contains(l)),
    }
}

/// Whether running `s` may change one of the places `reads`.
fn may_write_any(s: &Stmt, reads: &[Place], functions: &[Function]) -> bool {
    let effect = |e: &Expr| has_effect(e, functions, 0);
    match s {
        Stmt::Assign(p, e) => reads.iter().any(|r| aliases(p, r)) || effect(e),
        Stmt::If {
            cond,
            then,
            otherwise,
        } => {
            effect(cond)
                || then
                    .iter()
                    .chain(otherwise)
                    .any(|s| may_write_any(s, reads, functions))
        }
        Stmt::While { cond, body } => {
            effect(cond) || body.iter().any(|s| may_write_any(s, reads, functions))
        }
        Stmt::Eval(e) => effect(e),
        Stmt::SolveDense { a, b, out, .. } => {
            out.iter()
                .any(|l| reads.iter().any(|r| aliases(&Place::Local(*l), r)))
                || a.iter().chain(b).any(effect)
        }
        Stmt::Return => true,
    }
}

/// Whether writing `w` may change what a load of `r` reads.
fn aliases(w: &Place, r: &Place) -> bool {
    match (w, r) {
        (Place::Local(a), Place::Local(b)) => a == b,
        (Place::Local(_), _) | (_, Place::Local(_)) => false,
        // A POINTER may point anywhere outside the frame.
        (Place::Pointer(_), _) | (_, Place::Pointer(_)) => true,
        (Place::ColumnIndexed { .. }, Place::Column(_) | Place::ColumnIndexed { .. }) => true,
        (Place::GlobalIndexed { .. }, Place::Global(_) | Place::GlobalIndexed { .. }) => true,
        _ => w == r,
    }
}

/// Whether evaluating `e` may write a place: a runtime call, or a call of a FUNCTION/PROCEDURE that
/// writes anything but its own locals (or that is too deeply nested to tell).
fn has_effect(e: &Expr, functions: &[Function], depth: usize) -> bool {
    let any = |args: &[Expr]| args.iter().any(|a| has_effect(a, functions, depth));
    match e {
        Expr::Const(_) => false,
        Expr::Load(Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. }) => {
            has_effect(index, functions, depth)
        }
        Expr::Load(_) => false,
        Expr::Unary(_, a) => has_effect(a, functions, depth),
        Expr::Binary(_, a, b) => has_effect(a, functions, depth) || has_effect(b, functions, depth),
        Expr::Math(_, args) => any(args),
        Expr::Select(a, b, d) => {
            has_effect(a, functions, depth)
                || has_effect(b, functions, depth)
                || has_effect(d, functions, depth)
        }
        Expr::Runtime(..) => true,
        Expr::Call(id, args) => any(args) || writes_outside_frame(*id, functions, depth + 1),
    }
}

fn writes_outside_frame(id: FunctionId, functions: &[Function], depth: usize) -> bool {
    if depth > super::inline::MAX_DEPTH {
        return true;
    }
    let Some(f) = functions.get(id as usize) else {
        return true;
    };
    f.body
        .iter()
        .any(|s| stmt_writes_outside(s, functions, depth))
}

fn stmt_writes_outside(s: &Stmt, functions: &[Function], depth: usize) -> bool {
    let effect = |e: &Expr| has_effect(e, functions, depth);
    match s {
        Stmt::Assign(Place::Local(_), e) => effect(e),
        Stmt::Assign(..) => true,
        Stmt::If {
            cond,
            then,
            otherwise,
        } => {
            effect(cond)
                || then
                    .iter()
                    .chain(otherwise)
                    .any(|s| stmt_writes_outside(s, functions, depth))
        }
        Stmt::While { cond, body } => {
            effect(cond)
                || body
                    .iter()
                    .any(|s| stmt_writes_outside(s, functions, depth))
        }
        Stmt::Eval(e) => effect(e),
        Stmt::SolveDense { a, b, .. } => a.iter().chain(b).any(effect),
        Stmt::Return => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mech::compile::{CompileOptions, compile_str_opts};
    use crate::mech::ir::{BinaryOp, KernelKind, Mechanism};

    /// Every FUNCTION call in `stmts`: the FUNCTION's name and the arguments.
    fn called(m: &Mechanism, stmts: &[Stmt], out: &mut Vec<(String, Vec<Expr>)>) {
        fn expr(m: &Mechanism, e: &Expr, out: &mut Vec<(String, Vec<Expr>)>) {
            match e {
                Expr::Const(_) | Expr::Load(_) => {}
                Expr::Unary(_, a) => expr(m, a, out),
                Expr::Binary(_, a, b) => {
                    expr(m, a, out);
                    expr(m, b, out);
                }
                Expr::Select(a, b, d) => [a, b, d].iter().for_each(|x| expr(m, x, out)),
                Expr::Math(_, args) | Expr::Runtime(_, args) => {
                    args.iter().for_each(|a| expr(m, a, out))
                }
                Expr::Call(id, args) => {
                    out.push((m.functions[*id as usize].name.clone(), args.clone()));
                    args.iter().for_each(|a| expr(m, a, out));
                }
            }
        }
        for s in stmts {
            match s {
                Stmt::Assign(_, e) | Stmt::Eval(e) => expr(m, e, out),
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    expr(m, cond, out);
                    called(m, then, out);
                    called(m, otherwise, out);
                }
                Stmt::While { cond, body } => {
                    expr(m, cond, out);
                    called(m, body, out);
                }
                Stmt::SolveDense { a, b, .. } => a.iter().chain(b).for_each(|e| expr(m, e, out)),
                Stmt::Return => {}
            }
        }
    }

    #[test]
    fn derivimplicit_differentiates_through_function_bodies() {
        let text = "NEURON { SUFFIX t RANGE I }
            PARAMETER { I = 1  E = 15 }
            STATE { V N }
            BREAKPOINT { SOLVE d METHOD derivimplicit }
            DERIVATIVE d {
                V' = I - minf(V) * V - slow(V) * N - fixed(I) * V
                N' = (minf(V) - N) / 10
            }
            FUNCTION minf(x) {
                LOCAL u
                u = x / E
                if (u > 0) { minf = 0.5 * (1 + tanh(u)) } else { minf = 0.5 }
            }
            FUNCTION slow(x) {
                slow = 0
                FROM i = 0 TO 2 { slow = slow + x }
            }
            FUNCTION fixed(x) { fixed = x * 2 }";
        let options = CompileOptions {
            optimize: false,
            ..CompileOptions::default()
        };
        let Ok(loaded) = compile_str_opts("t.mod", text, &options) else {
            panic!("the test mechanism does not compile");
        };
        let m = &loaded.mechanism;
        let state = m.kernel(KernelKind::State).expect("a State kernel");
        let mut calls = vec![];
        called(m, &state.body, &mut calls);
        // minf (straight line with if/else) is written out, for the residual and the Jacobian;
        // slow (a loop) keeps its calls, and its derivative is a forward difference: a call at a
        // shifted argument; fixed's argument does not depend on a state, so it stays a call of I.
        let v = m.columns.iter().position(|c| c.name == "V").unwrap() as u32;
        let at_v = vec![Expr::Load(Place::Column(v))];
        let named = |name: &'static str| calls.iter().filter(move |(n, _)| n == name);
        assert_eq!(named("minf").count(), 0, "calls: {calls:?}");
        assert!(
            named("slow").any(|(_, args)| *args == at_v),
            "calls: {calls:?}"
        );
        assert!(
            named("slow").any(|(_, args)| *args != at_v),
            "calls: {calls:?}"
        );
        assert!(named("fixed").count() > 0, "calls: {calls:?}");
        assert!(
            named("fixed").all(|(_, args)| *args != at_v),
            "calls: {calls:?}"
        );
    }

    fn assign(p: Place, e: Expr) -> Stmt {
        Stmt::Assign(p, e)
    }
    fn load(p: Place) -> Expr {
        Expr::Load(p)
    }

    #[test]
    fn entries_move_out_when_nothing_later_writes_what_they_read() {
        // _f0 = a*x ; _j0 = a ; _f1 = x   (locals: 0 a, 1 _f0, 2 _j0, 3 _f1; x = column 0)
        let x = Place::Column(0);
        let body = vec![
            assign(Place::Local(0), Expr::Const(2.0)),
            assign(
                Place::Local(1),
                Expr::Binary(
                    BinaryOp::Mul,
                    Box::new(load(Place::Local(0))),
                    Box::new(load(x.clone())),
                ),
            ),
            assign(Place::Local(2), load(Place::Local(0))),
            assign(Place::Local(3), load(x.clone())),
        ];
        let (rest, jac) = split_jacobian(body.clone(), &[2], &[]);
        assert_eq!(jac, vec![body[2].clone()]);
        assert_eq!(rest.len(), 3);

        // `a` is assigned again after the entry: the entry must stay where it is.
        let mut later_write = body.clone();
        later_write.push(assign(Place::Local(0), Expr::Const(3.0)));
        let (rest, jac) = split_jacobian(later_write.clone(), &[2], &[]);
        assert!(jac.is_empty());
        assert_eq!(rest, later_write);

        // A write through a POINTER may change a column the entry reads.
        let mut pointer_write = body.clone();
        pointer_write[2] = assign(Place::Local(2), load(Place::Column(7)));
        pointer_write.push(assign(Place::Pointer(0), Expr::Const(1.0)));
        let (_, jac) = split_jacobian(pointer_write, &[2], &[]);
        assert!(jac.is_empty());

        // An entry inside an `if` keeps every entry in the body.
        let nested = vec![Stmt::If {
            cond: Expr::Const(1.0),
            then: vec![assign(Place::Local(2), Expr::Const(1.0))],
            otherwise: vec![],
        }];
        let (rest, jac) = split_jacobian(nested.clone(), &[2], &[]);
        assert!(jac.is_empty());
        assert_eq!(rest, nested);
    }
}
