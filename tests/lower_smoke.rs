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
