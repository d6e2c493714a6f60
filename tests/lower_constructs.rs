//! FUNCTION_TABLE, LOCAL arrays, RANDOM, SOLVE … IFERROR, LONGITUDINAL_DIFFUSION and CONDUCTANCE
//! hints, each lowered and interpreted on one instance.
mod lower_support;
use lower_support::{Cell, compile};
use sinew::mech::compile::compile_str_with;
use sinew::mech::ir::KernelKind;
use sinew::mech::lower::LowerOptions;

/// NEURON 9.0.2: `table_tab1_ft(ys, xs)` with xs = [-10, 0, 5, 20], ys = [1, 3, -2, 7.5], then
/// `tab1(x)` through a FUNCTION of the mechanism (printed with repr by a NEURON Python driver).
const NEURON_TAB1: [(f64, f64); 9] = [
    (-50.0, 1.0),
    (-10.0, 1.0),
    (-3.3, 2.3400000000000003),
    (0.0, 3.0),
    (1.7, 1.3),
    (5.0, -2.0),
    (12.25, 2.591666666666667),
    (20.0, 7.5),
    (99.0, 7.5),
];

#[test]
fn function_table_1d_interpolates_like_neuron() {
    let src = "
NEURON { SUFFIX ft RANGE x, y }
FUNCTION_TABLE tab1(x)
ASSIGNED { x y }
INITIAL { y = tab1(x) }
";
    let mut cell = Cell::new(src, 0.025);
    *cell.global("_ft_tab1_n") = 4.0;
    for (k, (x, y)) in [(-10.0, 1.0), (0.0, 3.0), (5.0, -2.0), (20.0, 7.5)]
        .into_iter()
        .enumerate()
    {
        let xg = cell.mech.global("_ft_tab1_x").unwrap() as usize + k;
        let yg = cell.mech.global("_ft_tab1_y").unwrap() as usize + k;
        cell.globals[xg] = x;
        cell.globals[yg] = y;
    }
    let x_col = cell.mech.column("x").unwrap() as usize;
    for (x, expect) in NEURON_TAB1 {
        cell.columns[x_col][0] = x;
        cell.run(KernelKind::Init);
        let y = cell.col("y");
        assert_eq!(y, expect, "tab1({x}) = {y}, NEURON {expect}");
    }
    assert!(cell.rt.failures.is_empty());
}

#[test]
fn function_table_2d_is_bilinear_and_an_empty_table_fails() {
    let src = "
NEURON { SUFFIX ft2 RANGE a, b, y }
FUNCTION_TABLE tab2(a, b)
ASSIGNED { a b y }
INITIAL { y = tab2(a, b) }
";
    let mut cell = Cell::new(src, 0.025);
    // Empty: a failure, value 0.
    cell.run(KernelKind::Init);
    assert_eq!(cell.rt.failures.len(), 1);
    cell.rt.failures.clear();
    // f(a, b) = 1 + 2a - b + 0.5ab on a 3 × 2 grid: bilinear interpolation reproduces it.
    let f = |a: f64, b: f64| 1.0 + 2.0 * a - b + 0.5 * a * b;
    let (x1, x2) = ([0.0, 1.0, 3.0], [-1.0, 2.0]);
    *cell.global("_ft_tab2_n1") = 3.0;
    *cell.global("_ft_tab2_n2") = 2.0;
    let (g1, g2, gy) = (
        cell.mech.global("_ft_tab2_x1").unwrap() as usize,
        cell.mech.global("_ft_tab2_x2").unwrap() as usize,
        cell.mech.global("_ft_tab2_y").unwrap() as usize,
    );
    for (i, a) in x1.iter().enumerate() {
        cell.globals[g1 + i] = *a;
        for (j, b) in x2.iter().enumerate() {
            cell.globals[g2 + j] = *b;
            cell.globals[gy + i * 2 + j] = f(*a, *b);
        }
    }
    let (ca, cb) = (
        cell.mech.column("a").unwrap() as usize,
        cell.mech.column("b").unwrap() as usize,
    );
    for (a, b) in [(0.5, 0.0), (2.0, 1.5), (3.0, -1.0), (0.0, 2.0)] {
        cell.columns[ca][0] = a;
        cell.columns[cb][0] = b;
        cell.run(KernelKind::Init);
        assert!(
            (cell.col("y") - f(a, b)).abs() < 1e-12,
            "tab2({a}, {b}) = {}",
            cell.col("y")
        );
    }
    // Outside the grid: the edge values.
    cell.columns[ca][0] = 10.0;
    cell.columns[cb][0] = -5.0;
    cell.run(KernelKind::Init);
    assert!((cell.col("y") - f(3.0, -1.0)).abs() < 1e-12);
    assert!(cell.rt.failures.is_empty());
}

#[test]
fn local_arrays_hold_values_per_element() {
    let src = "
NEURON { SUFFIX la RANGE s }
ASSIGNED { s }
INITIAL { s = weighted(3) }
FUNCTION weighted(n) {
    LOCAL w[4], k
    FROM k = 0 TO 3 { w[k] = (k + 1) * n }
    weighted = w[0] + 10 * w[3]
}
";
    let mut cell = Cell::new(src, 0.025);
    cell.run(KernelKind::Init);
    assert_eq!(cell.col("s"), 3.0 + 10.0 * 12.0);
}

#[test]
fn random_functions_draw_from_the_instance_stream() {
    // NEURON 9.0.2's numbers for the stream (1, 0, 1) from seq 1, word 1 (setseq 5), with NEURON's
    // arithmetic around the draws (a + (b - a)·u, mean·negexp, mean + sd·normal).
    let src = "
NEURON { SUFFIX rnd RANDOM r RANGE u, u2, e, e2, nrm, nrm2 }
ASSIGNED { u u2 e e2 nrm nrm2 }
INITIAL {
    random_setseq(r, 5)
    u = random_uniform(r)
    u2 = random_uniform(r, 2, 6)
    e = random_negexp(r)
    e2 = random_negexp(r, 3)
    nrm = random_normal(r)
    nrm2 = random_normal(r, -1, 2)
}
";
    let mut cell = Cell::new(src, 0.025);
    cell.run(KernelKind::Init);
    assert_eq!(
        [cell.col("u"), cell.col("u2"), cell.col("e"), cell.col("e2")],
        [
            0.9524070753361082,
            3.2671952011838568,
            1.2429724896851366,
            0.8088523602096778
        ]
    );
    assert_eq!(
        [cell.col("nrm"), cell.col("nrm2")],
        [-0.6957815442507314, -0.8011052755931845]
    );
}

#[test]
fn iferror_runs_the_handler_instead_of_failing() {
    // x^2 = -1 has no real root: Newton (x ← (x - 1/x)/2 from 0.5) wanders and cannot converge.
    let src = "
NEURON { SUFFIX ie RANGE failed }
STATE { x }
ASSIGNED { failed }
INITIAL { x = 0.5 failed = 0 SOLVE eq IFERROR { failed = 1 } }
NONLINEAR eq { ~ x * x = -1 }
";
    let mut cell = Cell::new(src, 0.025);
    cell.run(KernelKind::Init);
    assert_eq!(cell.col("failed"), 1.0);
    assert!(cell.rt.failures.is_empty(), "{:?}", cell.rt.failures);
    // A solvable system leaves the flag alone.
    let mut ok = Cell::new(&src.replace("-1 }", "4 }"), 0.025);
    ok.run(KernelKind::Init);
    assert_eq!(ok.col("failed"), 0.0);
    assert!((ok.col("x") - 2.0).abs() < 1e-9);
}

#[test]
fn longitudinal_diffusion_exposes_coefficients_and_volumes() {
    let src = "
NEURON { SUFFIX ld USEION ca READ ica WRITE cai GLOBAL vrat }
DEFINE N 3
PARAMETER { DCa = 0.6 }
ASSIGNED { ica vrat[N] cai }
STATE { ca[N] }
INITIAL { FROM i = 0 TO N-1 { vrat[i] = i + 1 ca[i] = 0 } }
BREAKPOINT { SOLVE st METHOD sparse }
KINETIC st {
    COMPARTMENT i, diam*diam*vrat[i] {ca}
    LONGITUDINAL_DIFFUSION i, DCa*diam*diam*vrat[i] {ca}
    FROM i = 0 TO N-2 { ~ ca[i] <-> ca[i+1] (1, 1) }
}
";
    let mech = compile(src);
    assert!(mech.kernel(KernelKind::LongitudinalDiffusion).is_some());
    let coef = mech.column("_ldiff_ca").expect("coefficient columns");
    let vol = mech.column("_ldvol_ca").expect("volume columns");
    assert_eq!(mech.columns[coef as usize].array_len, 3);
    // Evaluating the IR needs an ion; the printed kernel shows what is computed per element.
    let text = sinew::mech::print::print_mechanism(&mech);
    let kernel = text
        .split("kernel LongitudinalDiffusion")
        .nth(1)
        .expect("kernel printed");
    for k in 0..3 {
        let name = if k == 0 {
            "_ldiff_ca".to_string()
        } else {
            format!("_ldiff_ca[{k}]")
        };
        assert!(kernel.contains(&format!("col.{name} =")), "{kernel}");
    }
    assert!(vol > coef);
}

#[test]
fn conductance_hints_match_the_finite_difference_for_an_ohmic_current() {
    let src = "
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
PARAMETER { g = 0.001 e = -70 }
ASSIGNED { i v }
BREAKPOINT { i = g * (v - e) CONDUCTANCE g }
";
    let hinted = compile_str_with(
        "leak.mod",
        src,
        &LowerOptions {
            conductance_hints: true,
            ..Default::default()
        },
    )
    .unwrap_or_else(|_| panic!("compiles"))
    .mechanism;
    let mut with_hint = Cell::from_mechanism(hinted, 0.025);
    let mut default = Cell::new(src, 0.025);
    for cell in [&mut with_hint, &mut default] {
        cell.v = -52.0;
        cell.run(KernelKind::Current);
    }
    assert_eq!(with_hint.d, 0.001, "the hint itself");
    assert!(
        (default.d - 0.001).abs() < 1e-12,
        "finite difference {}",
        default.d
    );
    assert_eq!(with_hint.rhs, default.rhs);
    assert_eq!(with_hint.rhs, -(0.001 * (-52.0 + 70.0)));
}

const STDP: &str = "
NEURON { POINT_PROCESS stdp RANGE tpost }
ASSIGNED { tpost }
INITIAL { tpost = -1 }
NET_RECEIVE(w, tp) {
    if (flag == 2) {
        tpost = t
        FOR_NETCONS(w1, tp1) { w1 = w1 + 0.5 * exp((tp1 - t) / 10) }
    } else {
        tp = t
    }
}
";

#[test]
fn for_netcons_runs_its_body_per_netcon_after_net_receive() {
    let mut cell = Cell::new(STDP, 0.025);
    cell.run(KernelKind::Init);
    assert_eq!(cell.col("_fornetcons_pending"), 0.0);
    cell.t = 3.0;
    cell.flag = 2.0;
    cell.run(KernelKind::NetReceive);
    assert_eq!(cell.col("tpost"), 3.0);
    assert_eq!(cell.col("_fornetcons_pending"), 1.0);
    // The simulator's part: the ForNetcons kernel once per NetCon, with its weights.
    let mut weights = [[1.0, 2.0], [0.2, 3.0]];
    for w in &mut weights {
        cell.net_args[..2].copy_from_slice(w);
        cell.run(KernelKind::ForNetcons);
        w.copy_from_slice(&cell.net_args[..2]);
    }
    assert_eq!(weights[0], [1.0 + 0.5 * (-0.1f64).exp(), 2.0]);
    assert_eq!(weights[1], [0.2 + 0.5, 3.0]);
    // Not pending: the kernel does nothing.
    let id = cell.mech.column("_fornetcons_pending").unwrap() as usize;
    cell.columns[id][0] = 0.0;
    cell.net_args[..2].copy_from_slice(&[7.0, 0.0]);
    cell.run(KernelKind::ForNetcons);
    assert_eq!(cell.net_args[0], 7.0);
}

#[test]
fn for_netcons_is_refused_when_deferring_it_would_change_the_result() {
    let src = STDP.replace(
        "tpost = t\n        FOR_NETCONS(w1, tp1) { w1 = w1 + 0.5 * exp((tp1 - t) / 10) }",
        "FOR_NETCONS(w1, tp1) { w1 = w1 + tpost }\n        tpost = t",
    );
    let Err(f) = sinew::mech::compile::compile_str("stdp.mod", &src) else {
        panic!("must be refused")
    };
    let text = sinew::nmodl::diag::render(&f.sources, &f.diagnostics, false);
    assert!(
        text.contains("FOR_NETCONS") && text.contains("`tpost`"),
        "{text}"
    );
}

/// A long flat chain of `+ - * / ^` (990 terms over 50 lines; nocmodl accepts such sums) parses,
/// lowers and runs: the parser's depth limit (1000) leaves room for it, and every recursive pass
/// stays within a test thread's 2 MB stack.
#[test]
fn long_flat_operator_chains_lower_and_run() {
    for op in ["+", "-", "*", "/", "^"] {
        let terms: Vec<String> = (0..990).map(|_| "x".to_string()).collect();
        let lines: Vec<String> = terms
            .chunks(20)
            .map(|c| c.join(&format!(" {op} ")))
            .collect();
        let chain = lines.join(&format!(" {op}\n"));
        let src = format!(
            "NEURON {{ SUFFIX chain RANGE x, y }}\nASSIGNED {{ x y }}\nINITIAL {{ y = {chain} }}\n"
        );
        let mut cell = Cell::new(&src, 0.025);
        let x_col = cell.mech.column("x").unwrap() as usize;
        cell.columns[x_col][0] = 1.0;
        cell.run(KernelKind::Init);
        let expect = match op {
            "+" => 990.0,
            "-" => -988.0,
            _ => 1.0,
        };
        assert_eq!(cell.col("y"), expect, "chain of {op}");
    }
}
