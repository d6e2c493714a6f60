//! The bit-identical IR optimisation (`sinew::mech::opt`): common subexpressions and loop-invariant
//! values on hand-built IR, what must not be shared (values across writes, through POINTERs, impure
//! calls, `Select` branches), and every shipped mechanism run before vs after the pass on random data
//! by the interpreter and the scalar JIT, compared bit for bit.

use sinew::jit::harness::{Instances, Recorder, Rng};
use sinew::jit::{JitOptions, compile};
use sinew::mech::Executable;
use sinew::mech::compile::{CompileOptions, load_mechanism_with};
use sinew::mech::interp::Interpreted;
use sinew::mech::ir::*;
use sinew::mech::opt::optimize;
use std::path::{Path, PathBuf};

mod ir_support;
use ir_support::{bin, c, col, column, local};

fn tanh(a: Expr) -> Expr {
    Expr::Math(MathFn::Tanh, vec![a])
}

/// A density mechanism with columns `x`, `y`, `z`, one POINTER, the given functions and one State
/// kernel.
fn mechanism(locals: usize, body: Vec<Stmt>, functions: Vec<Function>) -> Mechanism {
    let columns = vec![column("x"), column("y"), column("z")];
    ir_support::mechanism(columns, locals, body, functions)
}

fn count_math(stmts: &[Stmt], f: MathFn) -> usize {
    fn e(x: &Expr, f: MathFn) -> usize {
        match x {
            Expr::Const(_) | Expr::Load(_) => 0,
            Expr::Unary(_, a) => e(a, f),
            Expr::Binary(_, a, b) => e(a, f) + e(b, f),
            Expr::Math(g, args) => {
                usize::from(*g == f) + args.iter().map(|a| e(a, f)).sum::<usize>()
            }
            Expr::Call(_, args) | Expr::Runtime(_, args) => args.iter().map(|a| e(a, f)).sum(),
            Expr::Select(a, b, d) => e(a, f) + e(b, f) + e(d, f),
        }
    }
    stmts
        .iter()
        .map(|s| match s {
            Stmt::Assign(_, x) | Stmt::Eval(x) => e(x, f),
            Stmt::If {
                cond,
                then,
                otherwise,
            } => e(cond, f) + count_math(then, f) + count_math(otherwise, f),
            Stmt::While { cond, body } => e(cond, f) + count_math(body, f),
            Stmt::SolveDense { a, b, .. } => a.iter().chain(b).map(|x| e(x, f)).sum(),
            Stmt::Return => 0,
        })
        .sum()
}

fn state_body(m: &Mechanism) -> &[Stmt] {
    &m.kernel(KernelKind::State).unwrap().body
}

/// Runs the State kernel of `m` through the interpreter on fixed data; returns every value.
fn run_state(m: &Mechanism, seed: u64) -> Vec<u64> {
    let mut rng = Rng::new(seed);
    let mut data = Instances::random(m, 3, &mut rng);
    data.run(
        &Interpreted::new(m.clone()),
        KernelKind::State,
        0,
        &mut Recorder::default(),
    );
    data.values(m).iter().map(|(_, x)| x.to_bits()).collect()
}

#[test]
fn repeated_libm_call_is_computed_once_into_a_local() {
    // y = tanh(x * 2) + 1;  z = tanh(x * 2) * 3
    let t = || tanh(bin(BinaryOp::Mul, col(0), c(2.0)));
    let before = mechanism(
        0,
        vec![
            Stmt::Assign(Place::Column(1), bin(BinaryOp::Add, t(), c(1.0))),
            Stmt::Assign(Place::Column(2), bin(BinaryOp::Mul, t(), c(3.0))),
        ],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    assert_eq!(count_math(state_body(&before), MathFn::Tanh), 2);
    assert_eq!(count_math(state_body(&after), MathFn::Tanh), 1);
    let k = after.kernel(KernelKind::State).unwrap();
    assert!(
        k.locals.iter().any(|l| l.starts_with("_cse")),
        "{:?}",
        k.locals
    );
    assert_eq!(run_state(&before, 1), run_state(&after, 1));
}

#[test]
fn a_write_in_between_stops_sharing() {
    // y = tanh(x); x = 5; z = tanh(x): the second tanh sees the new x.
    let before = mechanism(
        0,
        vec![
            Stmt::Assign(Place::Column(1), tanh(col(0))),
            Stmt::Assign(Place::Column(0), c(5.0)),
            Stmt::Assign(Place::Column(2), tanh(col(0))),
        ],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    assert_eq!(count_math(state_body(&after), MathFn::Tanh), 2);
    assert_eq!(run_state(&before, 2), run_state(&after, 2));
}

#[test]
fn a_pointer_read_is_not_shared_across_a_column_write() {
    // The POINTER may point to column x of this very instance.
    let p = || tanh(Expr::Load(Place::Pointer(0)));
    let before = mechanism(
        0,
        vec![
            Stmt::Assign(Place::Column(1), p()),
            Stmt::Assign(Place::Column(0), c(5.0)),
            Stmt::Assign(Place::Column(2), p()),
        ],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    assert_eq!(count_math(state_body(&after), MathFn::Tanh), 2);
    // Even a write of another column stops sharing (the POINTER may point to it)...
    let mut other = mechanism(
        0,
        vec![
            Stmt::Assign(Place::Column(1), p()),
            Stmt::Assign(Place::Column(2), p()),
        ],
        vec![],
    );
    optimize(&mut other);
    assert_eq!(count_math(state_body(&other), MathFn::Tanh), 2);
    // ...but writing locals in between does not.
    let mut shared = mechanism(
        2,
        vec![
            Stmt::Assign(Place::Local(0), p()),
            Stmt::Assign(Place::Local(1), p()),
        ],
        vec![],
    );
    optimize(&mut shared);
    assert_eq!(count_math(state_body(&shared), MathFn::Tanh), 1);
}

#[test]
fn a_select_branch_does_not_start_sharing_but_reuses() {
    // y = cond ? tanh(x) : 0;  z = tanh(x): the branch may not run, so its tanh is not the one kept.
    let before = mechanism(
        0,
        vec![
            Stmt::Assign(
                Place::Column(1),
                Expr::Select(Box::new(col(2)), Box::new(tanh(col(0))), Box::new(c(0.0))),
            ),
            Stmt::Assign(Place::Column(2), tanh(col(0))),
        ],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    assert_eq!(count_math(state_body(&after), MathFn::Tanh), 2);
    // The other way round, the branch reuses the value computed before it.
    let mut reuse = mechanism(
        0,
        vec![
            Stmt::Assign(Place::Column(2), tanh(col(0))),
            Stmt::Assign(
                Place::Column(1),
                Expr::Select(Box::new(col(2)), Box::new(tanh(col(0))), Box::new(c(0.0))),
            ),
        ],
        vec![],
    );
    let reference = reuse.clone();
    optimize(&mut reuse);
    assert_eq!(count_math(state_body(&reuse), MathFn::Tanh), 1);
    assert_eq!(run_state(&reference, 3), run_state(&reuse, 3));
}

#[test]
fn impure_procedure_calls_are_left_alone_and_invalidate() {
    // procedure bump() { x = x + 1 }; y = tanh(x); bump(); z = tanh(x)
    let bump = Function {
        name: "bump".into(),
        params: 0,
        locals: vec![],
        result: None,
        body: vec![Stmt::Assign(
            Place::Column(0),
            bin(BinaryOp::Add, col(0), c(1.0)),
        )],
    };
    let before = mechanism(
        0,
        vec![
            Stmt::Assign(Place::Column(1), tanh(col(0))),
            Stmt::Eval(Expr::Call(0, vec![])),
            Stmt::Assign(Place::Column(2), tanh(col(0))),
        ],
        vec![bump],
    );
    let mut after = before.clone();
    optimize(&mut after);
    assert_eq!(count_math(state_body(&after), MathFn::Tanh), 2);
    assert_eq!(run_state(&before, 4), run_state(&after, 4));
}

#[test]
fn pure_function_calls_are_shared() {
    // function f(a) { f = tanh(a / y) }; z = f(x) + f(x)
    let f = Function {
        name: "f".into(),
        params: 1,
        locals: vec!["a".into(), "f".into()],
        result: Some(1),
        body: vec![Stmt::Assign(
            Place::Local(1),
            tanh(bin(BinaryOp::Div, local(0), col(1))),
        )],
    };
    let call = || Expr::Call(0, vec![col(0)]);
    let before = mechanism(
        0,
        vec![Stmt::Assign(
            Place::Column(2),
            bin(BinaryOp::Add, call(), call()),
        )],
        vec![f],
    );
    let mut after = before.clone();
    optimize(&mut after);
    let printed = sinew::mech::print::print_mechanism(&after);
    assert_eq!(printed.matches("call f(").count(), 1, "{printed}");
    assert_eq!(run_state(&before, 5), run_state(&after, 5));
}

#[test]
fn loop_invariant_values_move_before_the_loop() {
    // l0 = 0; while l0 < 3 { l0 = l0 + 1; x = x + tanh(y * 2) * cosh(x) }
    let body = vec![
        Stmt::Assign(Place::Local(0), bin(BinaryOp::Add, local(0), c(1.0))),
        Stmt::Assign(
            Place::Column(0),
            bin(
                BinaryOp::Add,
                col(0),
                bin(
                    BinaryOp::Mul,
                    tanh(bin(BinaryOp::Mul, col(1), c(2.0))),
                    Expr::Math(MathFn::Cosh, vec![col(0)]),
                ),
            ),
        ),
    ];
    let before = mechanism(
        1,
        vec![
            Stmt::Assign(Place::Local(0), c(0.0)),
            Stmt::While {
                cond: bin(BinaryOp::Lt, local(0), c(3.0)),
                body,
            },
        ],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    let stmts = state_body(&after);
    let Some(Stmt::While { body, .. }) = stmts.iter().find(|s| matches!(s, Stmt::While { .. }))
    else {
        panic!("no loop left: {stmts:?}");
    };
    assert_eq!(
        count_math(body, MathFn::Tanh),
        0,
        "tanh(y*2) stays in the loop"
    );
    assert_eq!(
        count_math(body, MathFn::Cosh),
        1,
        "cosh(x) depends on the loop"
    );
    assert_eq!(count_math(stmts, MathFn::Tanh), 1);
    assert_eq!(run_state(&before, 6), run_state(&after, 6));
}

#[test]
fn values_written_in_the_loop_are_not_hoisted() {
    // while l0 < 3 { l0 = l0 + 1; y = tanh(x); x = y + 1 }: tanh(x) reads what the loop writes.
    let before = mechanism(
        1,
        vec![Stmt::While {
            cond: bin(BinaryOp::Lt, local(0), c(3.0)),
            body: vec![
                Stmt::Assign(Place::Local(0), bin(BinaryOp::Add, local(0), c(1.0))),
                Stmt::Assign(Place::Column(1), tanh(col(0))),
                Stmt::Assign(Place::Column(0), bin(BinaryOp::Add, col(1), c(1.0))),
            ],
        }],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    let Some(Stmt::While { body, .. }) = state_body(&after).last() else {
        panic!("no loop");
    };
    assert_eq!(count_math(body, MathFn::Tanh), 1);
    assert_eq!(run_state(&before, 7), run_state(&after, 7));
}

fn mod_files(dir: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("reading {}: {e}", root.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mod"))
        .collect();
    files.sort();
    files
}

fn load(path: &Path, optimize: bool) -> Mechanism {
    let options = CompileOptions {
        optimize,
        ..CompileOptions::default()
    };
    load_mechanism_with(path, &[], &options)
        .unwrap_or_else(|_| panic!("{} compiles", path.display()))
        .mechanism
}

/// Runs every kernel in order on the same random data; returns all values and runtime calls after
/// each kernel, as bits.
fn trace(m: &Mechanism, exe: &dyn Executable, seed: u64) -> Vec<(String, u64)> {
    let mut rng = Rng::new(seed);
    let mut data = Instances::random(m, 5, &mut rng);
    let mut out = Vec::new();
    for (kind, _) in &m.kernels {
        let instance = if matches!(kind, KernelKind::NetReceive | KernelKind::NetReceiveInit) {
            2
        } else {
            0
        };
        let mut calls = Recorder::default();
        data.run(exe, *kind, instance, &mut calls);
        for (name, x) in data.values(m) {
            out.push((format!("{kind:?} {name}"), x.to_bits()));
        }
        for call in &calls.calls {
            out.push((
                format!("{kind:?} call {} {}", call.what, call.instance),
                call.args
                    .iter()
                    .fold(0u64, |h, a| h.rotate_left(7) ^ a.to_bits()),
            ));
        }
    }
    out
}

#[test]
fn every_shipped_mechanism_gives_the_same_bits_after_the_pass() {
    let mut files = mod_files("mechanisms");
    files.extend(mod_files("models/mechanisms"));
    assert!(files.len() >= 20, "found {} .mod files", files.len());
    let mut changed = 0;
    for path in &files {
        let plain = load(path, false);
        let optimised = load(path, true);
        if plain != optimised {
            changed += 1;
        }
        let label = path.display();
        let jit = compile(&optimised, &JitOptions::scalar())
            .unwrap_or_else(|e| panic!("{label}: JIT: {e}"));
        for seed in 1..=4 {
            let reference = trace(&plain, &Interpreted::new(plain.clone()), seed);
            let interpreted = trace(&optimised, &Interpreted::new(optimised.clone()), seed);
            let compiled = trace(&optimised, &jit, seed);
            assert_eq!(reference.len(), interpreted.len(), "{label}");
            for ((name, a), ((_, b), (_, j))) in
                reference.iter().zip(interpreted.iter().zip(&compiled))
            {
                assert!(
                    a == b && a == j,
                    "{label} seed {seed}: {name}: before {:e}, after {:e}, JIT after {:e}",
                    f64::from_bits(*a),
                    f64::from_bits(*b),
                    f64::from_bits(*j)
                );
            }
        }
    }
    // The pass does something on the shipped set (hh's rates, the Newton solvers).
    assert!(changed >= 5, "only {changed} mechanisms changed");
}

/// Runs the State kernel with POINTER 0 of instance `i` pointing to column 0 of instance `i` itself
/// (so the loop's column writes change what the pointer reads); returns every column value.
fn run_self_pointing(m: &Mechanism, start: &[f64]) -> Vec<u64> {
    let mut data = Instances::new(m, start.len());
    data.columns = vec![start.to_vec(); m.columns.len()];
    let exe = Interpreted::new(m.clone());
    data.run_pointing_into_column(&exe, KernelKind::State, 0, &mut Recorder::default(), 0);
    data.columns.iter().flatten().map(|x| x.to_bits()).collect()
}

#[test]
fn pointer_values_are_saved_before_a_loop_but_checked_inside() {
    // l0 = 0; while l0 < 3 { l0 = l0 + 1; y = y + tanh(p * 2); x = x + 1 }, with p -> x of the same
    // instance: the saved tanh is valid in the first iteration only.
    let before = mechanism(
        1,
        vec![
            Stmt::Assign(Place::Local(0), c(0.0)),
            Stmt::While {
                cond: bin(BinaryOp::Lt, local(0), c(3.0)),
                body: vec![
                    Stmt::Assign(Place::Local(0), bin(BinaryOp::Add, local(0), c(1.0))),
                    Stmt::Assign(
                        Place::Column(1),
                        bin(
                            BinaryOp::Add,
                            col(1),
                            tanh(bin(BinaryOp::Mul, Expr::Load(Place::Pointer(0)), c(2.0))),
                        ),
                    ),
                    Stmt::Assign(Place::Column(0), bin(BinaryOp::Add, col(0), c(1.0))),
                ],
            },
        ],
        vec![],
    );
    let mut after = before.clone();
    optimize(&mut after);
    let printed = sinew::mech::print::print_mechanism(&after);
    assert!(printed.contains("select(((ptr.p == %_ptr0"), "{printed}");
    // Zero, NaN, negative zero and ordinary values: the saved value is used only when valid.
    let start = [0.0, -0.0, f64::NAN, 0.3, -1.5];
    let (a, b) = (
        run_self_pointing(&before, &start),
        run_self_pointing(&after, &start),
    );
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(
            x == y || (f64::from_bits(*x).is_nan() && f64::from_bits(*y).is_nan()),
            "value {k}: before {:e}, after {:e}",
            f64::from_bits(*x),
            f64::from_bits(*y)
        );
    }
    // The loop really did change what the pointer reads (else this test would show nothing): y of
    // instance 3 is not what a tanh saved once would give.
    let saved_once = ((0.3 + (0.6f64).tanh()) + (0.6f64).tanh()) + (0.6f64).tanh();
    assert_ne!(f64::from_bits(b[5 + 3]), saved_once);
}

/// Runs the State kernel through the interpreter; returns every value and the failures recorded.
fn run_state_with_calls(m: &Mechanism) -> (Vec<u64>, Vec<(String, Vec<u64>)>) {
    let mut rng = Rng::new(9);
    let mut data = Instances::random(m, 1, &mut rng);
    let mut calls = Recorder::default();
    data.run(
        &Interpreted::new(m.clone()),
        KernelKind::State,
        0,
        &mut calls,
    );
    (
        data.values(m).iter().map(|(_, x)| x.to_bits()).collect(),
        calls
            .calls
            .iter()
            .map(|c| {
                (
                    c.what.to_string(),
                    c.args.iter().map(|a| a.to_bits()).collect(),
                )
            })
            .collect(),
    )
}

#[test]
fn small_solves_written_out_give_the_bits_of_solve_dense() {
    // Ties, zeros of both signs, NaN, infinities, tiny and huge entries: every pivot path and every
    // singular case of solve_dense for n = 1 and 2.
    let special = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        2.0,
        -2.0,
        0.5,
        3.0,
        1e-300,
        1e300,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut rng = Rng::new(11);
    let pick = |rng: &mut Rng| {
        if rng.uniform() < 0.5 {
            special[(rng.uniform() * special.len() as f64) as usize % special.len()]
        } else {
            rng.range(-3.0, 3.0)
        }
    };
    let mut inlined = 0;
    for case in 0..3000 {
        let n: u32 = if case % 4 == 0 { 1 } else { 2 };
        let a: Vec<Expr> = (0..n * n).map(|_| c(pick(&mut rng))).collect();
        let b: Vec<Expr> = (0..n).map(|_| c(pick(&mut rng))).collect();
        let mut body = vec![Stmt::SolveDense {
            n,
            a,
            b,
            out: (0..n).collect(),
        }];
        for k in 0..n {
            body.push(Stmt::Assign(Place::Column(k), local(k)));
        }
        let before = mechanism(2, body, vec![]);
        let mut after = before.clone();
        optimize(&mut after);
        if !state_body(&after)
            .iter()
            .any(|s| matches!(s, Stmt::SolveDense { .. }))
        {
            inlined += 1;
        }
        let (x, y) = (run_state_with_calls(&before), run_state_with_calls(&after));
        assert_eq!(x, y, "case {case}: {:?}", state_body(&before));
    }
    assert_eq!(inlined, 3000, "every 1x1 and 2x2 solve is written out");
}
