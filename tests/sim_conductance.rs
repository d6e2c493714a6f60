//! `[simulation] conductance = "symbolic"`: di/dv from the derivative of the current expressions
//! instead of NEURON's finite difference. On hh the two agree to round-off over a spike train, the
//! default stays NEURON's, and a current that depends on v through a FUNCTION call falls back to
//! the finite difference (with a warning) and so gives NEURON's numbers exactly.

mod lower_support;
use lower_support::Cell;
use sinew::mech::compile::compile_str_with;
use sinew::mech::ir::{BinaryOp, Expr, IonField, KernelKind, NodeField, Place, Stmt};
use sinew::mech::lower::{Conductance, LowerOptions};
use sinew::sim::{SimOptions, Simulation, model};
use std::path::Path;

/// models/validation/hh_soma with a `[simulation]` key added.
fn hh_soma(extra: &str) -> (Vec<f64>, usize) {
    let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/validation/hh_soma");
    let file = folder.join("model.toml");
    let text = std::fs::read_to_string(&file).expect("the validation model exists");
    let text = text.replacen("dt = 0.025\n", &format!("dt = 0.025\n{extra}\n"), 1);
    let m = model::parse(&file, &text).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::from_model(&file, &m, SimOptions::default()).unwrap();
    sim.run().unwrap();
    let traces = sim.traces();
    let v = traces.names.iter().position(|n| n == "v").unwrap();
    (traces.columns[v].clone(), sim.spikes().len())
}

#[test]
fn symbolic_and_difference_agree_on_hh_over_a_spike_train() {
    let (default, spikes) = hh_soma("");
    let (difference, _) = hh_soma("conductance = \"difference\"");
    let (symbolic, symbolic_spikes) = hh_soma("conductance = \"symbolic\"");
    assert!(
        spikes >= 3,
        "the pulse should make a spike train, got {spikes}"
    );
    assert_eq!(symbolic_spikes, spikes);
    assert_eq!(default, difference, "the default is the finite difference");
    let worst = default
        .iter()
        .zip(&symbolic)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "max |Δv| = {worst} mV");
    // They are different computations: the finite difference of hh's currents is not exact.
    assert!(
        worst > 0.0,
        "symbolic and finite difference gave identical traces"
    );
}

#[test]
fn an_unknown_conductance_method_is_a_model_error() {
    let file = Path::new("m.toml");
    let err = model::parse(file, "[simulation]\nconductance = \"exact\"\n").unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("exact") && msg.contains("symbolic") && msg.contains("difference"),
        "{msg}"
    );
}

fn symbolic_options() -> LowerOptions {
    LowerOptions {
        conductance: Conductance::Symbolic,
        ..Default::default()
    }
}

fn current_kernel(src: &str, conductance: Conductance) -> (Vec<Stmt>, Vec<String>) {
    let options = LowerOptions {
        conductance,
        ..Default::default()
    };
    let loaded = compile_str_with("t.mod", src, &options).unwrap_or_else(|f| {
        panic!(
            "{}",
            sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false)
        )
    });
    let warnings = loaded
        .diagnostics
        .iter()
        .map(|d| d.message.clone())
        .collect();
    let kernel = loaded
        .mechanism
        .kernel(KernelKind::Current)
        .expect("a Current kernel")
        .body
        .clone();
    (kernel, warnings)
}

/// How often BREAKPOINT's current is assigned in the kernel: twice for the finite difference.
fn assignments_of(body: &[Stmt], mech_column: u32) -> usize {
    body.iter()
        .filter(|s| matches!(s, Stmt::Assign(sinew::mech::ir::Place::Column(c), _) if *c == mech_column))
        .count()
}

const THROUGH_A_FUNCTION: &str = "
NEURON { SUFFIX fsq NONSPECIFIC_CURRENT i RANGE g }
PARAMETER { g = 0.001 }
ASSIGNED { v i }
BREAKPOINT { i = g * sq(v + 65) }
FUNCTION sq(x) { sq = x * x }
";

const POLYNOMIAL: &str = "
NEURON { SUFFIX poly NONSPECIFIC_CURRENT i RANGE g }
PARAMETER { g = 0.001 }
ASSIGNED { v i w }
BREAKPOINT {
    w = (v + 65) * (v + 65)
    if (v > 0) { w = w * 2 }
    i = g * w * v
}
";

#[test]
fn a_current_through_a_function_call_falls_back_with_a_warning_naming_the_mechanism() {
    let (symbolic, warnings) = current_kernel(THROUGH_A_FUNCTION, Conductance::Symbolic);
    let (difference, none) = current_kernel(THROUGH_A_FUNCTION, Conductance::Difference);
    assert!(none.is_empty(), "{none:?}");
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("mechanism `fsq`") && warnings[0].contains("finite difference"),
        "{}",
        warnings[0]
    );
    assert_eq!(symbolic, difference);
}

#[test]
fn symbolic_conductance_is_the_exact_derivative() {
    let (body, warnings) = current_kernel(POLYNOMIAL, Conductance::Symbolic);
    assert!(warnings.is_empty(), "{warnings:?}");
    let loaded = compile_str_with("t.mod", POLYNOMIAL, &LowerOptions::default())
        .unwrap_or_else(|_| panic!("compiles"));
    let i = loaded.mechanism.column("i").unwrap();
    assert_eq!(assignments_of(&body, i), 1, "one evaluation of BREAKPOINT");
    // i = g·w·v with w = (v + 65)², doubled for v > 0: di/dv = g·(w'·v + w).
    for v in [-80.0, -65.0, -30.0, 12.5] {
        let mech = compile_str_with("t.mod", POLYNOMIAL, &symbolic_options())
            .unwrap_or_else(|_| panic!("compiles"))
            .mechanism;
        let mut cell = Cell::from_mechanism(mech, 0.025);
        cell.v = v;
        cell.run(KernelKind::Current);
        let k = if v > 0.0 { 2.0 } else { 1.0 };
        let w = k * (v + 65.0) * (v + 65.0);
        let dw = k * 2.0 * (v + 65.0);
        let g = 0.001 * (dw * v + w);
        assert!(
            (cell.d - g).abs() <= 1e-15 * g.abs().max(1.0),
            "v {v}: d {} vs {g}",
            cell.d
        );
        assert!((cell.rhs + 0.001 * w * v).abs() <= 1e-15 * (w * v).abs().max(1.0));
    }
}

/// The node terms of a Current kernel: the last two statements, rhs then d.
fn node_terms(body: &[Stmt]) -> (&Expr, &Expr) {
    match &body[body.len() - 2..] {
        [
            Stmt::Assign(Place::Node(NodeField::Rhs), rhs),
            Stmt::Assign(Place::Node(NodeField::D), d),
        ] => (rhs, d),
        other => panic!("the kernel does not end with rhs and d: {other:?}"),
    }
}

fn mentions_area(e: &Expr) -> bool {
    match e {
        Expr::Load(Place::Node(NodeField::Area)) => true,
        Expr::Const(_) | Expr::Load(_) => false,
        Expr::Unary(_, a) => mentions_area(a),
        Expr::Binary(_, a, b) => mentions_area(a) || mentions_area(b),
        Expr::Select(a, b, c) => mentions_area(a) || mentions_area(b) || mentions_area(c),
        Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
            args.iter().any(mentions_area)
        }
    }
}

/// Runs the Current kernel at `v` (the helper cell's segment area is 100 µm², so a point
/// process's 1e2/area factor is 1 here) and returns (rhs, d).
fn current_at(src: &str, conductance: Conductance, v: f64) -> (f64, f64) {
    let options = LowerOptions {
        conductance,
        ..Default::default()
    };
    let mech = compile_str_with("t.mod", src, &options)
        .unwrap_or_else(|_| panic!("compiles"))
        .mechanism;
    let mut cell = Cell::from_mechanism(mech, 0.025);
    cell.v = v;
    cell.run(KernelKind::Current);
    (cell.rhs, cell.d)
}

/// An electrode current of a point process, nonlinear in v (nA).
const ELECTRODE: &str = "
NEURON { POINT_PROCESS elec ELECTRODE_CURRENT i RANGE g }
PARAMETER { g = 0.002 (uS) }
ASSIGNED { v (mV) i (nA) }
BREAKPOINT { i = g * (v + 65) * (v + 65) }
";

#[test]
fn a_point_process_electrode_current_has_the_finite_differences_signs_and_area_scaling() {
    let (body, warnings) = current_kernel(ELECTRODE, Conductance::Symbolic);
    assert!(warnings.is_empty(), "{warnings:?}");
    let (rhs, d) = node_terms(&body);
    // An ELECTRODE_CURRENT adds to rhs and subtracts its conductance from d, both nA scaled by
    // one factor (1e2/area, kept in a local the kernel computes from the segment's area).
    let (Expr::Binary(BinaryOp::Add, _, i_scaled), Expr::Binary(BinaryOp::Sub, _, g_scaled)) =
        (rhs, d)
    else {
        panic!("rhs += i, d -= g: {rhs:?} / {d:?}")
    };
    let (Expr::Binary(BinaryOp::Mul, _, f1), Expr::Binary(BinaryOp::Mul, _, f2)) =
        (&**i_scaled, &**g_scaled)
    else {
        panic!("scaled terms: {i_scaled:?} / {g_scaled:?}")
    };
    assert_eq!(f1, f2, "one scale factor");
    let factor = body.iter().find_map(|s| match s {
        Stmt::Assign(p, e) if Expr::Load(p.clone()) == **f1 => Some(e),
        _ => None,
    });
    assert!(
        factor.is_some_and(|e| mentions_area(e) || Expr::Load(Place::Node(NodeField::Area)) == *e),
        "the factor is computed from the area: {factor:?}"
    );
    for v in [-80.0, -65.0, -20.0] {
        let (rhs_s, d_s) = current_at(ELECTRODE, Conductance::Symbolic, v);
        let (rhs_f, d_f) = current_at(ELECTRODE, Conductance::Difference, v);
        let i = 0.002 * (v + 65.0) * (v + 65.0);
        let g = 0.002 * 2.0 * (v + 65.0);
        assert!((rhs_s - i).abs() <= 1e-15, "v {v}: rhs {rhs_s} vs {i}");
        assert!((d_s + g).abs() <= 1e-15, "v {v}: d {d_s} vs {}", -g);
        // NEURON's finite difference (step 0.001 mV) of a quadratic is off by g·0.0005/… only.
        assert_eq!(rhs_s, rhs_f, "v {v}");
        assert!((d_s - d_f).abs() <= 1e-5, "v {v}: d {d_s} vs {d_f}");
    }
}

/// A sodium current: its di/dv goes to the ion as well as to the node.
const SODIUM: &str = "
NEURON { SUFFIX naleak USEION na READ ena WRITE ina RANGE g }
PARAMETER { g = 0.001 (S/cm2) }
ASSIGNED { v (mV) ena (mV) ina (mA/cm2) }
BREAKPOINT { ina = g * (v - ena) * (v - ena) }
";

#[test]
fn an_ion_current_adds_its_symbolic_conductance_to_the_ions_didv() {
    let (body, warnings) = current_kernel(SODIUM, Conductance::Symbolic);
    assert!(warnings.is_empty(), "{warnings:?}");
    let didv: Vec<&Expr> = body
        .iter()
        .filter_map(|s| match s {
            Stmt::Assign(
                Place::Ion {
                    field: IonField::Didv,
                    ..
                },
                e,
            ) => Some(e),
            _ => None,
        })
        .collect();
    assert_eq!(didv.len(), 1, "one di/dv update");
    // di/dv += 2·g·(v − ena): the same derivative as the node's d, not a finite difference.
    let (_, d) = node_terms(&body);
    let Expr::Binary(BinaryOp::Add, _, g_node) = d else {
        panic!("d += g: {d:?}")
    };
    let Expr::Binary(BinaryOp::Add, _, g_ion) = didv[0] else {
        panic!("didv += g: {:?}", didv[0])
    };
    // One current: the node gets exactly the ion's term.
    assert_eq!(g_node, g_ion);
    assert!(
        !body
            .iter()
            .any(|s| matches!(s, Stmt::Assign(Place::Node(NodeField::V), _)))
    );
}
