//! The 22 .mod files shipped in the neuron==9.0.2 wheel (all accepted by nocmodl) pass `check` with no
//! error, and their symbol tables look as NEURON describes them.

use sinew::nmodl::check::{CheckOptions, Checked, MechKind, VarClass, Visibility, check};
use sinew::nmodl::diag;
use sinew::nmodl::parse::{ParseOptions, parse};
use sinew::nmodl::source::SourceMap;
use std::path::{Path, PathBuf};

fn neuron_mods() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(fetch).clone()
}

fn fetch() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("target/neuron-mods");
    if !dir.is_dir()
        || std::fs::read_dir(&dir)
            .map(|mut d| d.next().is_none())
            .unwrap_or(true)
    {
        let status = std::process::Command::new("bash")
            .arg(root.join("scripts/fetch-neuron-mods.sh"))
            .status()
            .expect("run scripts/fetch-neuron-mods.sh");
        assert!(status.success(), "scripts/fetch-neuron-mods.sh failed");
    }
    dir
}

fn check_path(path: &Path, units: bool) -> (SourceMap, Checked) {
    let mut sources = SourceMap::new();
    let id = sources.load(path).unwrap();
    let module = match parse(&mut sources, id, &ParseOptions::default()) {
        Ok(m) => m,
        Err(d) => panic!(
            "{} does not parse:\n{}",
            path.display(),
            diag::render(&sources, &d, false)
        ),
    };
    let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
    let checked = check(
        &sources,
        &module,
        &CheckOptions {
            units,
            default_name: Some(stem),
        },
    );
    (sources, checked)
}

#[test]
fn all_neuron_files_pass() {
    let dir = neuron_mods();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mod"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 22,
        "expected the wheel's 22 .mod files in {}",
        dir.display()
    );
    for f in &files {
        for units in [false, true] {
            let (sources, checked) = check_path(f, units);
            assert!(
                !checked.has_errors(),
                "{} (units {units}):\n{}",
                f.display(),
                diag::render(&sources, &checked.diagnostics, false)
            );
        }
    }
}

#[test]
fn hh_symbol_table() {
    let (_, c) = check_path(&neuron_mods().join("hh.mod"), false);
    let t = &c.symbols;
    assert_eq!(t.mechanism.kind, MechKind::Density);
    assert_eq!(t.mechanism.suffix.as_deref(), Some("hh"));
    let gnabar = t.get("gnabar").unwrap();
    assert_eq!(gnabar.class, VarClass::Parameter);
    assert_eq!(gnabar.visibility, Visibility::Range);
    assert_eq!(gnabar.value, Some(0.12));
    assert_eq!(gnabar.unit.as_deref(), Some("S/cm2"));
    assert_eq!(t.get("m").unwrap().class, VarClass::State);
    assert_eq!(t.get("m").unwrap().visibility, Visibility::Range);
    let ina = t.get("ina").unwrap();
    assert!(ina.ion.unwrap().write && ina.current.is_some());
    assert_eq!(t.ion("na").unwrap().valence, Some(1.0));
    assert_eq!(t.solves[0].block, "states");
    assert_eq!(t.solves[0].effective_method.as_deref(), Some("cnexp"));
    assert_eq!(t.block("states").unwrap().states, ["m", "h", "n"]);
    assert!(t.callable("rates").unwrap().table.is_some() || t.callable("rates").is_some());
}

#[test]
fn unit_constants_have_codata_values() {
    let mut sources = SourceMap::new();
    let text = "NEURON { SUFFIX u }\nUNITS {\n FARADAY = (faraday) (coulomb)\n R = (k-mole) (joule/degC)\n PI = (pi) (1)\n e = (e) (coulomb)\n}\n";
    let id = sources.add("u.mod", text);
    let module = parse(&mut sources, id, &ParseOptions::default()).unwrap();
    let c = check(&sources, &module, &CheckOptions::default());
    assert!(!c.has_errors());
    let f = c.symbols.constant_value("FARADAY").unwrap();
    assert!((f - 96485.33212331001).abs() < 1e-9);
    let r = c.symbols.constant_value("R").unwrap();
    assert!((r - 8.314462618153241).abs() < 1e-12);
    assert_eq!(c.symbols.constant_value("PI"), Some(std::f64::consts::PI));
    assert_eq!(c.symbols.constant_value("e"), Some(1.602176634e-19));
    assert_eq!(c.symbols.mechanism.name, "u");
}
