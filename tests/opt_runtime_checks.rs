//! The two rewrites of `sinew::mech::opt` that decide at run time whether a value may be reused:
//! POINTER-dependent values saved before a loop (also used by the loop's nested statements, as a
//! Newton Jacobian rebuild) and a libm call whose argument equals an earlier call's. Both must give
//! the bits of the unoptimised IR whatever the data (equal, unequal, ±0, NaN, ±Inf), in the
//! interpreter and in the JIT.

use sinew::jit::harness::{Instances, Recorder};
use sinew::jit::{JitOptions, compile};
use sinew::mech::Executable;
use sinew::mech::interp::Interpreted;
use sinew::mech::ir::*;
use sinew::mech::opt::optimize;

mod ir_support;
use ir_support::{bin, c, col, column, local};

fn ptr() -> Expr {
    Expr::Load(Place::Pointer(0))
}
fn math(f: MathFn, a: Expr) -> Expr {
    Expr::Math(f, vec![a])
}
fn set(p: Place, e: Expr) -> Stmt {
    Stmt::Assign(p, e)
}

/// A density mechanism with `columns` ASSIGNED columns, one POINTER `p`, the given functions and
/// one State kernel.
fn mechanism(columns: u32, locals: usize, body: Vec<Stmt>, functions: Vec<Function>) -> Mechanism {
    let columns = (0..columns).map(|k| column(&format!("c{k}"))).collect();
    ir_support::mechanism(columns, locals, body, functions)
}

/// Awkward values: both zeros, NaN, infinities, tiny, huge and ordinary numbers.
const SPECIAL: [f64; 12] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    2.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e-300,
    1e300,
    -3.25,
];

/// The State kernel of `m` run by the interpreter, the scalar JIT and the default JIT on instances
/// whose columns are `start[column][instance]`, with POINTER 0 of every instance pointing at
/// column 0 of that instance when `self_pointing` (so the loop's writes change what it reads), else
/// at a separate value `start[0]`; every resulting column value as bits, per back end.
fn run_all(m: &Mechanism, start: &[Vec<f64>], self_pointing: bool) -> Vec<Vec<u64>> {
    let interpreted = Interpreted::new(m.clone());
    let scalar = compile(m, &JitOptions::scalar()).expect("scalar JIT compiles");
    let default = compile(m, &JitOptions::default()).expect("JIT compiles");
    let backends: [&dyn Executable; 3] = [&interpreted, &scalar, &default];
    backends
        .iter()
        .map(|exe| run_one(*exe, m, start, self_pointing))
        .collect()
}

fn run_one(
    exe: &dyn Executable,
    m: &Mechanism,
    start: &[Vec<f64>],
    self_pointing: bool,
) -> Vec<u64> {
    let count = start[0].len();
    let mut data = Instances::new(m, count);
    data.columns = start.to_vec();
    data.pointer_targets = vec![start[0].clone()];
    if self_pointing {
        data.run_pointing_into_column(exe, KernelKind::State, 0, &mut Recorder::default(), 0);
    } else {
        data.run(exe, KernelKind::State, 0, &mut Recorder::default());
    }
    data.columns.iter().flatten().map(|x| x.to_bits()).collect()
}

/// Asserts that every back end gives the same bits on `after` as on `before` (the f64x2 path has
/// its own `exp`, so each back end is compared with itself), and the scalar JIT the interpreter's.
fn assert_same_bits(
    before: &Mechanism,
    after: &Mechanism,
    start: &[Vec<f64>],
    self_pointing: bool,
) {
    let reference = run_all(before, start, self_pointing);
    let optimised = run_all(after, start, self_pointing);
    assert_eq!(
        reference[0], reference[1],
        "scalar JIT vs interpreter, unoptimised"
    );
    for (b, (want, got)) in reference.iter().zip(&optimised).enumerate() {
        for (k, (x, y)) in want.iter().zip(got).enumerate() {
            assert!(
                x == y,
                "back end {b}, value {k}: before {:e} ({x:#x}), after {:e} ({y:#x})",
                f64::from_bits(*x),
                f64::from_bits(*y)
            );
        }
    }
}

/// Every pair of SPECIAL values as instances: column `a` gets the first, column `b` the second.
fn all_pairs(columns: usize, a: usize, b: usize) -> Vec<Vec<f64>> {
    let n = SPECIAL.len() * SPECIAL.len();
    let mut start = vec![vec![0.0; n]; columns];
    for (i, &x) in SPECIAL.iter().enumerate() {
        for (j, &y) in SPECIAL.iter().enumerate() {
            start[a][i * SPECIAL.len() + j] = x;
            start[b][i * SPECIAL.len() + j] = y;
        }
    }
    start
}

#[test]
fn a_libm_call_with_an_equal_argument_takes_the_earlier_result() {
    // l0 = c0 / c1; l1 = tanh(l0); l2 = tanh(c0 / c2); c3 = l1; c4 = l2. With c1 == c2 the second
    // argument equals the first, and when it is ±0 the signs may differ.
    for f in [MathFn::Tanh, MathFn::Exp, MathFn::Cosh] {
        let before = mechanism(
            5,
            3,
            vec![
                set(Place::Local(0), bin(BinaryOp::Div, col(0), col(1))),
                set(Place::Local(1), math(f, local(0))),
                set(Place::Local(2), math(f, bin(BinaryOp::Div, col(0), col(2)))),
                set(Place::Column(3), local(1)),
                set(Place::Column(4), local(2)),
            ],
            vec![],
        );
        let mut after = before.clone();
        optimize(&mut after);
        let printed = sinew::mech::print::print_mechanism(&after);
        assert!(printed.contains("== %_arg"), "{printed}");
        // c0 over all values, c1 == c2 over all values (the reuse), and c1 != c2.
        let mut start = all_pairs(5, 0, 1);
        start[2] = start[1].clone();
        assert_same_bits(&before, &after, &start, false);
        let mut start = all_pairs(5, 1, 2);
        start[0] = vec![1.5; start[1].len()];
        assert_same_bits(&before, &after, &start, false);
        let mut start = all_pairs(5, 0, 2);
        start[1] = vec![-1.0; start[0].len()];
        assert_same_bits(&before, &after, &start, false);
    }
}

#[test]
fn arguments_that_differ_in_a_constant_or_not_at_all_are_left_alone() {
    // tanh(c0 / 2) and tanh(c0 / 3) are never equal; tanh(c0) twice with a write between is the
    // CSE's business (different values).
    let before = mechanism(
        5,
        2,
        vec![
            set(
                Place::Local(0),
                math(MathFn::Tanh, bin(BinaryOp::Div, col(0), c(2.0))),
            ),
            set(
                Place::Local(1),
                math(MathFn::Tanh, bin(BinaryOp::Div, col(0), c(3.0))),
            ),
            set(Place::Column(3), bin(BinaryOp::Add, local(0), local(1))),
        ],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    let printed = sinew::mech::print::print_mechanism(&after);
    assert!(!printed.contains("_arg"), "{printed}");
}

#[test]
fn a_saved_pointer_value_is_reused_in_nested_statements_and_checked_there() {
    // l0 = 0; while l0 < 3 { c1 = c1 + tanh(p * 2); if l0 > 0 { c2 = c2 + tanh(p * 2) };
    // c0 = c0 + 1; l0 = l0 + 1 }, p -> c0 of the same instance (changed by the loop) or a separate
    // value (unchanged): the nested tanh takes the saved value only while p is unchanged.
    let t = || math(MathFn::Tanh, bin(BinaryOp::Mul, ptr(), c(2.0)));
    let before = mechanism(
        3,
        1,
        vec![
            set(Place::Local(0), c(0.0)),
            Stmt::While {
                cond: bin(BinaryOp::Lt, local(0), c(3.0)),
                body: vec![
                    set(Place::Column(1), bin(BinaryOp::Add, col(1), t())),
                    Stmt::If {
                        cond: bin(BinaryOp::Gt, local(0), c(0.0)),
                        then: vec![set(Place::Column(2), bin(BinaryOp::Add, col(2), t()))],
                        otherwise: vec![],
                    },
                    set(Place::Column(0), bin(BinaryOp::Add, col(0), c(1.0))),
                    set(Place::Local(0), bin(BinaryOp::Add, local(0), c(1.0))),
                ],
            },
        ],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    let printed = sinew::mech::print::print_mechanism(&after);
    // One tanh before the loop and one in each checked fallback.
    assert_eq!(
        printed.matches("select(((ptr.p == %_ptr0").count(),
        2,
        "{printed}"
    );
    let start: Vec<Vec<f64>> = (0..3).map(|_| SPECIAL.to_vec()).collect();
    assert_same_bits(&before, &after, &start, true);
    assert_same_bits(&before, &after, &start, false);
}

#[test]
fn a_function_that_calls_libm_in_one_branch_only_is_saved_too() {
    // FUNCTION f(x) { if (x >= 8) { f = exp(-x) } else { f = 0 } }, called with p in a loop (as
    // yt_muscle's drive(Vd) in its Newton iteration).
    let f = Function {
        name: "f".into(),
        params: 1,
        locals: vec!["x".into(), "f".into()],
        result: Some(1),
        body: vec![Stmt::If {
            cond: bin(BinaryOp::Ge, local(0), c(8.0)),
            then: vec![set(
                Place::Local(1),
                math(MathFn::Exp, Expr::Unary(UnaryOp::Neg, Box::new(local(0)))),
            )],
            otherwise: vec![set(Place::Local(1), c(0.0))],
        }],
    };
    let call = || Expr::Call(0, vec![ptr()]);
    let before = mechanism(
        3,
        1,
        vec![
            set(Place::Local(0), c(0.0)),
            Stmt::While {
                cond: bin(BinaryOp::Lt, local(0), c(2.0)),
                body: vec![
                    set(Place::Column(1), bin(BinaryOp::Add, col(1), call())),
                    set(Place::Column(0), bin(BinaryOp::Mul, col(0), c(1.5))),
                    set(Place::Local(0), bin(BinaryOp::Add, local(0), c(1.0))),
                ],
            },
        ],
        vec![f],
    );
    let mut after = before.clone();
    optimize(&mut after);
    let printed = sinew::mech::print::print_mechanism(&after);
    assert!(printed.contains("select(((ptr.p == %_ptr0"), "{printed}");
    let mut start: Vec<Vec<f64>> = (0..3).map(|_| SPECIAL.to_vec()).collect();
    start[0].extend([8.0, 9.0, 12.0, 7.99, -8.0]);
    start[1].extend([0.0; 5]);
    start[2].extend([0.0; 5]);
    assert_same_bits(&before, &after, &start, true);
    assert_same_bits(&before, &after, &start, false);
}
