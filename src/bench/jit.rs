//! The Cranelift back end: how long compiling takes, how fast the kernels are against Rust written by
//! hand, and what the f64x2 loops gain over the scalar ones.

use super::hh_rust::Hh;
use super::kernel_data::{clear_accumulators, instances, load_mechanism, run, set_global};
use super::timing::{interleave, time};
use super::{Options, Row, Target, median, seconds};
use crate::jit::harness::Instances;
use crate::jit::{JitMechanism, JitOptions, compile};
use crate::mech::ir::{KernelKind, Mechanism};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The .mod files of a folder, sorted.
pub fn mod_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|entries| entries.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|p| p.extension().is_some_and(|e| e == "mod"));
    files.sort();
    files
}

fn jit(mech: &Mechanism, options: &JitOptions) -> Result<JitMechanism, String> {
    compile(mech, options).map_err(|e| format!("{}: {e}", mech.name))
}

/// Compile time of every mechanism in mechanisms/ (and models/mechanisms/, the paper's), and of all of
/// mechanisms/ together against `nrnivmodl` building the same folder for NEURON.
pub fn run_compile(opts: &Options) -> Result<Vec<Row>, String> {
    let reps = opts.reps(5, 1);
    let mut rows = Vec::new();
    let mut all_builtin = 0.0;
    let mut builtin_count = 0;
    for (folder, label) in [
        ("mechanisms", "mechanisms/"),
        ("models/mechanisms", "models/mechanisms/ (paper)"),
    ] {
        let files = mod_files(&opts.path(folder));
        let mut per_mech: Vec<(String, f64, f64)> = Vec::new();
        let mut failed = Vec::new();
        for f in &files {
            let name = f
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .to_string();
            let (mech, lower_s) = time(|| load_mechanism(f));
            let mech = match mech {
                Ok(m) => m,
                Err(e) => {
                    failed.push(format!("{name}: {}", e.lines().next().unwrap_or("")));
                    continue;
                }
            };
            let mut samples = Vec::new();
            let mut ok = true;
            for _ in 0..reps {
                let (r, s) = time(|| jit(&mech, &JitOptions::default()));
                if let Err(e) = r {
                    failed.push(e);
                    ok = false;
                    break;
                }
                samples.push(s);
            }
            if ok {
                let m = median(&samples);
                opts.note(format!(
                    "{name}: parse+lower {}, compile {}",
                    seconds(lower_s),
                    seconds(m)
                ));
                per_mech.push((name, lower_s, m));
            }
        }
        if per_mech.is_empty() {
            return Err(format!(
                "nothing in {folder} compiled: {}",
                failed.join("; ")
            ));
        }
        let compile: Vec<f64> = per_mech.iter().map(|p| p.2).collect();
        let slowest = per_mech.iter().max_by(|a, b| a.2.total_cmp(&b.2)).unwrap();
        let total: f64 = per_mech.iter().map(|p| p.1 + p.2).sum();
        if folder == "mechanisms" {
            all_builtin = total;
            builtin_count = per_mech.len();
        }
        let mut note = format!("median of {reps} per mechanism");
        if !failed.is_empty() {
            note.push_str(&format!("; FAILED: {}", failed.join("; ")));
        }
        rows.push(
            Row::new(
                "jit-compile",
                format!("{label}: compile per mechanism ({} files)", per_mech.len()),
            )
            .sinew(format!(
                "median {}, slowest {} ({})",
                seconds(median(&compile)),
                seconds(slowest.2),
                slowest.0
            ))
            .note(note),
        );
        rows.push(
            Row::new(
                "jit-compile",
                format!("{label}: parse + lower + compile, all files"),
            )
            .sinew(seconds(total))
            .note("sum over the files, each compiled into its own JIT module"),
        );
    }
    if !opts.quick {
        match time_nrnivmodl(opts) {
            Ok(s) => rows.push(
                Row::new(
                    "jit-compile",
                    format!("mechanisms/ ({builtin_count} files) ready to run"),
                )
                .sinew(seconds(all_builtin))
                .peer(format!("nrnivmodl {}", seconds(s)))
                .ratio(s / all_builtin, "nrnivmodl/sinew")
                .note("nrnivmodl: nocmodl + C++ compiler + link, once"),
            ),
            Err(e) => opts.note(format!("nrnivmodl not timed: {e}")),
        }
    }
    Ok(rows)
}

/// Seconds of `nrnivmodl` on a fresh copy of mechanisms/.
fn time_nrnivmodl(opts: &Options) -> Result<f64, String> {
    let nrnivmodl = opts.python.with_file_name("nrnivmodl");
    if !nrnivmodl.exists() {
        return Err(format!("no {}", nrnivmodl.display()));
    }
    let dir = std::env::temp_dir().join(format!("sinew-bench-nrnivmodl-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for f in mod_files(&opts.path("mechanisms")) {
        let to = dir.join(f.file_name().unwrap_or_default());
        std::fs::copy(&f, &to).map_err(|e| format!("copying {}: {e}", f.display()))?;
    }
    let (out, s) = time(|| Command::new(&nrnivmodl).current_dir(&dir).output());
    let out = out.map_err(|e| format!("cannot run {}: {e}", nrnivmodl.display()))?;
    let _ = std::fs::remove_dir_all(&dir);
    if !out.status.success() {
        return Err(format!(
            "nrnivmodl failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(s)
}

/// How many instances and rounds each sample runs.
fn hh_sizes(opts: &Options) -> (usize, usize) {
    if opts.quick { (256, 20) } else { (1000, 400) }
}

/// The ion slots of na and k in hh's IR.
fn hh_slots(mech: &Mechanism) -> Result<(usize, usize), String> {
    let slot = |ion: &str| {
        mech.ions
            .iter()
            .position(|u| u.ion == ion)
            .ok_or_else(|| format!("hh has no USEION {ion}"))
    };
    Ok((slot("na")?, slot("k")?))
}

/// Seconds per instance of one current + state round, the JIT kernels on `inst`.
fn time_kernels(exe: &JitMechanism, inst: &mut Instances, rounds: usize) -> f64 {
    let (_, s) = time(|| {
        for _ in 0..rounds {
            clear_accumulators(inst);
            run(inst, exe, KernelKind::Current);
            run(inst, exe, KernelKind::State);
        }
    });
    s / (rounds * inst.count) as f64
}

/// hh's current + state kernels against [`Hh`], with and without the rate table.
pub fn run_hh(opts: &Options) -> Result<Vec<Row>, String> {
    let mech = load_mechanism(&opts.path("mechanisms/hh.mod"))?;
    let exe = jit(&mech, &JitOptions::default())?;
    let (na, k) = hh_slots(&mech)?;
    let (count, rounds) = hh_sizes(opts);
    let reps = opts.reps(9, 3);
    let mut rows = Vec::new();
    for use_table in [true, false] {
        let mut inst = instances(&mech, count);
        if !set_global(
            &mut inst,
            &mech,
            "usetable_hh",
            if use_table { 1.0 } else { 0.0 },
        ) {
            return Err("hh has no global usetable_hh".into());
        }
        run(&mut inst, &exe, KernelKind::Init);
        let inst = RefCell::new(inst);
        let mut plain = Hh::new(count, use_table, inst.borrow().celsius, na, k);
        let mut rust_nodes = instances(&mech, count);
        plain.init(&rust_nodes);
        let paired = interleave(
            reps,
            1,
            || Ok(time_kernels(&exe, &mut inst.borrow_mut(), rounds)),
            || {
                let (_, s) = time(|| {
                    for _ in 0..rounds {
                        clear_accumulators(&mut rust_nodes);
                        plain.current(&mut rust_nodes);
                        plain.state(&rust_nodes);
                    }
                });
                Ok(s / (rounds * count) as f64)
            },
        )?;
        let (j, r) = (paired.median_a(), paired.median_b());
        rows.push(
            Row::new(
                "jit-hh",
                format!(
                    "hh current+state per instance, usetable_hh = {}",
                    u8::from(use_table)
                ),
            )
            .sinew(format!("JIT {}", seconds(j)))
            .peer(format!("Rust {}", seconds(r)))
            .ratio(j / r, "JIT/Rust")
            .target(Target::AtMost(1.2))
            .note(format!(
                "{count} instances × {rounds} rounds, median of {reps} ({}); JIT f64x2 kernels: {:?}",
                paired.spread(true),
                exe.vectorised
            )),
        );
    }
    Ok(rows)
}

/// f64x2 against scalar code: hh as shipped, and a variant whose kernels qualify for the vector loop
/// (models/bench/mechanisms/hh_range.mod: the rates as RANGE variables and no TABLE, because shared
/// GLOBAL writes and table look-ups keep hh's state kernel scalar).
pub fn run_simd(opts: &Options) -> Result<Vec<Row>, String> {
    let (count, rounds) = hh_sizes(opts);
    let reps = opts.reps(9, 3);
    let mut rows = Vec::new();
    for (file, usetable, label) in [
        ("mechanisms/hh.mod", Some(1.0), "hh (usetable_hh = 1)"),
        ("mechanisms/hh.mod", Some(0.0), "hh (usetable_hh = 0)"),
        (
            "models/bench/mechanisms/hh_range.mod",
            None,
            "hh_range (RANGE rates, no TABLE)",
        ),
    ] {
        let mech = load_mechanism(&opts.path(file))?;
        let vector = jit(&mech, &JitOptions::default())?;
        let scalar = jit(&mech, &JitOptions::scalar())?;
        let setup = |exe: &JitMechanism| {
            let mut inst = instances(&mech, count);
            if let Some(u) = usetable {
                set_global(&mut inst, &mech, &format!("usetable_{}", mech.name), u);
            }
            run(&mut inst, exe, KernelKind::Init);
            RefCell::new(inst)
        };
        let (vi, si) = (setup(&vector), setup(&scalar));
        let paired = interleave(
            reps,
            1,
            || Ok(time_kernels(&vector, &mut vi.borrow_mut(), rounds)),
            || Ok(time_kernels(&scalar, &mut si.borrow_mut(), rounds)),
        )?;
        let (v, s) = (paired.median_a(), paired.median_b());
        rows.push(
            Row::new("jit-simd", format!("{label}: current+state per instance"))
                .sinew(format!("f64x2 {}", seconds(v)))
                .peer(format!("scalar {}", seconds(s)))
                .ratio(s / v, "scalar/f64x2")
                .target(Target::AtLeast(1.3))
                .note(format!(
                    "f64x2 kernels: {:?}; {count} instances × {rounds} rounds, median of {reps} ({})",
                    vector.vectorised,
                    paired.spread(false)
                )),
        );
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-written Rust must do the JIT's work, or the comparison means nothing: after the same
    /// rounds both give the same gates, currents and node rows (to rounding: the operations are the
    /// same, their order in the finite difference need not be).
    #[test]
    fn hand_written_hh_computes_what_the_jit_computes() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let mech = load_mechanism(&root.join("mechanisms/hh.mod")).unwrap();
        let exe = jit(&mech, &JitOptions::default()).unwrap();
        let (na, k) = hh_slots(&mech).unwrap();
        for use_table in [true, false] {
            let count = 37;
            let mut jit_side = instances(&mech, count);
            set_global(
                &mut jit_side,
                &mech,
                "usetable_hh",
                if use_table { 1.0 } else { 0.0 },
            );
            let mut rust_side = instances(&mech, count);
            let mut plain = Hh::new(count, use_table, rust_side.celsius, na, k);
            run(&mut jit_side, &exe, KernelKind::Init);
            plain.init(&rust_side);
            for _ in 0..3 {
                clear_accumulators(&mut jit_side);
                run(&mut jit_side, &exe, KernelKind::Current);
                run(&mut jit_side, &exe, KernelKind::State);
                clear_accumulators(&mut rust_side);
                plain.current(&mut rust_side);
                plain.state(&rust_side);
            }
            let col = |name: &str| &jit_side.columns[mech.column(name).unwrap() as usize];
            let close = |a: &[f64], b: &[f64], what: &str| {
                for (i, (x, y)) in a.iter().zip(b).enumerate() {
                    assert!(
                        (x - y).abs() <= 1e-9 * (1.0 + x.abs()),
                        "{what}[{i}]: JIT {x}, Rust {y} (table {use_table})"
                    );
                }
            };
            close(col("m"), &plain.m, "m");
            close(col("h"), &plain.h, "h");
            close(col("n"), &plain.n, "n");
            close(col("ina"), &plain.ina, "ina");
            close(&jit_side.node_rhs, &rust_side.node_rhs, "rhs");
            close(&jit_side.node_d, &rust_side.node_d, "d");
        }
    }
}
