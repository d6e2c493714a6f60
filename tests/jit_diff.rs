//! Differential test of the Cranelift back end against the reference interpreter: every mechanism the
//! repository ships (mechanisms/, models/mechanisms/, tests/data/mod/) is lowered, compiled twice
//! (scalar only, and with the f64x2 path where it applies) and run kernel by kernel on random instance
//! data next to the interpreter. Scalar code must agree bit for bit; the f64x2 path within 1e-12
//! relative (its exp is not libm's).

use sinew::jit::harness::{Instances, Recorder, Rng, agree};
use sinew::jit::{JitMechanism, JitOptions, VectorMode, compile};
use sinew::mech::compile::load_mechanism;
use sinew::mech::interp::Interpreted;
use sinew::mech::ir::{KernelKind, Mechanism};
use std::path::{Path, PathBuf};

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

/// Runs every kernel of `m` in order on the same random data through both back ends; returns the
/// number of values compared.
fn compare(m: &Mechanism, jit: &JitMechanism, rel: f64, seed: u64, label: &str) -> usize {
    let vectorised = &jit.vectorised;
    let interp = Interpreted::new(m.clone());
    let mut rng = Rng::new(seed);
    // Odd counts leave the f64x2 loop a scalar tail; even seeds switch TABLEs off (usetable_* = 0),
    // so both the table look-up and the formulas are compared.
    let count = if seed % 2 == 1 { 7 } else { 8 };
    let mut a = Instances::random(m, count, &mut rng);
    if seed.is_multiple_of(2) {
        for (g, x) in m.globals.iter().zip(a.globals.iter_mut()) {
            if g.name.starts_with("usetable_") {
                *x = 0.0;
            }
        }
    }
    let mut b = a.clone();
    let mut compared = 0;
    for (kind, _) in &m.kernels {
        let instance = if matches!(kind, KernelKind::NetReceive | KernelKind::NetReceiveInit) {
            3
        } else {
            0
        };
        let (mut ra, mut rb) = (Recorder::default(), Recorder::default());
        a.run(&interp, *kind, instance, &mut ra);
        b.run(jit, *kind, instance, &mut rb);
        if vectorised.contains(kind) {
            // Two lanes' failure reports interleave differently (documented in jit::vector).
            ra.calls.sort_by_key(|c| c.instance);
            rb.calls.sort_by_key(|c| c.instance);
        }
        let (va, vb) = (a.values(m), b.values(m));
        for ((name, x), (_, y)) in va.iter().zip(&vb) {
            assert!(
                agree(*x, *y, rel),
                "{label}: after kernel {kind:?}, {name}: interpreter {x:e}, JIT {y:e} (seed {seed})"
            );
        }
        compared += va.len();
        assert_eq!(
            ra.calls.len(),
            rb.calls.len(),
            "{label}: kernel {kind:?} made different runtime calls: {:?} vs {:?}",
            ra.calls,
            rb.calls
        );
        for (ca, cb) in ra.calls.iter().zip(&rb.calls) {
            assert!(
                ca.what == cb.what
                    && ca.instance == cb.instance
                    && ca.args.len() == cb.args.len()
                    && ca
                        .args
                        .iter()
                        .zip(&cb.args)
                        .all(|(x, y)| agree(*x, *y, rel)),
                "{label}: kernel {kind:?}: runtime call {ca:?} vs {cb:?}"
            );
        }
    }
    compared
}

fn check_dir(dir: &str, must_load: bool) -> usize {
    let mut compiled = 0;
    for path in mod_files(dir) {
        let loaded = match load_mechanism(&path, &[]) {
            Ok(l) => l,
            Err(f) => {
                let msgs: Vec<String> = f.diagnostics.iter().map(|d| format!("{d:?}")).collect();
                assert!(!must_load, "{} does not lower: {msgs:?}", path.display());
                eprintln!("skipping {} (does not lower)", path.display());
                continue;
            }
        };
        let m = &loaded.mechanism;
        let label = path.file_name().unwrap().to_string_lossy().into_owned();
        let scalar = compile(m, &JitOptions::scalar()).unwrap_or_else(|e| panic!("{label}: {e}"));
        let auto = compile(
            m,
            &JitOptions {
                vector: VectorMode::Auto,
                emit_clif: false,
            },
        )
        .unwrap_or_else(|e| panic!("{label}: {e}"));
        for seed in 1..=4 {
            assert!(
                compare(m, &scalar, 0.0, seed, &format!("{label} scalar")) > 0
                    || m.kernels.is_empty()
            );
            // Without exp in a vectorised kernel the f64x2 path is exact too; with it, 1e-12.
            compare(m, &auto, 1e-12, seed, &format!("{label} f64x2"));
        }
        eprintln!(
            "{label}: {} kernels, f64x2 for {:?}",
            m.kernels.len(),
            auto.vectorised
        );
        compiled += 1;
    }
    compiled
}

#[test]
fn shipped_mechanisms_agree_with_the_interpreter() {
    assert!(check_dir("mechanisms", true) >= 5);
}

#[test]
fn paper_mechanisms_agree_with_the_interpreter() {
    assert!(check_dir("models/mechanisms", true) >= 10);
}

#[test]
fn test_mechanisms_agree_with_the_interpreter() {
    assert!(check_dir("tests/data/mod", false) >= 1);
}

/// The f64x2 path is taken where it should be: Hodgkin-Huxley-style `state` kernels qualify (pb_naf:
/// rates and cnexp updates; hh: the same with its GLOBAL rates kept per lane and the TABLE look-up
/// gathered), and so do their `current` kernels (the accumulations into node rhs/d and the ion
/// currents, which instances share, run lane by lane); `JitOptions::scalar()` turns it off.
#[test]
fn state_and_current_kernels_are_vectorised() {
    for file in ["models/mechanisms/pb_naf.mod", "mechanisms/hh.mod"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
        let loaded = load_mechanism(&path, &[]).unwrap_or_else(|_| panic!("{file} does not lower"));
        let m = &loaded.mechanism;
        let jit = compile(m, &JitOptions::default()).unwrap();
        for kind in [KernelKind::State, KernelKind::Current] {
            let kernel = m.kernel(kind).unwrap();
            let why = sinew::jit::vector::eligible(m, kind, kernel);
            assert!(
                jit.vectorised.contains(&kind),
                "{file}: {kind:?} kernel: {why:?}"
            );
        }
        let scalar = compile(m, &JitOptions::scalar()).unwrap();
        assert!(scalar.vectorised.is_empty());
    }
}

/// Array reads sharing an index (a table look-up at `k` and `k + 1`) are range-checked once per
/// pair on the f64x2 path; a pair with a lane out of range (or NaN) must still read 0.0 for that lane
/// and report it for its instance, as the interpreter does, whichever lane and read fails.
#[test]
fn shared_index_table_reads_report_every_out_of_range_lane() {
    let text = "NEURON { SUFFIX tabrun RANGE k, y, z GLOBAL tab }
PARAMETER { k = 0 }
ASSIGNED { tab[4] y z }
BREAKPOINT {
  y = tab[k] + 0.5 * (tab[k + 1] - tab[k])
  z = 2 * tab[k + 1] - tab[k]
}
";
    let loaded = sinew::mech::compile::compile_str("tabrun.mod", text)
        .unwrap_or_else(|f| panic!("tabrun.mod does not lower: {:?}", f.diagnostics));
    let m = &loaded.mechanism;
    let jit = compile(m, &JitOptions::default()).unwrap();
    assert!(jit.vectorised.contains(&KernelKind::State), "{jit:?}");
    let interp = Interpreted::new(m.clone());
    // Pairs (0,1) in range, (2,3) lane 1 fails at k + 1, (4,5) lane 0 fails at k, (6,7) NaN and a
    // fraction, (8,9) both fail, 10 the scalar tail.
    let ks = [
        0.0,
        2.0,
        1.5,
        3.0,
        -1.0,
        2.9,
        f64::NAN,
        0.25,
        7.0,
        -3.5,
        3.0,
    ];
    let mut a = Instances::new(m, ks.len());
    let k_col = m.columns.iter().position(|c| c.name == "k").unwrap();
    a.columns[k_col].copy_from_slice(&ks);
    a.globals[..4].copy_from_slice(&[1.0, 10.0, 100.0, 1000.0]);
    let mut b = a.clone();
    let (mut ra, mut rb) = (Recorder::default(), Recorder::default());
    a.run(&interp, KernelKind::State, 0, &mut ra);
    b.run(&jit, KernelKind::State, 0, &mut rb);
    for ((name, x), (_, y)) in a.values(m).iter().zip(&b.values(m)) {
        assert!(agree(*x, *y, 0.0), "{name}: interpreter {x:e}, JIT {y:e}");
    }
    // Lanes of a pair report in lane order (documented in jit::vector): compare per instance.
    ra.calls.sort_by_key(|c| c.instance);
    rb.calls.sort_by_key(|c| c.instance);
    let failed: Vec<u64> = ra.calls.iter().map(|c| c.instance).collect();
    assert!(
        [3, 4, 6, 8, 9, 10].iter().all(|i| failed.contains(i)),
        "interpreter reports {failed:?}"
    );
    assert_eq!(
        ra.calls.len(),
        rb.calls.len(),
        "{:?} vs {:?}",
        ra.calls,
        rb.calls
    );
    for (ca, cb) in ra.calls.iter().zip(&rb.calls) {
        assert!(
            ca.what == cb.what
                && ca.instance == cb.instance
                && ca
                    .args
                    .iter()
                    .zip(&cb.args)
                    .all(|(x, y)| agree(*x, *y, 0.0)),
            "{ca:?} vs {cb:?}"
        );
    }
}
