//! How NEURON 9's RANDOM functions are lowered where their arguments or their block's runs matter:
//! random_uniform(r, a, b) and random_normal(r, mean, sd) evaluate each argument once, the last
//! first (as NEURON's mechanisms compiled by g++ do), and a DERIVATIVE block solved by
//! derivimplicit that cannot be written out runs as often as NEURON's nrn_newton_thread runs it.
//! Each lowered and interpreted on one instance (tests/lower_support); the numbers NEURON gives are
//! checked by models/validation/random123_derivimplicit in tests/neuron_diff.rs.
mod lower_support;
use lower_support::Cell;
use sinew::mech::ir::KernelKind;
use sinew::mech::random123::{Random123, RandomOp};

/// The first `n` uniform numbers of NEURON's default stream of a mechanism's first RANDOM variable
/// (ids 1, 0, 1), as the test runtime draws them.
fn uniforms(n: usize) -> Vec<f64> {
    let mut r = Random123::new([1, 0, 1], 0);
    (0..n)
        .map(|_| r.apply(RandomOp::Uniform, [0.0; 3]))
        .collect()
}

#[test]
fn random_uniform_evaluates_an_argument_with_an_effect_once() {
    let src = "
NEURON { SUFFIX ru RANDOM r RANGE k, w }
ASSIGNED { k w }
INITIAL {
    k = 0
    w = random_uniform(r, bump(), 10)
}
FUNCTION bump() {
    k = k + 1
    bump = k
}
";
    let mut cell = Cell::new(src, 0.025);
    cell.run(KernelKind::Init);
    assert_eq!(cell.col("k"), 1.0, "bump() ran more than once");
    let u = uniforms(1)[0];
    assert_eq!(cell.col("w"), 1.0 + (10.0 - 1.0) * u);
}

#[test]
fn a_draw_as_an_argument_is_drawn_once_and_first() {
    // nrnran123_uniform(r, nrnran123_uniform(r), 2): the argument's draw, then the call's.
    let src = "
NEURON { SUFFIX ru RANDOM r RANGE w, after }
ASSIGNED { w after }
INITIAL {
    w = random_uniform(r, random_uniform(r), 2)
    after = random_uniform(r)
}
";
    let mut cell = Cell::new(src, 0.025);
    cell.run(KernelKind::Init);
    let u = uniforms(3);
    assert_eq!(cell.col("w"), u[0] + (2.0 - u[0]) * u[1]);
    assert_eq!(cell.col("after"), u[2]);
}

#[test]
fn arguments_are_evaluated_last_first_as_in_neuron() {
    // NEURON 9.0.2 (mechanism compiled by g++ 12): k = 21 and w = 58.5960669164555 for the
    // INITIAL below: gb() ran before ga(), so a = 21, b = 100, and one draw from (1, 0, 1).
    let src = "
NEURON { SUFFIX rord RANDOM q RANGE k, w }
ASSIGNED { k w }
INITIAL { k = 0 w = random_uniform(q, ga(), gb()) }
FUNCTION ga() { k = k*10 + 1  ga = k }
FUNCTION gb() { k = k*10 + 2  gb = 100 }
";
    let mut cell = Cell::new(src, 0.025);
    cell.run(KernelKind::Init);
    assert_eq!(cell.col("k"), 21.0);
    assert_eq!(cell.col("w"), 58.5960669164555);

    // random_normal(r, mean, sd) alike: sd first, then mean, then the draw.
    let normal = src.replace(
        "random_uniform(q, ga(), gb())",
        "random_normal(q, ga(), gb())",
    );
    let mut cell = Cell::new(&normal, 0.025);
    cell.run(KernelKind::Init);
    assert_eq!(cell.col("k"), 21.0);
    let z = Random123::new([1, 0, 1], 0).apply(RandomOp::Normal, [0.0; 3]);
    assert_eq!(cell.col("w"), 21.0 + 100.0 * z);
}

#[test]
fn arguments_without_effects_give_the_same_numbers() {
    let direct = "
NEURON { SUFFIX ru RANDOM r RANGE w, m }
PARAMETER { a = 1.5 b = 4 }
ASSIGNED { w m }
INITIAL {
    w = random_uniform(r, a, b)
    m = random_normal(r, a, b)
}
";
    // The same arguments through a FUNCTION (an effect, as far as lowering can tell).
    let through = direct
        .replace("(r, a, b)", "(r, id(a), id(b))")
        .replace("INITIAL {", "FUNCTION id(x) { id = x }\nINITIAL {");
    let mut one = Cell::new(direct, 0.025);
    one.run(KernelKind::Init);
    let mut two = Cell::new(&through, 0.025);
    two.run(KernelKind::Init);
    assert_eq!([one.col("w"), one.col("m")], [two.col("w"), two.col("m")]);
}

#[test]
fn a_derivimplicit_block_that_cannot_be_written_out_runs_as_in_neuron() {
    // NEURON 9.0.2 runs this block 9 times a step (models/validation/random123_derivimplicit,
    // rdcount.mod): a Jacobian of central differences (3 runs per state), one run after each of
    // the 2 updates, and one after the loop.
    let src = "
NEURON { SUFFIX rdcount RANGE calls }
ASSIGNED { calls }
STATE { x m }
INITIAL { x = 1 m = 0.5 calls = 0 }
BREAKPOINT { SOLVE st METHOD derivimplicit }
DERIVATIVE st {
    calls = calls + 1
    x' = (0.02*(v + 65) - x)/5 + 0.1*m*m
    m' = (0.5 + 0.001*x - m*m*m)/5
}
";
    let mut cell = Cell::new(src, 0.025);
    cell.v = -65.0;
    cell.simulate(1);
    assert_eq!(cell.col("calls"), 9.0);
    cell.t += cell.dt;
    cell.run(KernelKind::State);
    assert_eq!(cell.col("calls"), 18.0);
}

#[test]
fn a_drawing_derivimplicit_block_runs_first_at_the_jacobian_columns() {
    // One state: NEURON's first runs are the central difference at x + h, x - h and x (draws 0-2,
    // the last one the residual it solves with), then one after the update and one after the loop.
    // With x = 0 and no other dependence, the update is dt·f/(1 - dt·df/dx) of the third run's
    // draw, and the final x is that; the run after the loop leaves the fifth draw in u.
    let src = "
NEURON { SUFFIX rdimp RANDOM r RANGE calls, u }
ASSIGNED { calls u }
STATE { x }
INITIAL { x = 0 calls = 0 }
BREAKPOINT { SOLVE st METHOD derivimplicit }
DERIVATIVE st {
    calls = calls + 1
    u = random_uniform(r)
    x' = 1e-12*u
}
";
    let mut cell = Cell::new(src, 0.025);
    cell.simulate(1);
    let u = uniforms(5);
    assert_eq!(cell.col("calls"), 5.0);
    assert_eq!(cell.col("u"), u[4]);
    // df/dx is the difference of the draws at x + h and x - h over 2h (h = 1e-6), as NEURON's.
    let h = 1e-6_f64;
    let x0 = 0.0_f64;
    let (hi, lo) = (
        1e-12 * u[0] - (x0 + h) / 0.025,
        1e-12 * u[1] - (x0 + h - 2.0 * h) / 0.025,
    );
    let j = (hi - lo) / (2.0 * h);
    let g = 1e-12 * u[2] - (x0 + h - 2.0 * h + h - x0) / 0.025;
    let x1 = (x0 + h - 2.0 * h + h) + (-g / j);
    assert_eq!(cell.col("x"), x1);
}

#[test]
fn a_procedure_that_counts_the_runs_makes_the_block_run_as_in_neuron() {
    // count() carries calls over from one run to the next, so the block cannot be written out
    // although its equation could: it runs as often as the same count written in the block itself.
    let through_procedure = "
NEURON { SUFFIX rdproc RANGE calls }
ASSIGNED { calls }
STATE { x }
INITIAL { x = 1 calls = 0 }
BREAKPOINT { SOLVE st METHOD derivimplicit }
DERIVATIVE st {
    count()
    x' = (0.02*(v + 65) - x)/5
}
PROCEDURE count() { calls = calls + 1 }
";
    let in_block = through_procedure.replace("    count()\n", "    calls = calls + 1\n");
    let mut a = Cell::new(through_procedure, 0.025);
    a.v = -60.0;
    a.simulate(3);
    let mut b = Cell::new(&in_block, 0.025);
    b.v = -60.0;
    b.simulate(3);
    assert_eq!(a.col("calls"), b.col("calls"));
    assert_eq!(a.col("x"), b.col("x"));
    // 3 runs for the Jacobian, one after each update, one after the loop.
    assert!(a.col("calls") >= 3.0 * 5.0, "calls = {}", a.col("calls"));
}
