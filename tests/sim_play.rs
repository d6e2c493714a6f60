//! `[[play]]` (NEURON's Vector.play): the step at which each value takes effect, as NEURON 9.0.2
//! gives it (the numbers below were printed by NEURON for the same waveforms: `vec.play(ref, tvec)`,
//! `vec.play(ref, Dt)`, `vec.play(ref, tvec, 1)`, recorded every step with Vector.record), on both
//! back ends; the validation models on both back ends; and the model-file errors and warnings.

mod sim_support;

use sinew::sim::model;
use sinew::sim::{Backend, SimOptions, Simulation};
use std::path::{Path, PathBuf};

/// An hh soma with an IClamp `stim` (amp −99 nA unless played, on from t = 0), then `play`.
fn model_text(play: &str) -> String {
    format!(
        r#"[simulation]
tstop = 0.3

[[section]]
name = "soma"
L = 10
diam = 10
[section.insert.hh]

[[point]]
name = "stim"
mechanism = "IClamp"
at = "soma(0.5)"
params = {{ del = 0, dur = 1e9, amp = -99 }}

[[record]]
name = "amp"
var = "stim.amp"
[[record]]
name = "i"
var = "stim.i"

{play}
"#
    )
}

fn file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sim/inline.toml")
}

fn build_with(text: &str, options: SimOptions) -> Result<Simulation, String> {
    let f = file();
    let m = model::parse(&f, text).map_err(|e| e.at_key_in(text).to_string())?;
    Simulation::from_model(&f, &m, options).map_err(|e| e.at_key_in(text).to_string())
}

/// The recorded (amp, i) of a run of `play` on each back end (which must agree bit for bit).
fn run(play: &str) -> (Vec<f64>, Vec<f64>) {
    let mut results = Vec::new();
    for backend in [Backend::Jit, Backend::Interp] {
        let options = SimOptions {
            backend,
            ..SimOptions::default()
        };
        let mut sim = build_with(&model_text(play), options).unwrap_or_else(|e| panic!("{e}"));
        sim.run().unwrap_or_else(|e| panic!("{e}"));
        let traces = sim.traces();
        results.push((traces.columns[0].clone(), traces.columns[1].clone()));
    }
    assert_eq!(results[0], results[1], "JIT and interpreter differ");
    results.swap_remove(0)
}

fn discrete(t: &str, values: &str) -> String {
    format!("[[play]]\nvar = \"stim.amp\"\nt = {t}\nvalues = {values}\n")
}

fn continuous(t: &str, values: &str) -> String {
    format!("[[play]]\nvar = \"stim.amp\"\ncontinuous = true\nt = {t}\nvalues = {values}\n")
}

#[test]
fn a_discrete_value_takes_effect_after_the_sample_of_the_step_that_reaches_its_time() {
    // t = 0 before INITIAL; 0.05 (a step's end) and 0.0625 (half a step past it) after the sample
    // at 0.05; 0.08 after the one at 0.075; 0.2 after the one at 0.2
    let (amp, i) = run(&discrete("[0, 0.05, 0.0625, 0.08, 0.2]", "[1, 2, 3, 4, 5]"));
    assert_eq!(amp[..12], [1., 1., 1., 3., 4., 4., 4., 4., 4., 5., 5., 5.]);
    assert_eq!(i[..12], amp[..12]);
    // before the first time the variable keeps its own value; a first time by t + dt/2 of the
    // first step is delivered at that step's start
    let (amp, _) = run(&discrete("[0.01, 0.1]", "[7, 8]"));
    assert_eq!(amp[..7], [-99., 7., 7., 7., 7., 8., 8.]);
    let (amp, _) = run(&discrete("[0.0125, 0.1]", "[7, 8]"));
    assert_eq!(amp[..3], [-99., 7., 7.]);
    let (amp, _) = run(&discrete("[0.02, 0.1]", "[7, 8]"));
    assert_eq!(amp[..4], [-99., -99., 7., 7.]);
    // a time before 0 is delivered at finitialize; equal times: the last value
    let (amp, _) = run(&discrete("[-1, 0.1]", "[7, 8]"));
    assert_eq!(amp[..6], [7., 7., 7., 7., 7., 8.]);
    let (amp, _) = run(&discrete("[0.05, 0.05]", "[1, 2]"));
    assert_eq!(amp[..4], [-99., -99., -99., 2.]);
}

#[test]
fn an_interval_plays_from_t_0_at_sums_of_the_interval() {
    let (amp, _) = run("[[play]]\nvar = \"stim.amp\"\ninterval = 0.05\nvalues = [1, 2, 3, 4]\n");
    assert_eq!(amp[..12], [1., 1., 1., 2., 2., 3., 3., 4., 4., 4., 4., 4.]);
}

#[test]
fn continuous_interpolates_at_the_middle_and_the_end_of_each_step() {
    // the sample shows the value at the step's end, the current the one at its middle; the first
    // value before the first time (not at finitialize, when the first time is after 0); past the
    // last time the last segment goes on
    let (amp, i) = run(&continuous("[0.05, 0.15]", "[1, 2]"));
    let neuron_amp = [
        -99.0,
        1.0,
        1.0,
        1.25,
        1.5,
        1.75,
        2.0,
        2.25,
        2.5000000000000004,
        2.750000000000001,
        3.000000000000001,
        3.250000000000001,
    ];
    let neuron_i = [
        -99.0,
        1.0,
        1.0,
        1.125,
        1.375,
        1.625,
        1.875,
        2.125,
        2.375,
        2.6250000000000004,
        2.875000000000001,
        3.125000000000001,
    ];
    assert_eq!(amp[..12], neuron_amp);
    assert_eq!(i[..12], neuron_i);
    // a first time before 0: its value (not the interpolation at 0) from finitialize
    let (amp, _) = run(&continuous("[-1, 0.1]", "[5, 6]"));
    assert_eq!(amp[..3], [5.0, 5.931818181818182, 5.954545454545454]);
    // equal times: a jump, the mean of the two values past a repeated last time
    let (amp, i) = run(&continuous("[0.05, 0.05, 0.1, 0.1]", "[1, 2, 3, 4]"));
    assert_eq!(amp[..8], [-99., 1., 1., 2.5, 3., 3.5, 3.5, 3.5]);
    assert_eq!(i[..8], [-99., 1., 1., 2.25, 2.75, 3.5, 3.5, 3.5]);
    let (amp, _) = run(&continuous("[0.05]", "[3]"));
    assert_eq!(amp[..3], [-99., 3., 3.]);
}

/// The validation models give the same traces on both back ends (the NEURON comparison is
/// tests/neuron_diff.rs).
#[test]
fn the_validation_models_agree_across_back_ends() {
    for name in ["play_iclamp", "play_interval"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models/validation")
            .join(name)
            .join("model.toml");
        let mut traces = Vec::new();
        for backend in [Backend::Jit, Backend::Interp] {
            let options = SimOptions {
                backend,
                ..SimOptions::default()
            };
            let mut sim =
                Simulation::from_model_file_with(&path, options).unwrap_or_else(|e| panic!("{e}"));
            sim.run().unwrap_or_else(|e| panic!("{e}"));
            let t = sim.traces();
            traces.push((t.t, t.columns));
        }
        assert!(traces[0] == traces[1], "{name}: JIT and interpreter differ");
    }
}

fn error(play: &str) -> String {
    let options = SimOptions {
        library: sim_support::library(),
        ..SimOptions::default()
    };
    match build_with(&model_text(play), options) {
        Ok(_) => panic!("expected an error for:\n{play}"),
        Err(e) => e,
    }
}

#[test]
fn play_errors_name_the_key_and_its_place() {
    // the [[play]] table starts at line 23 of `model_text`
    let cases: &[(&str, &str)] = &[
        (
            "[[play]]\nvar = \"stim.ampp\"\nt = [0]\nvalues = [1]\n",
            "inline.toml:24:7: `play[0].var`: ",
        ),
        (
            "[[play]]\nvar = \"soma(0.5).v\"\nt = [0, 2, 1]\nvalues = [1, 2, 3]\n",
            "inline.toml:25:12: `play[0].t[2]`: the times must not decrease, but t[2] = 1 follows 2",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\nt = [0, 1]\nvalues = [1, 2, 3]\n",
            "inline.toml:26:10: `play[0].values`: 3 values for 2 times",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\nt = [0, 1]\nvalues = [1, nan]\n",
            "inline.toml:26:14: `play[0].values[1]`: expected a finite number, got NaN",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\nt = [0, inf]\nvalues = [1, 2]\n",
            "`play[0].t[1]`: expected a finite time in ms, got inf",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\ninterval = 0.1\ncontinuous = true\nvalues = [1, 2]\n",
            "inline.toml:26:14: `play[0].continuous`: `continuous = true` needs the times",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\ninterval = -1\nvalues = [1, 2]\n",
            "`play[0].interval`: expected a positive interval in ms, got -1",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\ninterval = 1\nt = [0, 1]\nvalues = [1, 2]\n",
            "`play[0].interval`: give either `t`",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\nvalues = [1, 2]\n",
            "inline.toml:23:1: `play[0]`: `values` need their times",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\nt = []\nvalues = []\n",
            "`play[0].values`: expected at least one value",
        ),
        (
            "[[play]]\nvar = \"t\"\nt = [0]\nvalues = [1]\n",
            "`play[0].var`: `t` is the clock",
        ),
        (
            "[[play]]\nvar = \"soma(0.5).ina\"\nt = [0]\nvalues = [1]\n",
            "`play[0].var`: `soma(0.5).ina` is the total na current there",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\ncsv = \"nowhere.csv\"\nvalue_column = \"amp\"\n",
            "inline.toml:25:7: `play[0].csv`: cannot read",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\ncsv = \"w.csv\"\n",
            "`play[0]`: a `csv` file needs `value_column",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\nt = [0]\nvalues = [1]\nvalue_column = \"a\"\n",
            "`play[0].value_column`: `value_column` names a column of a `csv` file",
        ),
        (
            "[[play]]\nvar = \"stim.amp\"\nt = [0]\nvalues = [1]\nvalu = 3\n",
            "unknown field `valu`",
        ),
    ];
    let wrong: Vec<String> = (cases.iter())
        .map(|(play, expected)| (error(play), expected))
        .filter(|(e, expected)| !e.contains(*expected))
        .map(|(e, expected)| format!("expected `{expected}` in:\n{e}"))
        .collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    let e = error("[[play]]\nvar = \"stim.ampp\"\nt = [0]\nvalues = [1]\n");
    assert!(e.contains("did you mean `amp`"), "{e}");
}

/// A CSV file's columns by name; a bad cell is reported with the file and its line.
#[test]
fn csv_waveforms_and_their_errors() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.toml");
    let play = "[[play]]\nvar = \"stim.amp\"\ncsv = \"w.csv\"\nt_column = \"time\"\nvalue_column = \"amp\"\n";
    std::fs::write(&model, model_text(play)).unwrap();
    std::fs::write(
        dir.path().join("w.csv"),
        "# a step\ntime,amp\n0,1\n0.05,2\n",
    )
    .unwrap();
    let mut sim = Simulation::from_model_file(&model).unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sim.traces().columns[0][..4], [1., 1., 1., 2.]);
    for (csv, expected) in [
        (
            "time,amp\n0,1\n0.05,x\n",
            "w.csv`: line 3: expected a number, got `x`",
        ),
        (
            "time,amp\n0,1\n0.05,nan\n",
            "w.csv`: line 3: expected a finite number, got `nan`",
        ),
        (
            "time,amp\n1,1\n0.5,2\n",
            "w.csv`: line 3: the times must not decrease",
        ),
        ("t,amp\n0,1\n", "w.csv`: line 1: unknown column `time`"),
        ("time,ampl\n0,1\n", "did you mean `ampl`"),
        (
            "time,amp\n",
            "w.csv`: no rows of numbers after the header (line 1): expected at least one value",
        ),
    ] {
        std::fs::write(dir.path().join("w.csv"), csv).unwrap();
        let e = match Simulation::from_model_file(&model) {
            Ok(_) => panic!("{csv:?} was accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains(expected) && e.contains("model.toml:25:7: `play[0].csv`"),
            "expected `{expected}` in:\n{e}"
        );
    }
}

/// Excel's "CSV UTF-8" starts the file with a byte-order mark, and many writers quote the cells.
#[test]
fn csv_with_a_byte_order_mark_and_quoted_cells_plays() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.toml");
    let play = "[[play]]\nvar = \"stim.amp\"\ncsv = \"w.csv\"\nvalue_column = \"amp\"\n";
    std::fs::write(&model, model_text(play)).unwrap();
    std::fs::write(
        dir.path().join("w.csv"),
        "\u{feff}\"t\",\"amp\"\r\n\"0\",\"1\"\r\n\"0.05\",\"2\"\r\n",
    )
    .unwrap();
    let mut sim = Simulation::from_model_file(&model).unwrap_or_else(|e| panic!("{e}"));
    sim.run().unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sim.traces().columns[0][..4], [1., 1., 1., 2.]);
}

/// A play into a STATE is accepted with a warning at its key, as link.toml's senses are.
#[test]
fn a_play_into_a_state_is_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let play = "[[play]]\nvar = \"soma(0.5).hh.m\"\nt = [0.1]\nvalues = [0.5]\n";
    std::fs::write(dir.path().join("model.toml"), model_text(play)).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sinew"))
        .arg("run")
        .arg(dir.path())
        .arg("--out")
        .arg(dir.path().join("out"))
        .arg("--quiet")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("warning: ")
            && stderr.contains("model.toml:24:7: `play[0].var`: `soma(0.5).hh.m` is a STATE of hh"),
        "{stderr}"
    );
}

/// A play event and a self-event due at the same time are delivered in the order they were sent,
/// as NEURON's queue does (NEURON 9.0.2 printed the `s` below): the play's event at 0.5 is sent
/// before INITIAL's net_send when it is the first, or when the first is delivered at finitialize;
/// after it when an earlier play event sends it during the run.
#[test]
fn a_play_event_and_a_net_receive_event_at_one_time_keep_the_order_they_were_sent() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("ppcopy.mod"),
        "NEURON { POINT_PROCESS PPcopy RANGE p, s }\nPARAMETER { p = 1 }\nASSIGNED { s }\n\
         INITIAL { net_send(0.5, 1) }\nNET_RECEIVE(w) { s = p }\n",
    )
    .unwrap();
    for (times, values, neuron_s) in [
        ("[0, 0.5]", "[10, 20]", 20.0),
        ("[0.2, 0.5]", "[10, 20]", 10.0),
        ("[0.5]", "[10]", 10.0),
        ("[0.4, 0.5]", "[10, 20]", 10.0),
    ] {
        let model = dir.path().join("model.toml");
        std::fs::write(
            &model,
            format!(
                "[simulation]\ntstop = 1\nmechanisms = [\".\"]\n\n[[section]]\nname = \"soma\"\n\
                 [section.insert.pas]\n\n[[point]]\nname = \"pp\"\nmechanism = \"PPcopy\"\n\
                 at = \"soma(0.5)\"\n\n[[play]]\nvar = \"pp.p\"\nt = {times}\nvalues = {values}\n"
            ),
        )
        .unwrap();
        for backend in [Backend::Jit, Backend::Interp] {
            let options = SimOptions {
                backend,
                ..SimOptions::default()
            };
            let mut sim =
                Simulation::from_model_file_with(&model, options).unwrap_or_else(|e| panic!("{e}"));
            sim.run().unwrap_or_else(|e| panic!("{e}"));
            let s = sim.get(sim.resolve("pp.s").unwrap());
            assert_eq!(s, neuron_s, "t = {times} ({backend:?})");
        }
    }
}
