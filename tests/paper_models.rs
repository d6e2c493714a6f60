//! The three neuromechanical models of Fietkiewicz et al. (2025) (docs/paper-models.md), run with the
//! built `sinew run MODEL --out DIR`, against the numbers the NEURON + MuJoCo peer loop measured
//! (tests/data/paper_reference.json, tolerances from there). Each model runs once per test binary;
//! the tests read its summary.json and traces.csv.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn reference() -> &'static Value {
    static REF: OnceLock<Value> = OnceLock::new();
    REF.get_or_init(|| {
        let text = std::fs::read_to_string(root().join("tests/data/paper_reference.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    })
}

fn model_ref(model: &str) -> &'static Value {
    &reference()["models"][model]
}

fn num(v: &Value) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("expected a number, got {v}"))
}

/// traces.csv as columns.
struct Traces {
    names: Vec<String>,
    t: Vec<f64>,
    columns: Vec<Vec<f64>>,
}

impl Traces {
    fn read(path: &Path) -> Traces {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
        assert_eq!(header[0], "t");
        let mut t = Vec::new();
        let mut columns = vec![Vec::new(); header.len() - 1];
        for line in lines {
            let mut fields = line.split(',').map(|x| x.parse::<f64>().unwrap());
            t.push(fields.next().unwrap());
            for c in columns.iter_mut() {
                c.push(fields.next().unwrap());
            }
        }
        Traces {
            names: header[1..].to_vec(),
            t,
            columns,
        }
    }

    fn col(&self, name: &str) -> &[f64] {
        let j = self
            .names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no column `{name}` in {:?}", self.names));
        &self.columns[j]
    }

    /// The sample index at time `t` (ms).
    fn at(&self, t: f64) -> usize {
        let dt = self.t[1] - self.t[0];
        ((t - self.t[0]) / dt).round() as usize
    }
}

struct Run {
    _dir: tempfile::TempDir,
    out: PathBuf,
    summary: Value,
    traces: Traces,
}

/// `sinew run <model_dir> --out <tmp>`; panics with sinew's stderr when it fails.
fn run_dir(model_dir: &Path) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let res = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .arg("run")
        .arg(model_dir)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(
        res.status.success(),
        "sinew run {} failed:\n{}",
        model_dir.display(),
        String::from_utf8_lossy(&res.stderr)
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let traces = Traces::read(&out.join("traces.csv"));
    Run {
        _dir: dir,
        out,
        summary,
        traces,
    }
}

fn run(model: &str) -> &'static Run {
    static HH: OnceLock<Run> = OnceLock::new();
    static MN: OnceLock<Run> = OnceLock::new();
    static CPG: OnceLock<Run> = OnceLock::new();
    static CPG05: OnceLock<Run> = OnceLock::new();
    let cell = match model {
        "openloop_hh" => &HH,
        "openloop_motoneuron" => &MN,
        "closedloop_cpg" => &CPG,
        "closedloop_cpg_phi0005" => &CPG05,
        _ => panic!("unknown model {model}"),
    };
    cell.get_or_init(|| run_dir(&root().join("models").join(model)))
}

fn assert_rel(what: &str, got: f64, want: f64, rel: f64) {
    assert!(
        (got - want).abs() <= rel * want.abs(),
        "{what}: sinew {got}, reference {want} (tolerance {} %)",
        rel * 100.0
    );
}

fn assert_abs(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: sinew {got}, reference {want} (tolerance ±{tol})"
    );
}

// ------------------------------------------------------------------------------------------------
// open loop (both models share the checks)

fn check_spikes(model: &str) {
    let r = run(model);
    let want = &model_ref(model)["spikes"];
    for n in ["n1", "n2"] {
        let times: Vec<f64> = want[n]["times_ms"]
            .as_array()
            .unwrap()
            .iter()
            .map(num)
            .collect();
        let tol = num(&want[n]["tol_ms"]);
        assert_eq!(
            r.summary["spikes"][n].as_u64(),
            Some(times.len() as u64),
            "{model}: spike count of {n} (sinew times {})",
            r.summary["spike_times_ms"][n]
        );
        let got = r.summary["spike_times_ms"][n].as_array().unwrap();
        for (k, (g, w)) in got.iter().zip(&times).enumerate() {
            assert_abs(&format!("{model}: {n} spike #{}", k + 1), num(g), *w, tol);
        }
    }
}

fn check_peak_forces(model: &str) {
    let r = run(model);
    for m in ["extensor", "flexor"] {
        let want = &model_ref(model)["peak_force"][m];
        let got = &r.summary["muscles"][m];
        assert_rel(
            &format!("{model}: {m} peak force (N)"),
            num(&got["peak_force_N"]),
            num(&want["peak_N"]),
            num(&want["rel_tol"]),
        );
        assert_abs(
            &format!("{model}: {m} peak time (ms)"),
            num(&got["peak_time_ms"]),
            num(&want["t_ms"]),
            num(&want["t_tol_ms"]),
        );
    }
}

fn check_hip(model: &str) {
    let r = run(model);
    let want = &model_ref(model)["hip"];
    let got = &r.summary["joint"]["hip"];
    for (k, key) in [("max", "max"), ("min", "min")] {
        assert_rel(
            &format!("{model}: hip {k} (rad)"),
            num(&got[format!("{key}_rad")]),
            num(&want[k]["rad"]),
            num(&want[k]["rel_tol"]),
        );
        assert_abs(
            &format!("{model}: hip {k} time (ms)"),
            num(&got[format!("{key}_time_ms")]),
            num(&want[k]["t_ms"]),
            num(&want[k]["t_tol_ms"]),
        );
    }
}

/// The hip extends (θ > 0) while the extensor pulls hard (more than half its peak pull) and flexes
/// while the flexor does; the peak extension and flexion fall in those intervals.
fn check_hip_follows_the_pulling_muscle(model: &str, scale: f64, from_ms: f64) {
    let r = run(model);
    let tr = &r.traces;
    let hip = tr.col("hip");
    for (m, sign) in [("extensor", 1.0), ("flexor", -1.0)] {
        let f = tr.col(&format!("{m}_F"));
        let peak = num(&r.summary["muscles"][m]["peak_force_N"]);
        let mut n = 0;
        for i in (0..tr.t.len()).filter(|&i| tr.t[i] > from_ms) {
            if scale * f[i] > 0.5 * peak {
                n += 1;
                assert!(
                    sign * hip[i] > 0.0,
                    "{model}: t = {} ms, the {m} pulls {} N, hip {} rad",
                    tr.t[i],
                    scale * f[i],
                    hip[i]
                );
            }
        }
        assert!(n > 100, "{model}: the {m} hardly pulls ({n} samples)");
        let extreme = if sign > 0.0 { "max" } else { "min" };
        let t = num(&r.summary["joint"]["hip"][format!("{extreme}_time_ms")]);
        let i = tr.at(t);
        assert!(
            scale * f[i] > 0.1 * peak || scale * f[i.saturating_sub(400)] > 0.5 * peak,
            "{model}: at the hip {extreme} (t = {t} ms) the {m} does not pull ({} N)",
            scale * f[i]
        );
    }
}

/// The tension MuJoCo applied (the actuator force read after each step) is the drive of the
/// force sampled before that step: `scale · F`, positive (a pull).
fn check_ctrl_is_scaled_force(model: &str, scale: f64) {
    let tr = &run(model).traces;
    for m in ["extensor", "flexor"] {
        let f = tr.col(&format!("{m}_F"));
        let ctrl = tr.col(&format!("{m}_ctrl"));
        let mut pulled = 0;
        for i in 0..tr.t.len() - 1 {
            let want = scale * f[i];
            assert!(
                (ctrl[i + 1] - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{model}: {m} tension at t = {} ms is {}, expected {scale} × F = {want}",
                tr.t[i + 1],
                ctrl[i + 1]
            );
            if ctrl[i + 1] > 0.05 {
                pulled += 1;
            }
        }
        assert!(pulled > 100, "{model}: the {m} never pulls");
    }
}

#[test]
fn openloop_hh_spikes() {
    check_spikes("openloop_hh");
}

#[test]
fn openloop_hh_peak_forces() {
    check_peak_forces("openloop_hh");
}

#[test]
fn openloop_hh_hip() {
    check_hip("openloop_hh");
    check_hip_follows_the_pulling_muscle("openloop_hh", 1.0, 0.0);
}

#[test]
fn openloop_hh_ctrl_is_the_force() {
    check_ctrl_is_scaled_force("openloop_hh", 1.0);
}

#[test]
fn openloop_motoneuron_spikes() {
    check_spikes("openloop_motoneuron");
}

#[test]
fn openloop_motoneuron_peak_forces() {
    check_peak_forces("openloop_motoneuron");
}

#[test]
fn openloop_motoneuron_hip() {
    check_hip("openloop_motoneuron");
    check_hip_follows_the_pulling_muscle("openloop_motoneuron", 1.0, 0.0);
}

/// Flipping the extensor drive's sign makes it push: the hip then flexes while the extensor is
/// active, instead of extending.
#[test]
fn flipped_extensor_drive_moves_the_hip_the_other_way() {
    let src = root().join("models/openloop_hh");
    let dir = tempfile::tempdir().unwrap();
    let model = std::fs::read_to_string(src.join("model.toml"))
        .unwrap()
        .replace(
            "\"../mechanisms\"",
            &format!(
                "{:?}",
                root().join("models/mechanisms").display().to_string()
            ),
        );
    let link = std::fs::read_to_string(src.join("link.toml")).unwrap();
    let mjcf = root().join("models/rat_hindlimb/rat_hindlimb_openloop.xml");
    let drive = "actuator = \"extensor_m\"\n";
    assert!(link.contains(drive));
    let link = link
        .replace(
            "\"../rat_hindlimb/rat_hindlimb_openloop.xml\"",
            &format!("{:?}", mjcf.display().to_string()),
        )
        .replacen(drive, &format!("{drive}sign = -1\n"), 1);
    std::fs::write(dir.path().join("model.toml"), model).unwrap();
    std::fs::write(dir.path().join("link.toml"), link).unwrap();
    let flipped = run_dir(dir.path());
    let normal = run("openloop_hh");
    let t_peak = num(&normal.summary["muscles"]["extensor"]["peak_time_ms"]);
    let i = normal.traces.at(t_peak);
    let (h_normal, h_flipped) = (normal.traces.col("hip")[i], flipped.traces.col("hip")[i]);
    assert!(
        h_normal > 0.03,
        "the extensor extends the hip: {h_normal} rad"
    );
    assert!(
        h_flipped < -0.03,
        "pushing with the extensor flexes the hip: {h_flipped} rad"
    );
    assert!(flipped.traces.col("extensor_ctrl")[i] < -1.0);
}

// ------------------------------------------------------------------------------------------------
// closed loop

const S_F: f64 = 3e-3;

#[test]
fn closedloop_cpg_period() {
    let r = run("closedloop_cpg");
    let want = &model_ref("closedloop_cpg")["period"];
    let cycle = &r.summary["cycle"];
    let period = num(&want["ms"]);
    assert_rel(
        "closed loop: period (ms)",
        num(&cycle["period_ms"]),
        period,
        num(&want["rel_tol"]),
    );
    assert!(
        num(&cycle["cv"]) < num(&want["cv_max"]),
        "closed loop: period CV {} is not below {}",
        cycle["cv"],
        want["cv_max"]
    );
    let crossings = &model_ref("closedloop_cpg")["v1_upcrossings"];
    let want_t: Vec<f64> = crossings["times_ms"]
        .as_array()
        .unwrap()
        .iter()
        .map(num)
        .collect();
    assert_eq!(
        cycle["count"].as_u64(),
        Some(want_t.len() as u64),
        "{cycle}"
    );
    let tol = num(&crossings["tol_rel_period"]) * period;
    for (k, (g, w)) in cycle["crossings_ms"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&want_t)
        .enumerate()
    {
        assert_abs(
            &format!("closed loop: V1 crossing #{}", k + 1),
            num(g),
            *w,
            tol,
        );
    }
}

#[test]
fn closedloop_cpg_peak_pulls() {
    let r = run("closedloop_cpg");
    for m in ["extensor", "flexor"] {
        let want = &model_ref("closedloop_cpg")["peak_pull"][m];
        assert_rel(
            &format!("closed loop: {m} peak pull (N)"),
            num(&r.summary["muscles"][m]["peak_force_N"]),
            num(&want["N"]),
            num(&want["rel_tol"]),
        );
        // the same in the muscle's own unit
        let f = r.traces.col(&format!("{m}_F"));
        let late: Vec<usize> = (0..r.traces.t.len())
            .filter(|&i| r.traces.t[i] > 640.0)
            .collect();
        let peak_mn = late.iter().map(|&i| -f[i]).fold(f64::MIN, f64::max);
        assert_rel(
            &format!("closed loop: {m} peak pull (mN)"),
            peak_mn,
            num(&want["mN"]),
            num(&want["rel_tol"]),
        );
    }
}

#[test]
fn closedloop_cpg_hip_and_feedback_lengths() {
    let r = run("closedloop_cpg");
    let want = &model_ref("closedloop_cpg")["hip"];
    let got = &r.summary["joint"]["hip"];
    for k in ["max", "min"] {
        assert_rel(
            &format!("closed loop: hip {k} (rad)"),
            num(&got[format!("{k}_rad")]),
            num(&want[k]["rad"]),
            num(&want[k]["rel_tol"]),
        );
    }
    // every full cycle reaches the same extrema (a sustained oscillation)
    let tr = &r.traces;
    let up: Vec<f64> = r.summary["cycle"]["crossings_ms"]
        .as_array()
        .unwrap()
        .iter()
        .map(num)
        .collect();
    for w in up.windows(2) {
        let (a, b) = (tr.at(w[0]), tr.at(w[1]));
        let hip = &tr.col("hip")[a..b];
        let hi = hip.iter().copied().fold(f64::MIN, f64::max);
        let lo = hip.iter().copied().fold(f64::MAX, f64::min);
        assert_rel(
            "closed loop: hip max of a cycle",
            hi,
            num(&want["max"]["rad"]),
            0.05,
        );
        assert_rel(
            "closed loop: hip min of a cycle",
            lo,
            num(&want["min"]["rad"]),
            0.05,
        );
    }
    let fb = &model_ref("closedloop_cpg")["feedback_length"];
    let tol = num(&fb["abs_tol"]);
    for l in ["L1", "L2"] {
        let range = &r.summary["ranges"][l];
        assert_abs(
            &format!("closed loop: {l} min"),
            num(&range["min"]),
            num(&fb[l][0]),
            tol,
        );
        assert_abs(
            &format!("closed loop: {l} max"),
            num(&range["max"]),
            num(&fb[l][1]),
            tol,
        );
    }
    check_hip_follows_the_pulling_muscle("closedloop_cpg", -S_F, 640.0);
}

#[test]
fn closedloop_cpg_ctrl_is_minus_scaled_force() {
    check_ctrl_is_scaled_force("closedloop_cpg", -S_F);
}

/// The sensed lengths are 50 at θ = 0 and follow the tendons: the extensor shortens (L1 < 50) when
/// the hip extends, the flexor when it flexes.
#[test]
fn closedloop_cpg_lengths_follow_the_hip() {
    let tr = &run("closedloop_cpg").traces;
    let (hip, l1, l2) = (tr.col("hip"), tr.col("L1"), tr.col("L2"));
    assert_abs("L1 at t = 0", l1[0], 50.0, 1e-9);
    assert_abs("L2 at t = 0", l2[0], 50.0, 1e-9);
    for i in 0..tr.t.len() {
        if hip[i] > 0.02 {
            assert!(
                l1[i] < 50.0 && l2[i] > 50.0,
                "t = {}: hip {}, L1 {}, L2 {}",
                tr.t[i],
                hip[i],
                l1[i],
                l2[i]
            );
        }
        if hip[i] < -0.02 {
            assert!(
                l1[i] > 50.0 && l2[i] < 50.0,
                "t = {}: hip {}, L1 {}, L2 {}",
                tr.t[i],
                hip[i],
                l1[i],
                l2[i]
            );
        }
    }
}

/// With the tutorial's φ = 0.0005 /ms the same loop cycles faster (docs/paper-models.md: period
/// 2271.7 ms, hip +0.1175 / −0.3376 rad with the NEURON peer loop).
#[test]
fn closedloop_cpg_phi0005_variant() {
    let r = run("closedloop_cpg_phi0005");
    assert_rel(
        "φ = 0.0005: period (ms)",
        num(&r.summary["cycle"]["period_ms"]),
        2271.7,
        0.01,
    );
    assert!(num(&r.summary["cycle"]["cv"]) < 0.01);
    assert_rel(
        "φ = 0.0005: hip max",
        num(&r.summary["joint"]["hip"]["max_rad"]),
        0.1175,
        0.05,
    );
    assert_rel(
        "φ = 0.0005: hip min",
        num(&r.summary["joint"]["hip"]["min_rad"]),
        -0.3376,
        0.05,
    );
}

// ------------------------------------------------------------------------------------------------
// outputs

#[test]
fn summary_and_figure_of_the_closed_loop() {
    let r = run("closedloop_cpg");
    let s = &r.summary;
    for key in ["spikes", "muscles", "joint", "cycle", "time_split"] {
        assert!(s.get(key).is_some(), "summary.json has no `{key}`: {s}");
    }
    for n in ["n1", "n2"] {
        assert!(
            s["spikes"][n].as_u64().is_some_and(|c| c >= 2),
            "{}",
            s["spikes"]
        );
    }
    for m in ["extensor", "flexor"] {
        assert!(
            s["muscles"][m]["peak_time_ms"]
                .as_f64()
                .is_some_and(|t| t > 640.0)
        );
    }
    for k in ["min_rad", "max_rad", "min_time_ms", "max_time_ms"] {
        assert!(s["joint"]["hip"][k].is_number(), "joint.hip.{k}");
    }
    // the main thread's parts add up to the wall time: MuJoCo, coupling, the wait for the neural
    // thread and the neural steps it ran itself (all of them on one thread); the neural thread's
    // own time runs alongside (two threads, the default here) and is no longer than the loop
    let split = &s["time_split"];
    let wall = num(&s["wall_s"]);
    let neural_thread = num(&split["neural_thread_s"]);
    assert!(
        neural_thread >= 0.0 && neural_thread <= wall * 1.01 + 1e-3,
        "{split}"
    );
    let main_thread = num(&split["mujoco_s"])
        + num(&split["coupling_s"])
        + num(&split["wait_s"])
        + (num(&split["neural_s"]) - neural_thread);
    assert!(
        main_thread > 0.0 && (main_thread - wall).abs() <= wall * 0.01 + 1e-3,
        "{split}"
    );
    let png = std::fs::read(r.out.join("figure.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(r.out.join("figure.svg")).unwrap();
    for label in ["V (mV)", "force (N)", "hip (rad)", "n1_V", "flexor_pull"] {
        assert!(svg.contains(label), "figure.svg lacks `{label}`");
    }
    // the columns of traces.npy, named in traces.csv's order, and their units
    let mut columns = vec!["t".to_string()];
    columns.extend(r.traces.names.iter().cloned());
    assert_eq!(s["columns"], serde_json::json!(columns));
    let units = &s["units"];
    for (name, unit) in [
        ("t", "ms"),
        // ml_halfcentre declares `V (mV)`, yt_muscle `F (mN)`
        ("n1_V", "mV"),
        ("extensor_F", "mN"),
        ("hip", "rad"),
        ("extensor_pull", "N"),
    ] {
        assert_eq!(units[name], unit, "unit of `{name}`: {units}");
    }
    // L1 = 1000 · (length − length₀) + 50: scaled, so of no known unit
    assert!(units["L1"].is_null(), "{units}");
    assert_eq!(
        units.as_object().map(|u| u.len()),
        Some(columns.len()),
        "{units}"
    );
    // model.toml has no [[spikes]]: spikes.csv has its header only
    let spikes = std::fs::read_to_string(r.out.join("spikes.csv")).unwrap();
    assert_eq!(spikes, "source,t\n");
}

/// A run that ends before `[analysis] start_ms` has a summary of nulls: `-q` must still say why.
#[test]
fn quiet_still_says_the_analysis_starts_after_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args([
            "run",
            "models/closedloop_cpg",
            "--tstop",
            "100",
            "--quiet",
            "--out",
        ])
        .arg(dir.path().join("out"))
        .current_dir(root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: the analysis starts at 640.0 ms, after the run's end (100.0 ms)"),
        "{stderr}"
    );
}
