//! derivimplicit's Jacobian sees a state's effect through LOCALs and ASSIGNED assigned earlier in
//! the DERIVATIVE block, as NEURON's central difference over the whole block does.
use sinew::mech::compile::compile_str;
use sinew::mech::ir::{BinaryOp, Expr, Kernel, KernelKind, LocalId, MathFn, Place, Stmt, UnaryOp};

/// The last assignment to local `l` anywhere in `stmts`.
fn assignment(stmts: &[Stmt], l: LocalId) -> Option<&Expr> {
    let mut found = None;
    for s in stmts {
        match s {
            Stmt::Assign(Place::Local(k), e) if *k == l => found = Some(e),
            Stmt::If {
                then, otherwise, ..
            } => found = assignment(then, l).or(assignment(otherwise, l)).or(found),
            Stmt::While { body, .. } => found = assignment(body, l).or(found),
            _ => {}
        }
    }
    found
}

/// `e` with the state column at `m`, each local read by its assignment in `kernel`.
fn eval(e: &Expr, kernel: &Kernel, m: f64) -> f64 {
    let ev = |a: &Expr| eval(a, kernel, m);
    match e {
        Expr::Const(x) => *x,
        Expr::Load(Place::Column(_)) => m,
        Expr::Load(Place::Local(l)) => ev(assignment(&kernel.body, *l).expect("assigned local")),
        Expr::Unary(UnaryOp::Neg, a) => -ev(a),
        Expr::Binary(op, a, b) => {
            let (a, b) = (ev(a), ev(b));
            match op {
                BinaryOp::Add => a + b,
                BinaryOp::Sub => a - b,
                BinaryOp::Mul => a * b,
                BinaryOp::Div => a / b,
                other => panic!("unexpected {other:?}"),
            }
        }
        Expr::Math(MathFn::Exp, args) => ev(&args[0]).exp(),
        other => panic!("unexpected {other:?}"),
    }
}

fn state_kernel(src: &str) -> Kernel {
    let loaded = compile_str("x.mod", src).unwrap_or_else(|f| {
        panic!(
            "{}",
            sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false)
        )
    });
    let (_, kernel) = loaded
        .mechanism
        .kernels
        .into_iter()
        .find(|(k, _)| *k == KernelKind::State)
        .expect("a State kernel");
    kernel
}

fn state_kernel_entry(src: &str, name: &str) -> (Kernel, Expr) {
    let kernel = state_kernel(src);
    let l = kernel
        .locals
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("no local {name}: {:?}", kernel.locals)) as LocalId;
    let e = assignment(&kernel.body, l).expect("entry assigned").clone();
    (kernel.clone(), e)
}

#[test]
fn jacobian_through_a_local_assigned_from_the_state() {
    let src = "
NEURON { SUFFIX x }
STATE { m }
BREAKPOINT { SOLVE s METHOD derivimplicit }
DERIVATIVE s {
    LOCAL a
    a = exp(-m)
    m' = a - m
}
";
    let (kernel, entry) = state_kernel_entry(src, "_j0_0");
    for m in [0.0, 0.3, 2.0] {
        let got = eval(&entry, &kernel, m);
        let want = -(-m).exp() - 1.0;
        assert!(
            (got - want).abs() < 1e-14,
            "m = {m}: ∂f/∂m = {got}, want {want}"
        );
    }
}

#[test]
fn jacobian_through_an_assigned_in_an_if() {
    // An ASSIGNED set in both branches of an `if` on the state: a Select, differentiated per branch.
    let src = "
NEURON { SUFFIX x RANGE b }
STATE { m }
ASSIGNED { b }
BREAKPOINT { SOLVE s METHOD derivimplicit }
DERIVATIVE s {
    if (m > 1) { b = 2*m } else { b = 3*m }
    m' = b*m
}
";
    let kernel = &state_kernel(src);
    let l = kernel.locals.iter().position(|n| n == "_j0_0").unwrap() as LocalId;
    let entry = assignment(&kernel.body, l).unwrap();
    assert!(has_select(entry), "expected a Select, got {entry:?}");
}

fn has_select(e: &Expr) -> bool {
    match e {
        Expr::Select(..) => true,
        Expr::Unary(_, a) => has_select(a),
        Expr::Binary(_, a, b) => has_select(a) || has_select(b),
        Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
            args.iter().any(has_select)
        }
        _ => false,
    }
}

#[test]
fn a_procedure_reading_the_state_falls_back_to_neurons_difference() {
    // rates() reads m from the instance: not an expression of m, so the column is NEURON's central
    // difference over the block (the block is run three more times when the Jacobian is rebuilt).
    let src = "
NEURON { SUFFIX x RANGE a }
STATE { m }
ASSIGNED { a }
BREAKPOINT { SOLVE s METHOD derivimplicit }
DERIVATIVE s {
    rates()
    m' = a - m
}
PROCEDURE rates() { a = exp(-m) }
";
    let kernel = &state_kernel(src);
    assert!(
        kernel.locals.iter().any(|n| n == "_fd_h"),
        "expected a central difference: {:?}",
        kernel.locals
    );
}
