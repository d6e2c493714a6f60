//! Every mechanism file the project ships lowers without errors; the IR printer runs on each.
use sinew::mech::compile::load_mechanism;
use sinew::nmodl::diag::render;
use std::path::Path;

fn mod_files(dir: &str) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(dir))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mod"))
        .collect();
    v.sort();
    v
}

#[test]
fn all_project_mechanisms_lower() {
    let mut failures = vec![];
    for dir in ["mechanisms", "models/mechanisms"] {
        for path in mod_files(dir) {
            match load_mechanism(&path, &[]) {
                Ok(l) => {
                    let text = sinew::mech::print::print_mechanism(&l.mechanism);
                    assert!(
                        text.contains("kernel Init"),
                        "{}: no Init kernel",
                        path.display()
                    );
                }
                Err(f) => failures.push(render(&f.sources, &f.diagnostics, false)),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The IR of every mechanism in mechanisms/ is pinned by a snapshot.
#[test]
fn ir_snapshots_of_std_mechanisms() {
    for path in mod_files("mechanisms") {
        let loaded = load_mechanism(&path, &[])
            .unwrap_or_else(|f| panic!("{}", render(&f.sources, &f.diagnostics, false)));
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        insta::assert_snapshot!(
            format!("lower_{name}"),
            sinew::mech::print::print_mechanism(&loaded.mechanism)
        );
    }
}
