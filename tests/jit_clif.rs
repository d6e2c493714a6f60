//! Snapshots of the Cranelift IR (before optimisation) of every mechanism in mechanisms/, scalar code
//! only (the f64x2 loops use FMA where the host has it, which would make the text host-dependent).
//! A change in code generation shows up here as a reviewable diff.

use sinew::jit::{JitOptions, VectorMode, compile};
use sinew::mech::compile::load_mechanism;
use std::path::Path;

#[test]
fn clif_of_shipped_mechanisms() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("mechanisms");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mod"))
        .collect();
    files.sort();
    assert!(files.len() >= 5);
    for path in files {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let loaded =
            load_mechanism(&path, &[]).unwrap_or_else(|_| panic!("{name}.mod does not lower"));
        let options = JitOptions {
            vector: VectorMode::ScalarOnly,
            emit_clif: true,
        };
        let jit = compile(&loaded.mechanism, &options).unwrap_or_else(|e| panic!("{name}: {e}"));
        // Every kernel and function appears, once.
        let headers = jit.clif.lines().filter(|l| l.starts_with("; ")).count();
        assert_eq!(headers, jit.kernel_count() + jit.function_count(), "{name}");
        insta::assert_snapshot!(format!("jit_clif_{name}"), jit.clif);
    }
}
