//! scripts/neuron-export.py against NEURON 9.0.2: a model built in NEURON (a synthetic SWC
//! morphology through NEURON's Import3d, and a hoc model with values per segment) is exported to a
//! model.toml, an IClamp and recordings are appended, and sinew's voltages must agree to 1e-6 mV with
//! the same protocol run in NEURON on the model as NEURON built it (tests/neuron/export_check.py).
//! The exporter's errors for expected problems are one line, without a Python traceback.
//!
//! Needs the Python venv with NEURON (`scripts/setup-python.sh` makes `.venv/`); without it the test
//! fails and says so, because a differential test that silently skips proves nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Largest allowed |difference| of a membrane potential (mV).
const TOLERANCE_MV: f64 = 1e-6;
/// Largest allowed |difference| of a spike time (ms).
const TOLERANCE_MS: f64 = 1e-6;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn python() -> PathBuf {
    let python = repo().join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} is missing: run scripts/setup-python.sh to create the venv with NEURON 9.0.2 \
         (this test compares the exported model against NEURON and cannot run without it)",
        python.display()
    );
    python
}

fn run(command: &mut Command) -> Output {
    command
        .env("NEURON_MODULE_OPTIONS", "-nogui")
        .output()
        .unwrap_or_else(|e| panic!("could not start {command:?}: {e}"))
}

fn text(output: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// Runs the exporter with `args` and `--out out`; its stdout on success.
fn export(args: &[&str], out: &Path) -> String {
    let output = run(Command::new(python())
        .arg(repo().join("scripts/neuron-export.py"))
        .args(args)
        .arg("--out")
        .arg(out));
    assert!(
        output.status.success(),
        "neuron-export.py {args:?} failed:\n{}",
        text(&output)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// A CSV of numbers: the header and the rows.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let content = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = content.lines();
    let header = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|c| {
                    c.parse::<f64>().unwrap_or_else(|e| {
                        panic!("{}: `{c}` is not a number ({e})", path.display())
                    })
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// The protocol: IClamps (`at` as sinew names the place, `at` as NEURON does, del, dur, amp) and
/// recorded voltages (column name, sinew's place, NEURON's place).
struct Protocol<'a> {
    clamps: &'a [(&'a str, &'a str, f64, f64, f64)],
    records: &'a [(&'a str, &'a str, &'a str)],
}

/// Spike times by source from a `source,t` CSV (sinew's spikes.csv); a missing file has none.
fn read_spikes(path: &Path) -> std::collections::BTreeMap<String, Vec<f64>> {
    let mut spikes = std::collections::BTreeMap::<String, Vec<f64>>::new();
    let Ok(content) = std::fs::read_to_string(path) else {
        return spikes;
    };
    for line in content.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let (source, t) = line
            .rsplit_once(',')
            .unwrap_or_else(|| panic!("{}: `{line}` is not `source,t`", path.display()));
        let t: f64 = t
            .parse()
            .unwrap_or_else(|e| panic!("{}: `{t}` is not a number ({e})", path.display()));
        spikes.entry(source.to_string()).or_default().push(t);
    }
    for times in spikes.values_mut() {
        times.sort_by(f64::total_cmp);
    }
    spikes
}

/// Exports the model built by `build` (exporter arguments, which export_check.py takes too), runs
/// the protocol in sinew and in NEURON and returns the largest |Δv| (mV) and the exported text.
/// The spike times of the exported [[spikes]] records (NetCons without a target) must agree too.
fn compare(build: &[&str], protocol: &Protocol) -> (f64, String) {
    let (max, exported, _) = compare_with_spikes(build, protocol);
    (max, exported)
}

/// As `compare`, also returning the number of spikes compared.
fn compare_with_spikes(build: &[&str], protocol: &Protocol) -> (f64, String, usize) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let model = dir.path().join("model.toml");
    let report = export(build, &model);
    println!("{report}");
    let exported = std::fs::read_to_string(&model).expect("the exported model.toml");

    let mut full = exported.clone();
    let mut check: Vec<String> = build.iter().map(|s| s.to_string()).collect();
    for (i, (at, neuron_at, del, dur, amp)) in protocol.clamps.iter().enumerate() {
        full.push_str(&format!(
            "\n[[point]]\nname = \"stim{i}\"\nmechanism = \"IClamp\"\nat = \"{at}\"\n\
             params = {{ del = {del:?}, dur = {dur:?}, amp = {amp:?} }}\n"
        ));
        check.extend([
            "--iclamp".to_string(),
            neuron_at.to_string(),
            format!("{del:?}"),
            format!("{dur:?}"),
            format!("{amp:?}"),
        ]);
    }
    for (name, at, neuron_at) in protocol.records {
        full.push_str(&format!(
            "\n[[record]]\nname = \"{name}\"\nvar = \"{at}.v\"\n"
        ));
        check.extend(["--record".to_string(), format!("{name}={neuron_at}")]);
    }
    let with_protocol = dir.path().join("protocol.toml");
    std::fs::write(&with_protocol, &full).expect("write the model with its protocol");

    let sinew_out = dir.path().join("out");
    let output = run(Command::new(env!("CARGO_BIN_EXE_sinew"))
        .arg("run")
        .arg(&with_protocol)
        .arg("--out")
        .arg(&sinew_out)
        .arg("-q"));
    assert!(
        output.status.success(),
        "sinew failed on the exported model:\n{}\n--- model:\n{full}",
        text(&output)
    );

    let neuron_csv = dir.path().join("neuron.csv");
    let neuron_spikes = dir.path().join("neuron_spikes.csv");
    let output = run(Command::new(python())
        .arg(repo().join("tests/neuron/export_check.py"))
        .args(&check)
        .arg("--out")
        .arg(&neuron_csv)
        .arg("--spikes-out")
        .arg(&neuron_spikes));
    assert!(
        output.status.success(),
        "export_check.py failed:\n{}",
        text(&output)
    );

    let (s_header, s_rows) = read_csv(&sinew_out.join("traces.csv"));
    let (n_header, n_rows) = read_csv(&neuron_csv);
    assert_eq!(s_header, n_header, "sinew's and NEURON's columns differ");
    assert_eq!(
        s_rows.len(),
        n_rows.len(),
        "sinew has {} samples, NEURON {}",
        s_rows.len(),
        n_rows.len()
    );
    let mut max = 0.0f64;
    for (s, n) in s_rows.iter().zip(&n_rows) {
        assert!(
            (s[0] - n[0]).abs() < 1e-9,
            "sample times differ: {} and {}",
            s[0],
            n[0]
        );
        for (column, (a, b)) in s.iter().zip(n).enumerate().skip(1) {
            let d = (a - b).abs();
            assert!(
                d <= TOLERANCE_MV,
                "{} at t = {}: sinew {a}, NEURON {b} (|Δv| = {d:e} mV)",
                s_header[column],
                s[0]
            );
            max = max.max(d);
        }
    }
    // The run must have done something: a spike or at least a clear response somewhere.
    let peak = n_rows
        .iter()
        .flat_map(|r| r[1..].iter())
        .fold(f64::NEG_INFINITY, |m, &v| m.max(v));
    assert!(
        peak > -50.0,
        "the protocol barely moved the voltage (peak {peak} mV)"
    );
    println!(
        "max |Δv| = {max:e} mV over {} samples × {} traces",
        n_rows.len(),
        n_header.len() - 1
    );

    let s_spikes = read_spikes(&sinew_out.join("spikes.csv"));
    let n_spikes = read_spikes(&neuron_spikes);
    assert_eq!(
        s_spikes.keys().collect::<Vec<_>>(),
        n_spikes.keys().collect::<Vec<_>>(),
        "the spike sources differ: sinew {s_spikes:?}, NEURON {n_spikes:?}"
    );
    let mut count = 0;
    let mut max_dt = 0.0f64;
    for (source, ours) in &s_spikes {
        let theirs = &n_spikes[source];
        assert_eq!(
            ours.len(),
            theirs.len(),
            "{source}: sinew's spikes {ours:?}, NEURON's {theirs:?}"
        );
        for (a, b) in ours.iter().zip(theirs) {
            let d = (a - b).abs();
            assert!(
                d <= TOLERANCE_MS,
                "{source}: a spike at {a} ms in sinew, {b} ms in NEURON"
            );
            max_dt = max_dt.max(d);
        }
        count += ours.len();
    }
    if count > 0 {
        println!(
            "{count} spikes of {} sources: max |Δt| = {max_dt:e} ms",
            s_spikes.len()
        );
    }
    (max, exported, count)
}

#[test]
fn swc_morphology_exports_as_neuron_builds_it() {
    let root = repo();
    let swc = root.join("tests/data/morph/cell.swc");
    let setup = root.join("tests/data/morph/setup.py");
    let (swc, setup) = (swc.to_str().unwrap(), setup.to_str().unwrap());
    let build = [
        "--swc",
        swc,
        "--insert",
        "soma*,axon*:hh",
        "--insert",
        "dend*,apic*:pas",
        "--python",
        setup,
    ];
    let protocol = Protocol {
        clamps: &[("soma[0](0.5)", "soma[0](0.5)", 2.0, 20.0, 0.6)],
        records: &[
            ("soma", "soma[0](0.5)", "soma[0](0.5)"),
            ("dend1_tip", "dend[1](1)", "dend[1](1)"),
            ("dend4", "dend[4](0.5)", "dend[4](0.5)"),
            ("apic2", "apic[2](0.7)", "apic[2](0.7)"),
            ("axon", "axon[0](0.9)", "axon[0](0.9)"),
        ],
    };
    let (max, exported) = compare(&build, &protocol);
    assert!(max <= TOLERANCE_MV);
    // The export used what it should: 3-D points, values per segment, NEURON's section names.
    assert!(exported.contains("pt3d = ["), "{exported}");
    assert!(exported.contains("name = \"dend[5]\""), "{exported}");
    assert!(exported.contains("g = ["), "{exported}");
    assert!(exported.contains("gnabar = ["), "{exported}");
    assert!(!exported.contains("\nL = "), "{exported}");
}

#[test]
fn hoc_model_with_values_per_segment_exports_as_neuron_builds_it() {
    let hoc = repo().join("tests/data/morph/tapered.hoc");
    let build = ["--hoc", hoc.to_str().unwrap()];
    let protocol = Protocol {
        clamps: &[
            ("soma(0.5)", "soma(0.5)", 1.0, 15.0, 0.3),
            ("Cell_0_soma(0.5)", "Cell[0].soma(0.5)", 3.0, 10.0, 0.2),
        ],
        records: &[
            ("soma", "soma(0.5)", "soma(0.5)"),
            ("dend", "dend(0.95)", "dend(0.95)"),
            ("apic", "apic(1)", "apic(1)"),
            ("cell_soma", "Cell_0_soma(0.5)", "Cell[0].soma(0.5)"),
            ("cell_dend", "Cell_0_dend[1](0.9)", "Cell[0].dend[1](0.9)"),
        ],
    };
    let (max, exported) = compare(&build, &protocol);
    assert!(max <= TOLERANCE_MV);
    assert!(exported.contains("diam = ["), "{exported}");
    assert!(exported.contains("cm = ["), "{exported}");
    assert!(exported.contains("gkbar = 0.02\n"), "{exported}");
    assert!(
        exported.contains("# section Cell[0].dend[1] is named Cell_0_dend[1] here"),
        "{exported}"
    );
}

/// Runs the exporter expecting it to fail: its message must contain `expected`, be free of a
/// Python traceback, and no output file may be left behind.
fn export_fails(args: &[&str], expected: &str) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let out = dir.path().join("model.toml");
    let output = run(Command::new(python())
        .arg(repo().join("scripts/neuron-export.py"))
        .args(args)
        .arg("--out")
        .arg(&out));
    let message = text(&output);
    assert!(!output.status.success(), "{args:?} should fail:\n{message}");
    assert!(
        message.contains(expected),
        "{args:?}: expected `{expected}` in:\n{message}"
    );
    assert!(
        !message.contains("Traceback"),
        "{args:?}: a traceback:\n{message}"
    );
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{args:?} left files behind: {left:?}");
}

#[test]
fn exporter_errors_are_clear() {
    let root = repo();
    let swc = root.join("tests/data/morph/cell.swc");
    let swc = swc.to_str().unwrap();
    export_fails(
        &["--swc", "/nonexistent/cell.swc"],
        "/nonexistent/cell.swc: no such file",
    );
    export_fails(
        &["--swc", swc, "--insert", "soma*:hhh"],
        "unknown density mechanism `hhh`",
    );
    export_fails(
        &["--swc", swc, "--insert", "basal*:pas"],
        "no section's name matches basal*",
    );

    let dir = tempfile::tempdir().expect("a temporary folder");
    let reversed = dir.path().join("reversed.py");
    std::fs::write(
        &reversed,
        "soma = h.Section(name='soma')\ndend = h.Section(name='dend')\ndend.connect(soma(1), 1)\n",
    )
    .expect("write reversed.py");
    export_fails(
        &["--python", reversed.to_str().unwrap()],
        "section dend: connected to soma(1) by its 1 end",
    );
    let broken = dir.path().join("broken.py");
    std::fs::write(
        &broken,
        "soma = h.Section(name='soma')\nsoma.insert('nosuch')\n",
    )
    .expect("write broken.py");
    export_fails(
        &["--python", broken.to_str().unwrap()],
        "broken.py:2: ValueError",
    );
    // an ion style set by hand (sinew derives it from the mechanisms) is refused, not exported
    let styled = dir.path().join("styled.py");
    std::fs::write(
        &styled,
        "soma = h.Section(name='soma')\nsoma.insert('hh')\n\
         h.ion_style('na_ion', 1, 2, 1, 1, 0, sec=soma)\n",
    )
    .expect("write styled.py");
    export_fails(
        &["--python", styled.to_str().unwrap()],
        "section soma: the ion style of na_ion was set by hand",
    );
}

#[test]
fn python_model_with_mod_dir_and_ions_exports_as_neuron_builds_it() {
    let root = repo();
    let model = root.join("tests/data/morph/calcium.py");
    let mods = root.join("models/validation/calcium_nernst");
    let build = [
        "--python",
        model.to_str().unwrap(),
        "--mod-dir",
        mods.to_str().unwrap(),
    ];
    let protocol = Protocol {
        clamps: &[("soma(0.5)", "soma(0.5)", 5.0, 40.0, 0.6)],
        records: &[
            ("soma", "soma(0.5)", "soma(0.5)"),
            ("dend", "dend(0.5)", "dend(0.5)"),
        ],
    };
    let (max, exported) = compare(&build, &protocol);
    assert!(max <= TOLERANCE_MV);
    assert!(exported.contains("[ions.ca]\nci0 = 0.0001\n"), "{exported}");
    assert!(exported.contains("[ions.k]\ne = -85\n"), "{exported}");
    assert!(exported.contains("gbar = ["), "{exported}");
}

/// The exporter's own `--check`: sinew's run of the exported model against NEURON's run of the
/// model it built, with an IClamp at the first root section, v in the middle of every section.
#[test]
fn exporter_check_mode_agrees_and_refuses_what_it_cannot_check() {
    let root = repo();
    let dir = tempfile::tempdir().expect("a temporary folder");
    let out = dir.path().join("model.toml");
    let hoc = root.join("tests/data/morph/tapered.hoc");
    let sinew = env!("CARGO_BIN_EXE_sinew");
    let report = export(
        &["--hoc", hoc.to_str().unwrap(), "--check", "--sinew", sinew],
        &out,
    );
    println!("{report}");
    assert!(
        report.contains("check: 6 sections") && report.contains("max |dv| = "),
        "{report}"
    );
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert_eq!(
        left,
        vec![std::ffi::OsString::from("model.toml")],
        "files left by --check"
    );

    // A model with point processes, an artificial cell and NetCons is checked too: --check adds its
    // own IClamp beside the model's and compares the spike times of the NetCons without a target.
    let with_clamp = dir.path().join("clamped.py");
    std::fs::write(
        &with_clamp,
        "soma = h.Section(name='soma')\nsoma.L = soma.diam = 20\nsoma.insert('hh')\n\
         stim = h.IClamp(soma(0.5))\n\
         stim.delay, stim.dur, stim.amp = 5, 1, 0.5\nns = h.NetStim()\nns.number = 3\n\
         syn = h.ExpSyn(soma(0.5))\nnc = h.NetCon(ns, syn)\nnc.weight[0] = 0.01\n\
         rec = h.NetCon(soma(0.5)._ref_v, None, sec=soma)\nh.tstop = 30\n",
    )
    .expect("write clamped.py");
    let report = export(
        &[
            "--python",
            with_clamp.to_str().unwrap(),
            "--check",
            "--sinew",
            sinew,
        ],
        &dir.path().join("clamped.toml"),
    );
    println!("{report}");
    assert!(
        report.contains("2 point processes, 1 artificial cell, 2 NetCons"),
        "{report}"
    );
    assert!(
        report.contains("check: 1 sections")
            && report.contains(" spike times of 1 NetCons without a target: max |dt| = "),
        "{report}"
    );

    // What the export cannot take (a NetCon without a source, whose events come from
    // NetCon.event) is refused by --check.
    let sourceless = dir.path().join("sourceless.py");
    std::fs::write(
        &sourceless,
        "soma = h.Section(name='soma')\nsoma.insert('hh')\nsyn = h.ExpSyn(soma(0.5))\n\
         nc = h.NetCon(None, syn)\n",
    )
    .expect("write sourceless.py");
    let output = run(Command::new(python())
        .arg(root.join("scripts/neuron-export.py"))
        .args([
            "--python",
            sourceless.to_str().unwrap(),
            "--check",
            "--sinew",
            sinew,
        ])
        .arg("--out")
        .arg(dir.path().join("sourceless.toml")));
    let message = text(&output);
    assert!(!output.status.success(), "{message}");
    assert!(
        message.contains("--check: the model has NetCon[0] (no source"),
        "{message}"
    );
    assert!(!message.contains("Traceback"), "{message}");
}

/// `--check` on a ring of hoc template cells connected by voltage-source NetCons made inside the
/// template (v_init set by the model), and on a model of artificial cells only (no sections: no
/// IClamp, spike times compared).
#[test]
fn exporter_check_mode_takes_hoc_networks_and_artificial_cells() {
    let root = repo();
    let dir = tempfile::tempdir().expect("a temporary folder");
    let sinew = env!("CARGO_BIN_EXE_sinew");
    let hoc = root.join("tests/data/morph/ring.hoc");
    let report = export(
        &["--hoc", hoc.to_str().unwrap(), "--check", "--sinew", sinew],
        &dir.path().join("ring.toml"),
    );
    println!("{report}");
    assert!(
        report.contains("3 sections, 4 point processes, 0 artificial cells, 4 NetCons"),
        "{report}"
    );
    assert!(
        report.contains(" spike times of 1 NetCons without a target: max |dt| = 0 ms"),
        "{report}"
    );
    let ring = std::fs::read_to_string(dir.path().join("ring.toml")).expect("ring.toml");
    assert!(ring.contains("v_init = -70\n"), "{ring}");
    assert!(
        ring.contains("source = \"Cell_0_soma(0.5)\"\ntarget = \"Exp2Syn_1\"\nthreshold = -10"),
        "{ring}"
    );

    let cells = dir.path().join("cells.py");
    std::fs::write(
        &cells,
        "ns = h.NetStim()\nns.start, ns.interval, ns.number = 1, 5, 5\nf = h.IntFire1()\n\
         a = h.NetCon(ns, f)\na.weight[0] = 0.6\nb = h.NetCon(f, None)\nh.tstop = 50\n",
    )
    .expect("write cells.py");
    let report = export(
        &[
            "--python",
            cells.to_str().unwrap(),
            "--check",
            "--sinew",
            sinew,
        ],
        &dir.path().join("cells.toml"),
    );
    println!("{report}");
    assert!(
        report.contains("check: 0 sections, 2001 samples")
            && report.contains("1 spike times of 1 NetCons without a target: max |dt| = 0 ms"),
        "{report}"
    );

    // POINTER bindings are not exported: --check refuses a model whose --mod-dir mechanism has one.
    let gap = dir.path().join("gap.py");
    std::fs::write(
        &gap,
        "a = h.Section(name='a')\na.insert('hh')\nb = h.Section(name='b')\nb.insert('hh')\n\
         g1 = h.GapJ(a(0.5))\ng2 = h.GapJ(b(0.5))\n\
         h.setpointer(b(0.5)._ref_v, 'vgap', g1)\nh.setpointer(a(0.5)._ref_v, 'vgap', g2)\n",
    )
    .expect("write gap.py");
    let mods = root.join("models/validation/pointer");
    let output = run(Command::new(python())
        .arg(root.join("scripts/neuron-export.py"))
        .args([
            "--python",
            gap.to_str().unwrap(),
            "--mod-dir",
            mods.to_str().unwrap(),
        ])
        .args(["--check", "--sinew", sinew, "--out"])
        .arg(dir.path().join("gap.toml")));
    let message = text(&output);
    assert!(!output.status.success(), "{message}");
    assert!(
        message.contains("--check: the model has GapJ's POINTER bindings"),
        "{message}"
    );
    assert!(!message.contains("Traceback"), "{message}");
}

/// A network built in Python: IClamps, ExpSyn and Exp2Syn synapses (one at a section's 1 end),
/// NetStims (one noisy) driving them through NetCons with delays and weights, a voltage-source
/// NetCon with a threshold from one cell's soma to another's synapse, an IntFire1, an SEClamp, a
/// VClamp with its array parameters, `usetable_hh = 0`, and NetCons without a target recording
/// spikes. The voltages and the spike times of sinew's run of the export agree with NEURON's run of
/// the model.
#[test]
fn network_with_point_processes_and_netcons_exports_as_neuron_runs_it() {
    let model = repo().join("tests/data/morph/network.py");
    let build = ["--python", model.to_str().unwrap()];
    let protocol = Protocol {
        clamps: &[],
        records: &[
            ("a_soma", "a_soma(0.5)", "a_soma(0.5)"),
            ("a_dend", "a_dend(0.9)", "a_dend(0.9)"),
            ("b_soma", "b_soma(0.5)", "b_soma(0.5)"),
            ("b_dend", "b_dend(0.3)", "b_dend(0.3)"),
            ("b_dend_end", "b_dend(1)", "b_dend(1)"),
            ("c_soma", "c_soma(0.5)", "c_soma(0.5)"),
            ("d_soma", "d_soma(0.5)", "d_soma(0.5)"),
        ],
    };
    let (max, exported, spikes) = compare_with_spikes(&build, &protocol);
    assert!(max <= TOLERANCE_MV);
    for sought in [
        "[globals]\nusetable_hh = 0\n",
        "mechanism = \"IClamp\"\nat = \"a_soma(0.5)\"\nparams = { del = 2, dur = 1.5, amp = 0.6 }",
        "name = \"ExpSyn_1\"\nmechanism = \"ExpSyn\"\nat = \"b_dend(1)\"",
        "mechanism = \"Exp2Syn\"",
        "params = { dur = [3, 6, 4], amp = [-65, -30, -60] }",
        "mechanism = \"SEClamp\"",
        "[[artificial]]\nname = \"IntFire1_0\"\nmechanism = \"IntFire1\"\nparams = { tau = 8, refrac = 2 }",
        "random = { ranvar = [1, 0, 2] }",
        "source = \"a_soma(0.5)\"\ntarget = \"Exp2Syn_0\"\nthreshold = -20\ndelay = 3\nweight = [0.01]",
        "source = \"IntFire1_0\"\ntarget = \"ExpSyn_0\"\ndelay = 0.5\nweight = [0.004]",
        "[[spikes]]\nname = \"spikes_2\"\nsource = \"IntFire1_0\"",
    ] {
        assert!(exported.contains(sought), "`{sought}` not in:\n{exported}");
    }
    assert!(
        spikes >= 6,
        "the network should spike in all three detectors ({spikes} spikes)"
    );
}

/// An SWC file with a single-point soma (NeuroMorpho has many): NEURON's Import3d flags it but
/// builds it, and so does the exporter; `--check` compares the result with NEURON.
#[test]
fn swc_with_a_single_point_soma_exports_as_neuron_builds_it() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let swc = dir.path().join("one_point_soma.swc");
    std::fs::write(
        &swc,
        "# a single-point soma, a dendrite that branches, an axon\n\
         1 1 0 0 0 5 -1\n2 3 0 5 0 1 1\n3 3 0 50 0 1 2\n4 3 0 80 10 0.6 3\n\
         5 3 0 80 -10 0.6 3\n6 2 0 -5 0 0.5 1\n7 2 0 -60 0 0.4 6\n",
    )
    .unwrap();
    let out = dir.path().join("model.toml");
    let sinew = env!("CARGO_BIN_EXE_sinew");
    let report = export(
        &[
            "--swc",
            swc.to_str().unwrap(),
            "--insert",
            "soma*:hh",
            "--insert",
            "dend*,axon*:pas",
            "--check",
            "--sinew",
            sinew,
        ],
        &out,
    );
    println!("{report}");
    assert!(
        report.contains("check: 5 sections") && report.contains("max |dv| = "),
        "{report}"
    );
}
