//! KINETIC schemes over array STATEs indexed by FROM loop variables (calcium diffusion between
//! shells with buffering, as in NEURON book Ex. 9.8 style models), indexed COMPARTMENTs, fixed
//! (non-STATE) species in reactions, implicit loop variables and state_discontinuity.
mod lower_support;
use lower_support::Cell;

/// Four shells, radial diffusion between neighbours, a buffer in each shell, an influx into the
/// outer shell; volumes per shell from an indexed COMPARTMENT.
const LOOPED: &str = "
NEURON { SUFFIX chain RANGE influx }
DEFINE N 4
PARAMETER { D = 0.5 (/ms) influx = 0.2 kf = 2 kb = 0.3 }
STATE { ca[N] buf[N] cab[N] }
ASSIGNED { vol[N] }
INITIAL {
    FROM i = 0 TO N-1 {
        vol[i] = 1 + i
        ca[i] = 0.1 * i
        buf[i] = 1
        cab[i] = 0
    }
}
BREAKPOINT { SOLVE kin METHOD sparse }
KINETIC kin {
    COMPARTMENT i, vol[i] {ca buf cab}
    ~ ca[0] << (influx)
    FROM i = 0 TO N-2 {
        ~ ca[i] <-> ca[i+1] (D, D)
    }
    FROM i = 0 TO N-1 {
        ~ ca[i] + buf[i] <-> cab[i] (kf, kb)
    }
}
";

/// The same scheme written out by hand with scalar STATEs.
const BY_HAND: &str = "
NEURON { SUFFIX chain RANGE influx }
PARAMETER { D = 0.5 (/ms) influx = 0.2 kf = 2 kb = 0.3 }
STATE { ca0 ca1 ca2 ca3 buf0 buf1 buf2 buf3 cab0 cab1 cab2 cab3 }
INITIAL {
    ca0 = 0 ca1 = 0.1 ca2 = 0.2 ca3 = 0.30000000000000004
    buf0 = 1 buf1 = 1 buf2 = 1 buf3 = 1
    cab0 = 0 cab1 = 0 cab2 = 0 cab3 = 0
}
BREAKPOINT { SOLVE kin METHOD sparse }
KINETIC kin {
    COMPARTMENT 1 {ca0 buf0 cab0}
    COMPARTMENT 2 {ca1 buf1 cab1}
    COMPARTMENT 3 {ca2 buf2 cab2}
    COMPARTMENT 4 {ca3 buf3 cab3}
    ~ ca0 << (influx)
    ~ ca0 <-> ca1 (D, D)
    ~ ca1 <-> ca2 (D, D)
    ~ ca2 <-> ca3 (D, D)
    ~ ca0 + buf0 <-> cab0 (kf, kb)
    ~ ca1 + buf1 <-> cab1 (kf, kb)
    ~ ca2 + buf2 <-> cab2 (kf, kb)
    ~ ca3 + buf3 <-> cab3 (kf, kb)
}
";

#[test]
fn looped_diffusion_chain_equals_the_hand_written_scheme() {
    let (dt, steps) = (0.025, 200);
    let mut looped = Cell::new(LOOPED, dt);
    looped.simulate(steps);
    let mut hand = Cell::new(BY_HAND, dt);
    hand.simulate(steps);
    for k in 0..4 {
        for (arr, scalar) in [("ca", "ca"), ("buf", "buf"), ("cab", "cab")] {
            let element = if k == 0 {
                arr.to_string()
            } else {
                format!("{arr}[{k}]")
            };
            let a = looped.col(&element);
            let b = hand.col(&format!("{scalar}{k}"));
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "{element}: looped {a}, by hand {b}"
            );
        }
    }
    // Something happened: calcium moved inwards and was buffered.
    assert!(looped.col("cab[3]") > 0.0 && looped.col("ca") > 0.0);
}

#[test]
fn looped_diffusion_chain_conserves_mass_plus_influx() {
    // Σ vol_k (ca_k + cab_k) grows by influx·dt per backward-Euler step; Σ vol_k (buf_k + cab_k)
    // stays constant.
    let (dt, steps) = (0.025, 200);
    let mut cell = Cell::new(LOOPED, dt);
    cell.simulate(steps);
    let name = |arr: &str, k: usize| {
        if k == 0 {
            arr.to_string()
        } else {
            format!("{arr}[{k}]")
        }
    };
    let mut calcium = 0.0;
    let mut buffer = 0.0;
    for k in 0..4 {
        let vol = 1.0 + k as f64;
        calcium += vol * (cell.col(&name("ca", k)) + cell.col(&name("cab", k)));
        buffer += vol * (cell.col(&name("buf", k)) + cell.col(&name("cab", k)));
    }
    let initial_calcium = 2.0 * 0.1 + 3.0 * 0.2 + 4.0 * 0.30000000000000004;
    let expect = initial_calcium + 0.2 * dt * steps as f64;
    assert!(
        (calcium - expect).abs() < 1e-9,
        "calcium {calcium}, expected {expect}"
    );
    assert!((buffer - 10.0).abs() < 1e-9, "buffer {buffer}");
}

#[test]
fn a_parameter_in_a_reaction_is_a_fixed_concentration() {
    // `~ cfix <-> x (k, k)` with cfix a PARAMETER: x relaxes to cfix, cfix does not change.
    let src = "
NEURON { SUFFIX res }
PARAMETER { cfix = 0.7 k = 0.4 }
STATE { x }
INITIAL { x = 0 }
BREAKPOINT { SOLVE kin METHOD sparse }
KINETIC kin {
    COMPARTMENT 1 {cfix x}
    ~ cfix <-> x (k, k)
}
";
    let (dt, steps) = (0.1, 50);
    let mut cell = Cell::new(src, dt);
    cell.simulate(steps);
    // Backward Euler on x' = k (cfix - x).
    let mut x = 0.0f64;
    for _ in 0..steps {
        x = (x + dt * 0.4 * 0.7) / (1.0 + dt * 0.4);
    }
    assert!(
        (cell.col("x") - x).abs() < 1e-12,
        "x = {}, expected {x}",
        cell.col("x")
    );
    assert_eq!(
        cell.globals[cell.mech.global("cfix").unwrap() as usize],
        0.7
    );
}

#[test]
fn undeclared_loop_variable_and_state_discontinuity() {
    let src = "
NEURON { SUFFIX sd RANGE total }
STATE { s[3] }
ASSIGNED { total }
INITIAL {
    FROM j = 0 TO 2 { s[j] = j + 1 }
    total = 0
    FROM j = 0 TO 2 { total = total + s[j] }
}
BREAKPOINT { SOLVE st }
PROCEDURE st() {
    state_discontinuity(s[1], s[1] * 10)
}
";
    let mut cell = Cell::new(src, 0.1);
    cell.simulate(2);
    assert_eq!(cell.col("total"), 6.0);
    assert_eq!(cell.col("s"), 1.0);
    assert_eq!(cell.col("s[1]"), 200.0);
    assert_eq!(cell.col("s[2]"), 3.0);
}

#[test]
fn derivimplicit_over_an_array_unrolls_the_loop() {
    // x[i]' = -(i+1) x[i]: backward Euler per element.
    let src = "
NEURON { SUFFIX dec }
STATE { x[3] }
INITIAL { FROM i = 0 TO 2 { x[i] = 1 } }
BREAKPOINT { SOLVE d METHOD derivimplicit }
DERIVATIVE d { FROM i = 0 TO 2 { x'[i] = -(i + 1) * x[i] } }
";
    let (dt, steps) = (0.1, 5);
    let mut cell = Cell::new(src, dt);
    cell.simulate(steps);
    for k in 0..3 {
        let expect = (1.0f64 / (1.0 + dt * (k + 1) as f64)).powi(steps as i32);
        let name = if k == 0 {
            "x".to_string()
        } else {
            format!("x[{k}]")
        };
        let got = cell.col(&name);
        assert!(
            (got - expect).abs() < 1e-12,
            "{name} = {got}, expected {expect}"
        );
    }
}

/// NEURON 9.0.2 on `LOOPED` (one segment, dt = 0.025 ms, finitialize(-65) then 200 fadvance;
/// ca, buf, cab per shell read through `_ref_ca[k]` etc.).
const NEURON_LOOPED: [[f64; 3]; 4] = [
    [0.24391833390361833, 0.4695623343516368, 0.5304376656483629],
    [0.06628671669804549, 0.8246245882754369, 0.175375411724564],
    [0.04468751706674554, 0.8261589472176878, 0.17384105278231274],
    [
        0.057591023819932384,
        0.7859075153060265,
        0.21409248469397402,
    ],
];

#[test]
fn looped_diffusion_chain_matches_neuron() {
    // Both solve the backward-Euler system to convergence; the elimination orders differ, so the
    // last bits do (measured: ≤ 5e-14 relative).
    let mut cell = Cell::new(LOOPED, 0.025);
    cell.simulate(200);
    let mut worst: f64 = 0.0;
    for (k, expect) in NEURON_LOOPED.iter().enumerate() {
        for (arr, want) in ["ca", "buf", "cab"].iter().zip(expect) {
            let name = if k == 0 {
                arr.to_string()
            } else {
                format!("{arr}[{k}]")
            };
            let got = cell.col(&name);
            worst = worst.max((got - want).abs() / want.abs());
        }
    }
    assert!(worst < 1e-12, "largest relative difference {worst:e}");
}
