//! model.toml values refused (or warned about) when the file is parsed, before any mechanism is
//! compiled: every message names the file, the line and column of the key, and the key.

use sinew::sim::model;
use std::path::{Path, PathBuf};

const BASE: &str = r#"[simulation]
tstop = 5

[[section]]
name = "soma"
L = 10
diam = 10
[section.insert.hh]
gnabar = 0.12

[[point]]
name = "stim"
mechanism = "IClamp"
at = "soma(0.5)"
params = { del = 1, dur = 1, amp = 0.2 }

[[point]]
name = "syn"
mechanism = "ExpSyn"
at = "soma(0.5)"

[[artificial]]
name = "ns"
mechanism = "NetStim"
params = { start = 1, number = 3 }

[[netcon]]
source = "ns"
target = "syn"
weight = 0.01
"#;

fn file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sim/inline.toml")
}

/// The parse error for `text` as "file:line:col: `key`: message".
fn error(text: &str) -> String {
    match model::parse(&file(), text) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => {
            let e = e.to_string();
            assert!(e.contains("inline.toml:"), "the error names the file: {e}");
            e
        }
    }
}

fn assert_error(text: &str, place: &str, words: &[&str]) {
    let e = error(text);
    assert!(e.contains(place), "expected {place:?} in: {e}");
    for w in words {
        assert!(e.contains(w), "expected {w:?} in: {e}");
    }
}

#[test]
fn the_base_model_parses() {
    model::parse(&file(), BASE).unwrap();
}

#[test]
fn non_finite_spike_and_netcon_thresholds_are_refused() {
    for bad in ["nan", "inf", "-inf"] {
        let text = format!(
            "{BASE}\n[[spikes]]\nname = \"soma\"\nsource = \"soma(0.5)\"\nthreshold = {bad}\n"
        );
        assert_error(
            &text,
            "inline.toml:35:13: `spikes[0].threshold`",
            &["finite"],
        );
        let text = BASE.replace(
            "weight = 0.01",
            &format!("weight = 0.01\nthreshold = {bad}"),
        );
        assert_error(
            &text,
            "inline.toml:31:13: `netcon[0].threshold`",
            &["finite"],
        );
    }
}

#[test]
fn non_finite_numbers_are_refused_at_their_key() {
    let cases = [
        (
            BASE.replace("weight = 0.01", "weight = nan"),
            "inline.toml:30:10: `netcon[0].weight`",
        ),
        (
            BASE.replace("weight = 0.01", "weight = [0.01, inf]"),
            "inline.toml:30:17: `netcon[0].weight[1]`",
        ),
        (
            BASE.replace("amp = 0.2", "amp = inf"),
            "inline.toml:15:36: `point[0].params.amp`",
        ),
        (
            BASE.replace("number = 3", "number = nan"),
            "inline.toml:25:32: `artificial[0].params.number`",
        ),
        (
            BASE.replace("gnabar = 0.12", "gnabar = -inf"),
            "inline.toml:9:10: `section[0].insert.hh.gnabar`",
        ),
        (
            format!("{BASE}\n[globals]\nusetable_hh = nan\n"),
            "inline.toml:33:15: `globals.usetable_hh`",
        ),
        (
            BASE.replace("tstop = 5", "tstop = 5\ncelsius = nan"),
            "inline.toml:3:11: `simulation.celsius`",
        ),
        (
            BASE.replace("tstop = 5", "tstop = 5\nv_init = inf"),
            "inline.toml:3:10: `simulation.v_init`",
        ),
        (
            format!("{BASE}\n[ions.na]\ne = nan\n"),
            "inline.toml:33:5: `ions.na.e`",
        ),
    ];
    for (text, place) in cases {
        assert_error(&text, place, &["expected a finite number"]);
    }
}

#[test]
fn ion_concentrations_and_valence() {
    let ions = |body: &str| format!("{BASE}\n[ions.na]\n{body}\n");
    assert_error(
        &ions("ci0 = -10"),
        "inline.toml:33:7: `ions.na.ci0`",
        &["≥ 0 mM", "-10"],
    );
    assert_error(&ions("co0 = -1"), "`ions.na.co0`", &["≥ 0 mM"]);
    // valence 0 is legal (an ion used only for its concentrations) but warned about, unless the
    // reversal potential is fixed
    let text = ions("valence = 0");
    let w = model::warnings(&file(), &model::parse(&file(), &text).unwrap());
    assert_eq!(w.len(), 1, "{w:?}");
    let w = w[0].clone().at_key_in(&text).to_string();
    assert!(
        w.contains("inline.toml:33:11: `ions.na.valence`") && w.contains("z = 0"),
        "{w}"
    );
    let fixed = model::parse(&file(), &ions("valence = 0\ne = 50")).unwrap();
    assert!(model::warnings(&file(), &fixed).is_empty());
    // 0 mM is legal (NEURON accepts it) but warned about
    let text = ions("ci0 = 0");
    let m = model::parse(&file(), &text).unwrap();
    let w = model::warnings(&file(), &m);
    assert_eq!(w.len(), 1, "{w:?}");
    let w = w[0].clone().at_key_in(&text).to_string();
    assert!(
        w.contains("inline.toml:33:7: `ions.na.ci0`") && w.contains("1e6"),
        "{w}"
    );
    assert!(model::warnings(&file(), &model::parse(&file(), BASE).unwrap()).is_empty());
}

#[test]
fn duplicate_spike_names_are_refused_at_the_second() {
    let spikes = "\n[[spikes]]\nname = \"soma\"\nsource = \"soma(0.5)\"\n";
    let text = format!("{BASE}{spikes}{spikes}");
    assert_error(
        &text,
        "inline.toml:37:8: `spikes[1].name`",
        &["already the name of spikes[0]"],
    );
}

#[test]
fn toml_type_errors_name_the_key() {
    assert_error(
        &BASE.replace("tstop = 5", "tstop = \"5\""),
        "inline.toml:2:9: `simulation.tstop`",
        &["expected a number, got the string \"5\""],
    );
    assert_error(
        &BASE.replace("tstop = 5", "tstop = 99999999999999999999"),
        "inline.toml:2:9: `simulation.tstop`",
        &[
            "expected a number, got the whole number 99999999999999999999",
            "too large",
        ],
    );
    assert_error(
        &BASE.replace("diam = 10", "diam = 1e3080"),
        "inline.toml:7:8: `section[0].diam`",
        &["`1e3080` is too large for a floating-point number"],
    );
    assert_error(
        &BASE.replace("amp = 0.2", "amp = true"),
        "`point[0].params.amp`",
        &[
            "expected a number, or a list of numbers",
            "got the boolean true",
        ],
    );
}

#[test]
fn nseg_out_of_range_says_the_range() {
    for n in ["0", "-3", "99999999999", "32768"] {
        assert_error(
            &BASE.replace("diam = 10", &format!("diam = 10\nnseg = {n}")),
            "inline.toml:8:8: `section[0].nseg`",
            &[&format!("expected 1 to 32767 segments, got {n}")],
        );
    }
}

#[test]
fn a_duplicate_key_says_which_and_where_the_first_is() {
    assert_error(
        &BASE.replace("L = 10", "L = 10\nL = 20"),
        "inline.toml:7:1: ",
        &["duplicate key `L`", "line 6"],
    );
    assert_error(
        &format!("{BASE}\n[simulation]\ndt = 0.1\n"),
        "inline.toml:32:2: ",
        &["duplicate table `simulation`", "line 1"],
    );
}

#[test]
fn random_ids_take_exactly_three_and_32_bit_numbers_say_the_range() {
    for (ids, n) in [("[1, 2, 3, 4]", 4), ("[1, 2]", 2), ("[]", 0)] {
        let text = BASE.replace(
            "params = { start = 1, number = 3 }",
            &format!("params = {{ start = 1, number = 3 }}\nrandom = {{ ranvar = {ids} }}"),
        );
        assert_error(
            &text,
            "inline.toml:26:21: `artificial[0].random.ranvar`",
            &[&format!(
                "expected three stream ids `[id1, id2, id3]`, got {n}"
            )],
        );
    }
    let ok = BASE.replace(
        "at = \"soma(0.5)\"\n\n[[point]]",
        "at = \"soma(0.5)\"\nrandom = { r = [1, 2, 4294967295] }\n\n[[point]]",
    );
    model::parse(&file(), &ok).unwrap();
    let text = BASE.replace(
        "params = { start = 1, number = 3 }",
        "params = { start = 1, number = 3 }\nrandom = { ranvar = [1, 4294967296, 3] }",
    );
    assert_error(
        &text,
        "`artificial[0].random.ranvar[1]`",
        &["expected a whole number from 0 to 4294967295, got 4294967296"],
    );
    for bad in ["4294967296", "-1"] {
        let text = BASE.replace(
            "tstop = 5",
            &format!("tstop = 5\nrandom123_globalindex = {bad}"),
        );
        assert_error(
            &text,
            "inline.toml:3:25: `simulation.random123_globalindex`",
            &[&format!(
                "expected a whole number from 0 to 4294967295, got {bad}"
            )],
        );
    }
}

#[test]
fn per_segment_lists_need_one_value_per_segment() {
    assert_error(
        &BASE.replace("diam = 10", "diam = [10, 8]\nnseg = 3"),
        "inline.toml:7:8: `section[0].diam`",
        &["expected one value per segment (3 for nseg = 3), got 2"],
    );
    assert_error(
        &BASE.replace("diam = 10", "diam = 10\ncm = []"),
        "inline.toml:8:6: `section[0].cm`",
        &["got 0"],
    );
}

#[test]
fn per_segment_values_are_checked_one_by_one_at_their_place() {
    assert_error(
        &BASE.replace("diam = 10", "diam = [10, 0, 8]\nnseg = 3"),
        "inline.toml:7:13: `section[0].diam[1]`",
        &["expected a positive diameter in µm, got 0"],
    );
    assert_error(
        &BASE.replace("diam = 10", "diam = 10\nnseg = 2\ncm = [1, -1]"),
        "inline.toml:9:10: `section[0].cm[1]`",
        &["expected a finite capacitance ≥ 0 µF/cm², got -1"],
    );
    assert_error(
        &BASE.replace("gnabar = 0.12", "gnabar = [nan]"),
        "inline.toml:9:11: `section[0].insert.hh.gnabar[0]`",
        &["expected a finite number"],
    );
    assert_error(
        &BASE.replace("gnabar = 0.12", "gnabar = [0.12, \"x\"]"),
        "`section[0].insert.hh.gnabar",
        &["expected a number", "got the string \"x\""],
    );
    assert_error(
        &BASE.replace("gnabar = 0.12", "gnabar = \"x\""),
        "inline.toml:9:10: `section[0].insert.hh.gnabar`",
        &["got the string \"x\"", "a number, or a list of numbers"],
    );
}

#[test]
fn per_segment_lists_reach_each_segment() {
    let text = BASE.replace(
        "diam = 10\n[section.insert.hh]\ngnabar = 0.12",
        "diam = [10, 8, 6]\nnseg = 3\ncm = [1, 2, 3]\n[section.insert.hh]\ngnabar = [0.12, 0.1, 0.08]\ngl = 3e-4",
    );
    let m = model::parse(&file(), &text).unwrap();
    let s = &m.sections[0];
    let each = |v: &model::NumberOrList| v.per_segment(3).unwrap();
    assert_eq!(each(s.diam.as_ref().unwrap()), [10.0, 8.0, 6.0]);
    assert_eq!(each(&s.cm), [1.0, 2.0, 3.0]);
    assert_eq!(each(&s.insert["hh"]["gnabar"]), [0.12, 0.1, 0.08]);
    assert_eq!(each(&s.insert["hh"]["gl"]), [3e-4; 3]);
}

#[test]
fn pt3d_points_are_checked_at_their_place() {
    let with = |points: &str| BASE.replace("L = 10\ndiam = 10", &format!("pt3d = {points}"));
    assert_error(
        &with("[[0, 0, 0, 2], [10, 0, 0]]"),
        "inline.toml:6:23: `section[0].pt3d[1]`",
        &["expected [x, y, z, diam] (µm), got 3 numbers"],
    );
    assert_error(
        &with("[[0, 0, 0, 2], [10, 0, 0, -1]]"),
        "`section[0].pt3d[1]`",
        &["expected a diameter ≥ 0 µm, got -1"],
    );
    assert_error(
        &with("[[0, 0, 0, 2], [0, 0, 0, 3]]"),
        "`section[0].pt3d`",
        &["all at one place"],
    );
    assert_error(
        &with("[[0, 0, 0, 2]]"),
        "`section[0].pt3d`",
        &["at least two 3-D points"],
    );
    assert_error(
        &with("[[0, 0, 0, 2], [0, nan, 0, 3]]"),
        "`section[0].pt3d[1]`",
        &["expected finite numbers, got NaN"],
    );
    assert_error(
        &BASE.replace(
            "diam = 10",
            "diam = 10\npt3d = [[0, 0, 0, 2], [10, 0, 0, 2]]",
        ),
        "inline.toml:6:5: `section[0].L`",
        &["takes its length from the 3-D points; remove `L`"],
    );
    assert_error(
        &BASE.replace("L = 10\n", "pt3d = [[0, 0, 0, 2], [10, 0, 0, 2]]\n"),
        "inline.toml:7:8: `section[0].diam`",
        &["takes its diameters from the 3-D points; remove `diam`"],
    );
    // NEURON keeps the points in single precision: what they become is checked
    assert_error(
        &with("[[1, 0, 0, 2], [1.00000001, 0, 0, 2]]"),
        "`section[0].pt3d`",
        &["all at one place (in single precision"],
    );
    assert_error(
        &with("[[-3e38, 0, 0, 2], [3e38, 0, 0, 2]]"),
        "`section[0].pt3d`",
        &["too far apart for single precision"],
    );
    // `pt3d` beside a bad `diam` list says to remove the list, not to fix it
    assert_error(
        &with("[[0, 0, 0, 2], [1, 0, 0, 2]]").replace("pt3d", "diam = [1, 2]\npt3d"),
        "`section[0].diam`",
        &["remove `diam`"],
    );
    assert_error(
        &with("[[0, 0, 0, 2], [1e39, 0, 0, 2]]"),
        "`section[0].pt3d[1]`",
        &["beyond single precision"],
    );
    // a diameter of 0 is a tip (NEURON's frustum to a point), but a segment needs membrane
    let m = model::parse(
        &file(),
        &with("[[0, 0, 0, 0], [5, 0, 0, 0], [10, 0, 0, 2]]"),
    )
    .unwrap();
    let m = m.sections[0].clone();
    assert!(
        m.segments().is_ok(),
        "one segment over 0 … 10 µm has membrane"
    );
    let mut two = m.clone();
    two.nseg = 2;
    let (key, why) = two.segments().unwrap_err();
    assert_eq!(key, "pt3d");
    assert!(
        why.contains("segment 1 of 2 (x = 0.25) has no membrane"),
        "{why}"
    );
    two.pt3d = Some(vec![vec![0.0, 0.0, 0.0, 1.0], vec![10.0, 0.0, 0.0, 0.0]]);
    assert!(two.segments().is_ok());
    let m = model::parse(&file(), &with("[[0, 0, 0, 2], [3, 4, 0, 2]]")).unwrap();
    let segments = m.sections[0].segments().unwrap();
    assert_eq!(segments.length, 5.0);
    assert_eq!(segments.diam, [2.0]);
}

#[test]
fn section_names_may_carry_an_index_as_neuron_arrays_do() {
    let named = |name: &str| BASE.replace("name = \"soma\"", &format!("name = \"{name}\""));
    let text = named("soma[0]").replace("soma(0.5)", "soma[0](0.5)");
    assert!(model::parse(&file(), &text).is_ok());
    for bad in [
        "soma[]",
        "soma[03]",
        "soma[x]",
        "soma[0]x",
        "soma[-1]",
        "[0]",
        "soma.dend[0]",
    ] {
        assert_error(
            &named(bad),
            "inline.toml:5:8: `section[0].name`",
            &["is not a valid name", "`dend[3]`"],
        );
    }
    // other names stay identifiers
    assert_error(
        &BASE.replace("name = \"stim\"", "name = \"stim[0]\""),
        "`point[0].name`",
        &["is not a valid name"],
    );
}
