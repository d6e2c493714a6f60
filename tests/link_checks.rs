//! The checks of link.toml that refuse (or warn about) mistakes before a run: each error names the
//! file, the line and column and what was expected. The models are small: one hh neuron, one
//! section with a probe mechanism (PARAMETERs a, b and an ASSIGNED `out` its BREAKPOINT sets) and
//! a one-joint arm.

use sinew::body::cosim::{self, RunOptions};
use sinew::body::link::{Link, LinkFile};
use sinew::sim::{Simulation, VarRef};
use std::path::{Path, PathBuf};

const MODEL: &str = r#"[simulation]
tstop = 5
dt = 0.025
mechanisms = ["."]

[[section]]
name = "n1"
[section.insert.hh]

[[section]]
name = "pr"
[section.insert.probe]

[[point]]
name = "stim"
mechanism = "IClamp"
at = "n1(0.5)"
params = { del = 0, dur = 5, amp = 10 }

[[record]]
name = "v"
var = "n1(0.5).v"
"#;

const PROBE: &str = "NEURON {
  SUFFIX probe
  RANGE a, b, out
}
PARAMETER {
  a = 0
  b = 0
}
ASSIGNED { out }
BREAKPOINT { out = a + b }
";

const ARM: &str = r#"<mujoco model="arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2.5e-5" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.01" mass="1"/>
      <site name="hand" pos="0 0 -0.3"/>
    </body>
  </worldbody>
  <tendon>
    <fixed name="fix">
      <joint joint="shoulder" coef="1"/>
    </fixed>
  </tendon>
  <actuator>
    <motor name="m" joint="shoulder" ctrlrange="-1 1"/>
    <motor name="free" joint="shoulder"/>
  </actuator>
  <sensor>
    <jointpos name="s_sh" joint="shoulder"/>
    <framepos name="s_hand" objtype="site" objname="hand"/>
  </sensor>
</mujoco>
"#;

/// A model folder with `link` as its link.toml (and `model` as its model.toml).
fn folder(model: &str, link: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [
        ("model.toml", model),
        ("probe.mod", PROBE),
        ("arm.xml", ARM),
        ("link.toml", link),
    ] {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    dir
}

fn neural(dir: &Path) -> Simulation {
    Simulation::from_model_file(&dir.join("model.toml")).unwrap()
}

fn opts() -> RunOptions {
    RunOptions {
        quiet: true,
        tstop: Some(1.0),
        ..RunOptions::default()
    }
}

/// The linked run of the model folder `dir` (model.toml, link.toml and what they name).
fn run_in(dir: &Path) -> Result<cosim::CosimResult, String> {
    let mut sim = neural(dir);
    let (model, link) = (dir.join("model.toml"), dir.join("link.toml"));
    cosim::run_linked_with(&mut sim, &model, &link, None, &opts()).map_err(|e| e.to_string())
}

/// The error of a run of `link` with the default model, with the folder's path cut to `DIR`.
fn run_err_with(model: &str, link: &str) -> String {
    let dir = folder(model, link);
    let e = run_in(dir.path())
        .err()
        .unwrap_or_else(|| "(no error)".to_string());
    e.replace(&dir.path().display().to_string(), "DIR")
}

fn run_err(link: &str) -> String {
    run_err_with(MODEL, link)
}

/// The resolved link (its warnings, …) of `link` with the default model.
fn resolved(link: &str) -> (tempfile::TempDir, Link<VarRef>) {
    let dir = folder(MODEL, link);
    let sim = neural(dir.path());
    let parsed = LinkFile::load(&dir.path().join("link.toml")).unwrap();
    let mut body = parsed.load_body().unwrap();
    let link = parsed.resolve(&mut body, &sim).unwrap();
    (dir, link)
}

/// The outcome of resolving `link` with the default model and `arm` as arm.xml: the warnings, or
/// the error.
fn resolved_with_arm(link: &str, arm: &str) -> Result<Vec<String>, String> {
    let dir = folder(MODEL, link);
    std::fs::write(dir.path().join("arm.xml"), arm).unwrap();
    let sim = neural(dir.path());
    let parsed = LinkFile::load(&dir.path().join("link.toml")).unwrap();
    let mut body = parsed.load_body().unwrap();
    match parsed.resolve(&mut body, &sim) {
        Ok(link) => Ok(link.warnings),
        Err(e) => Err(e
            .to_string()
            .replace(&dir.path().display().to_string(), "DIR")),
    }
}

/// The error of parsing `text` alone (the checks that need neither body nor model).
fn parse_err(text: &str) -> String {
    match LinkFile::parse(text, Path::new("link.toml")) {
        Err(e) => e.to_string(),
        Ok(_) => "(no error)".to_string(),
    }
}

const HEAD: &str = "mjcf = \"arm.xml\"\n";

#[test]
fn a_derived_pull_column_may_not_take_an_existing_name() {
    let analysis = "[analysis]\n[[analysis.muscle]]\nname = \"m\"\nforce = \"v\"\nscale = 2\n";
    // a link record
    let link = format!("{HEAD}[[record]]\nname = \"m_pull\"\njoint = \"shoulder\"\n{analysis}");
    let e = run_err(&link);
    assert!(
        e.starts_with("DIR/link.toml:7:8: [[analysis.muscle]] #1 (`m`)"),
        "{e}"
    );
    assert!(
        e.contains("`m_pull`") && e.contains("exists already"),
        "{e}"
    );
    // a model record
    let model = format!("{MODEL}[[record]]\nname = \"m_pull\"\nvar = \"pr(0.5).probe.a\"\n");
    let link = format!("{HEAD}[[record]]\nname = \"sh\"\njoint = \"shoulder\"\n{analysis}");
    let e = run_err_with(&model, &link);
    assert!(e.starts_with("DIR/link.toml:7:8:"), "{e}");
    // without a scale there is no derived column, so no clash
    let link = format!(
        "{HEAD}[[record]]\nname = \"m_pull\"\njoint = \"shoulder\"\n[analysis]\n[[analysis.muscle]]\nname = \"m\"\nforce = \"v\"\n"
    );
    assert_eq!(run_err(&link), "(no error)");
}

#[test]
fn analysis_names_are_given_once() {
    let neurons = format!(
        "{HEAD}[analysis]\n[[analysis.neuron]]\nname = \"mn\"\ntrace = \"v\"\n[[analysis.neuron]]\nname = \"mn\"\ntrace = \"w\"\n"
    );
    let e = parse_err(&neurons);
    assert!(
        e.starts_with(
            "link.toml:7:8: [[analysis.neuron]] #2: `mn` is already named by [[analysis.neuron]] #1"
        ),
        "{e}"
    );
    let muscles = format!(
        "{HEAD}[analysis]\n[[analysis.muscle]]\nname = \"b\"\nforce = \"F\"\n[[analysis.muscle]]\nname = \"b\"\nforce = \"G\"\n"
    );
    assert!(parse_err(&muscles).starts_with("link.toml:7:8: [[analysis.muscle]] #2"));
    let joints = format!(
        "{HEAD}[analysis]\n[[analysis.joint]]\nname = \"sh\"\ntrace = \"a\"\n[[analysis.joint]]\nname = \"sh\"\ntrace = \"b\"\n"
    );
    assert!(parse_err(&joints).starts_with("link.toml:7:8: [[analysis.joint]] #2"));
    let ranges = format!("{HEAD}[analysis]\nranges = [\"a\", \"b\", \"a\"]\n");
    let e = parse_err(&ranges);
    assert!(
        e.starts_with("link.toml:3:21: [analysis] ranges: `a` is already named by entry 1"),
        "{e}"
    );
}

#[test]
fn two_senses_may_not_write_one_variable() {
    let link = format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = \"pr(0.5).probe.a\"\n[[sense]]\ntendon = \"fix\"\nto = \"pr(0.5).probe.a\"\n"
    );
    let e = run_err(&link);
    assert_eq!(
        e,
        "DIR/link.toml:7:6: sense #2: `pr(0.5).probe.a` is already written by sense #1; a variable holds one sensed value (add the two quantities in a mechanism if both should act)"
    );
    // the same variable under NEURON's other spelling
    let link = format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = \"pr(0.5).probe.a\"\n[[sense]]\ntendon = \"fix\"\nto = [\"pr(0.5).probe.b\", \"pr(0.5).a_probe\"]\n"
    );
    let e = run_err(&link);
    assert!(
        e.contains("`pr(0.5).a_probe` is already written by sense #1 (as `pr(0.5).probe.a`)"),
        "{e}"
    );
    // different variables are fine
    let link = format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = \"pr(0.5).probe.a\"\n[[sense]]\ntendon = \"fix\"\nto = \"pr(0.5).probe.b\"\n"
    );
    assert_eq!(run_err(&link), "(no error)");
}

#[test]
fn clamp_takes_exactly_two_finite_numbers() {
    let drive = format!("{HEAD}[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\n");
    let e = parse_err(&format!("{drive}clamp = [0, 1, 2]\n"));
    assert_eq!(
        e,
        "link.toml:5:9: drive #1: clamp = [lo, hi] takes exactly two numbers, got 3"
    );
    assert!(parse_err(&format!("{drive}clamp = [0]\n")).contains("got 1"));
    let e = parse_err(&format!("{drive}clamp = [0, inf]\n"));
    assert!(
        e.starts_with("link.toml:5:9: drive #1: clamp = [lo, hi] needs two finite numbers"),
        "{e}"
    );
    assert_eq!(parse_err(&format!("{drive}clamp = [0, 1]\n")), "(no error)");
}

#[test]
fn numbers_must_be_finite() {
    let drive = format!("{HEAD}[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\n");
    assert_eq!(
        parse_err(&format!("{drive}scale = nan\n")),
        "link.toml:5:9: drive #1: `scale` must be a finite number, not NaN"
    );
    assert_eq!(
        parse_err(&format!("{drive}offset = -inf\n")),
        "link.toml:5:10: drive #1: `offset` must be a finite number, not -inf"
    );
    assert!(
        parse_err(&format!("{drive}sign = nan\n"))
            .starts_with("link.toml:5:8: drive #1: sign must be 1 or -1")
    );
    let sense = format!("{HEAD}[[sense]]\njoint = \"shoulder\"\nto = \"pr(0.5).probe.a\"\n");
    assert_eq!(
        parse_err(&format!("{sense}scale = inf\n")),
        "link.toml:5:9: sense #1: `scale` must be a finite number, not inf"
    );
    let record = format!("{HEAD}[[record]]\nname = \"q\"\njoint = \"shoulder\"\n");
    assert_eq!(
        parse_err(&format!("{record}offset = nan\n")),
        "link.toml:5:10: record #1 (`q`): `offset` must be a finite number, not NaN"
    );
    let e = parse_err(&format!("{HEAD}[analysis]\nspike_level = nan\n"));
    assert!(
        e.starts_with("link.toml:3:15: [analysis] spike_level must be a finite number"),
        "{e}"
    );
    let e = parse_err(&format!(
        "{HEAD}[analysis]\n[[analysis.muscle]]\nname = \"b\"\nforce = \"F\"\nscale = inf\n"
    ));
    assert!(
        e.starts_with(
            "link.toml:6:9: [[analysis.muscle]] #1: scale must be a finite number other than 0"
        ),
        "{e}"
    );
    let e = parse_err(&format!(
        "{HEAD}[analysis]\n[analysis.cycle]\nneuron = \"a\"\nafter_ms = inf\n"
    ));
    assert!(
        e.starts_with("link.toml:5:12: [analysis.cycle] after_ms must be a finite number"),
        "{e}"
    );
}

#[test]
fn analysis_start_is_not_negative() {
    assert_eq!(
        parse_err(&format!("{HEAD}[analysis]\nstart_ms = -5\n")),
        "link.toml:3:12: [analysis] start_ms must be 0 or more (ms from the run's start), not -5"
    );
    assert_eq!(
        parse_err(&format!("{HEAD}[analysis]\nstart_ms = 0\n")),
        "(no error)"
    );
}

#[test]
fn file_level_mistakes_have_a_place() {
    let rest = "[[record]]\nname = \"sh\"\njoint = \"shoulder\"\n";
    let e = run_err(&format!("mjcf = \"nope.xml\"\n{rest}"));
    assert!(
        e.starts_with("DIR/link.toml:1:8: mjcf = \"nope.xml\": no such file DIR/nope.xml"),
        "{e}"
    );
    let e = run_err(&format!("mjcf = \".\"\n{rest}"));
    assert!(
        e.starts_with("DIR/link.toml:1:8: mjcf = \".\": DIR is a folder"),
        "{e}"
    );
    // a file MuJoCo refuses
    let e = run_err(&format!("mjcf = \"model.toml\"\n{rest}"));
    assert!(
        e.starts_with("DIR/link.toml:1:8: mjcf = \"model.toml\": cannot load"),
        "{e}"
    );
    // no source: the [[sense]] table
    let e = run_err(&format!("{HEAD}\n[[sense]]\nto = \"pr(0.5).probe.a\"\n"));
    assert_eq!(
        e,
        "DIR/link.toml:3:1: sense #1: give one of `tendon`, `joint`, `actuator` or `sensor` (the body quantity it reads)"
    );
    let e = run_err(&format!("{HEAD}[[record]]\nname = \"q\"\n"));
    assert!(
        e.starts_with("DIR/link.toml:2:1: record #1 (`q`): give one of"),
        "{e}"
    );
    // a default body record (no [[record]]) named like a model.toml record: at the model's record
    let model = format!("{MODEL}\n[[record]]\nname = \"shoulder\"\nvar = \"pr(0.5).probe.a\"\n");
    let e = run_err_with(&model, HEAD);
    assert!(
        e.starts_with("DIR/model.toml:25:8: [[record]] `shoulder` of the neural model has the name of a body recording: DIR/link.toml has no [[record]], so the run records every joint of DIR/arm.xml"),
        "{e}"
    );
    let model = format!("{MODEL}\n[[record]]\nname = \"m_ctrl\"\nvar = \"pr(0.5).probe.a\"\n");
    let e = run_err_with(
        &model,
        &format!("{HEAD}[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\n"),
    );
    assert!(
        e.starts_with("DIR/model.toml:25:8: [[record]] `m_ctrl`"),
        "{e}"
    );
}

#[test]
fn a_sensor_reads_its_value() {
    let sense =
        format!("{HEAD}[[sense]]\nsensor = \"s_hand\"\nindex = 2\nto = \"pr(0.5).probe.a\"\n");
    assert_eq!(
        run_err(&format!("{sense}quantity = \"value\"\n")),
        "(no error)"
    );
    assert_eq!(run_err(&sense), "(no error)");
    let e = run_err(&format!("{sense}quantity = \"force\"\n"));
    assert_eq!(
        e,
        "DIR/link.toml:6:12: sense #1: a sensor has no quantity `force`; use `value`"
    );
}

#[test]
fn index_is_only_for_a_sensor() {
    for (key, name) in [("tendon", "fix"), ("joint", "shoulder"), ("actuator", "m")] {
        let link =
            format!("{HEAD}[[sense]]\n{key} = \"{name}\"\nindex = 1\nto = \"pr(0.5).probe.a\"\n");
        let e = run_err(&link);
        let noun = if key == "actuator" {
            "an actuator"
        } else {
            &format!("a {key}")
        };
        assert_eq!(
            e,
            format!(
                "DIR/link.toml:4:9: sense #1: `index` picks one value of a multi-dimensional sensor; {noun} has one value (remove `index`)"
            )
        );
    }
    let e = run_err(&format!(
        "{HEAD}[[record]]\nname = \"q\"\njoint = \"shoulder\"\nindex = 0\n"
    ));
    assert!(
        e.starts_with("DIR/link.toml:5:9: record #1 (`q`): `index`"),
        "{e}"
    );
}

#[test]
fn a_sense_may_not_write_an_ion_current() {
    let e = run_err(&format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = \"n1(0.5).ina\"\n"
    ));
    assert!(
        e.starts_with("DIR/link.toml:4:6: sense #1: `n1(0.5).ina` is the total na current there, which the simulator sums afresh from the mechanisms that write ina every step"),
        "{e}"
    );
}

#[test]
fn a_sense_into_an_assigned_variable_the_breakpoint_sets_is_warned_about() {
    let (dir, link) = resolved(&format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = \"pr(0.5).probe.out\"\n"
    ));
    let file = dir.path().join("link.toml").display().to_string();
    assert_eq!(
        link.warnings,
        [format!(
            "{file}:4:6: warning: sense #1: `pr(0.5).probe.out` is assigned by probe's BREAKPOINT (or a block it SOLVEs) every step, so the sensed value is overwritten within each step (only statements that run before that assignment see it); sense into a PARAMETER (declared RANGE) instead"
        )]
    );
    // hh's gnabar is a PARAMETER hh only reads: no warning; its m, a STATE cnexp integrates, and
    // its gna (ASSIGNED, set in BREAKPOINT) are warned about, as is a membrane potential
    let (_dir, link) = resolved(&format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = [\"n1(0.5).hh.gnabar\", \"pr(0.5).probe.a\"]\n"
    ));
    assert!(link.warnings.is_empty(), "{:?}", link.warnings);
    let (_dir, link) = resolved(&format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = [\"n1(0.5).hh.m\", \"n1(0.5).v\"]\n"
    ));
    assert_eq!(link.warnings.len(), 2, "{:?}", link.warnings);
    assert!(
        link.warnings[0]
            .contains("`n1(0.5).hh.m` is a STATE of hh, which integrates it every step")
            && link.warnings[1].contains("`n1(0.5).v`"),
        "{:?}",
        link.warnings
    );
    let (_dir, link) = resolved(&format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = \"n1(0.5).hh.gna\"\n"
    ));
    assert_eq!(link.warnings.len(), 1, "{:?}", link.warnings);
    assert!(
        link.warnings[0].contains("assigned by hh's"),
        "{:?}",
        link.warnings
    );
}

#[test]
fn an_actuators_ctrl_is_recorded_as_mujoco_clips_it() {
    // v is about -65 mV at rest and rises when the neuron fires: scale it to controls beyond ±1
    let link = format!(
        "{HEAD}[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\nscale = 0.05\n[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"free\"\nscale = 0.05\n[[record]]\nname = \"m_used\"\nactuator = \"m\"\nquantity = \"ctrl\"\n[[record]]\nname = \"free_used\"\nactuator = \"free\"\nquantity = \"ctrl\"\n[[record]]\nname = \"m_force\"\nactuator = \"m\"\n"
    );
    let dir = folder(MODEL, &link);
    let r = run_in(dir.path()).unwrap();
    let col = |n: &str| r.traces.column(n).unwrap().to_vec();
    let (v, used, free, force) = (col("v"), col("m_used"), col("free_used"), col("m_force"));
    assert!(free.iter().any(|&c| c < -1.0), "{free:?}");
    // the sample after step i shows the control of step i: the drive's value from v before it
    for i in 1..v.len() {
        let want = 0.05 * v[i - 1];
        assert_eq!(free[i], want, "step {i}");
        assert_eq!(used[i], want.clamp(-1.0, 1.0), "step {i}");
        // a motor's force is its (clipped) control: what MuJoCo acted with
        assert_eq!(force[i], used[i], "step {i}");
    }
    // a model that turns MuJoCo's clipping off acts with the control as written: so is the record
    std::fs::write(
        dir.path().join("arm.xml"),
        ARM.replace(
            r#"gravity="0 0 -9.81"/>"#,
            r#"gravity="0 0 -9.81"><flag clampctrl="disable"/></option>"#,
        ),
    )
    .unwrap();
    let r = run_in(dir.path()).unwrap();
    let col = |n: &str| r.traces.column(n).unwrap().to_vec();
    let (used, free, force) = (col("m_used"), col("free_used"), col("m_force"));
    assert!(used.iter().any(|&c| c < -1.0), "{used:?}");
    assert_eq!(used, free);
    assert_eq!(force[1..], used[1..]);
    // "an actuator", and ctrl is for records only
    let e = run_err(&format!(
        "{HEAD}[[record]]\nname = \"q\"\nactuator = \"m\"\nquantity = \"ctlr\"\n"
    ));
    assert_eq!(
        e,
        "DIR/link.toml:5:12: record #1 (`q`): an actuator has no quantity `ctlr`; did you mean `ctrl`? (use `force` or `ctrl`)"
    );
    let e = run_err(&format!(
        "{HEAD}[[sense]]\nactuator = \"m\"\nquantity = \"ctrl\"\nto = \"pr(0.5).probe.a\"\n"
    ));
    assert!(
        e.starts_with("DIR/link.toml:4:12: sense #1: a sense cannot read an actuator's `ctrl`"),
        "{e}"
    );
}

#[test]
fn a_clamp_wider_than_the_ctrlrange_is_warned_about() {
    let drive = format!("{HEAD}[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\n");
    let (dir, link) = resolved(&format!("{drive}clamp = [-2, 0.5]\n"));
    let file = dir.path().join("link.toml").display().to_string();
    let mjcf: PathBuf = dir.path().join("arm.xml");
    assert_eq!(
        link.warnings,
        [format!(
            "{file}:5:9: warning: drive #1: clamp = [-2, 0.5] is wider than actuator `m`'s ctrlrange [-1, 1] in {} (ctrllimited): MuJoCo clips the control to [-1, 1] before it acts, so controls beyond it act as the range's ends",
            mjcf.display()
        )]
    );
    let (_dir, link) = resolved(&format!("{drive}clamp = [-1, 0.5]\n"));
    assert!(link.warnings.is_empty());
    // an actuator without a ctrlrange takes any clamp
    let (_dir, link) = resolved(&format!(
        "{HEAD}[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"free\"\nclamp = [-9, 9]\n"
    ));
    assert!(link.warnings.is_empty());
}

#[test]
fn no_clamp_warning_where_mujoco_does_not_clip() {
    let drive =
        format!("{HEAD}[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\nclamp = [-2, 0.5]\n");
    let unclipped = ARM.replace(
        r#"gravity="0 0 -9.81"/>"#,
        r#"gravity="0 0 -9.81"><flag clampctrl="disable"/></option>"#,
    );
    assert_eq!(resolved_with_arm(&drive, &unclipped), Ok(Vec::new()));
}

#[test]
fn a_ctrl_record_of_an_actuator_with_a_delay_is_refused() {
    let delayed = ARM.replace(
        r#"<motor name="m" joint="shoulder" ctrlrange="-1 1"/>"#,
        r#"<motor name="m" joint="shoulder" ctrlrange="-1 1" delay="0.001" nsample="4"/>"#,
    );
    let record = format!("{HEAD}[[record]]\nname = \"q\"\nactuator = \"m\"\nquantity = \"ctrl\"\n");
    assert_eq!(
        resolved_with_arm(&record, &delayed),
        Err("DIR/link.toml:4:12: record #1 (`q`): actuator `m` has a delay, so MuJoCo acts with an earlier control than the one in its `ctrl`; record its `force` (what it acted with) instead".to_string())
    );
    // its force may be recorded
    let force = format!("{HEAD}[[record]]\nname = \"q\"\nactuator = \"m\"\n");
    assert_eq!(resolved_with_arm(&force, &delayed), Ok(Vec::new()));
}

#[test]
fn default_body_records_may_not_share_a_name() {
    // a joint named like a driven actuator's default `<actuator>_ctrl` column
    let arm = ARM
        .replace(r#"<joint name="shoulder""#, r#"<joint name="m_ctrl""#)
        .replace(r#"joint="shoulder""#, r#"joint="m_ctrl""#);
    let dir = folder(
        MODEL,
        &format!("{HEAD}[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\n"),
    );
    std::fs::write(dir.path().join("arm.xml"), arm).unwrap();
    let e = run_in(dir.path()).err().unwrap_or_default();
    assert!(
        e.contains("has no [[record]]") && e.contains("two of them would be named `m_ctrl`"),
        "{e}"
    );
}

#[test]
fn tables_with_the_wrong_brackets_say_which_to_write() {
    let drive = "[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\n";
    assert_eq!(
        parse_err(&format!("{HEAD}{drive}[[analysis]]\nspike_level = 0\n")),
        "link.toml:5:1: `analysis` is a table: write `[analysis]`, not `[[analysis]]`"
    );
    assert_eq!(
        parse_err(&format!(
            "{HEAD}{drive}[analysis]\nspike_level = 0\n[analysis.neuron]\nname = \"n1\"\ntrace = \"v\"\n"
        )),
        "link.toml:7:1: `analysis.neuron` is a list of tables: write `[[analysis.neuron]]` (once per entry), not `[analysis.neuron]`"
    );
    assert_eq!(
        parse_err(&format!(
            "{HEAD}[drive]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\n"
        )),
        "link.toml:2:1: `drive` is a list of tables: write `[[drive]]` (once per entry), not `[drive]`"
    );
    assert_eq!(
        parse_err(&format!("{HEAD}[[coupling]]\nmujoco_every = 1\n")),
        "link.toml:2:1: `coupling` is a table: write `[coupling]`, not `[[coupling]]`"
    );
}

#[test]
fn type_errors_name_the_entry_and_what_is_expected() {
    let drive = "[[drive]]\nfrom = \"n1(0.5).v\"\nactuator = \"m\"\n";
    assert_eq!(
        parse_err(&format!("{HEAD}{drive}clamp = \"0..30\"\n")),
        "link.toml:5:9: drive #1, `clamp`: expected a list of two numbers `[lo, hi]`, got the string \"0..30\""
    );
    assert_eq!(
        parse_err(&format!("{HEAD}{drive}scale = \"0.2\"\n")),
        "link.toml:5:9: drive #1, `scale`: expected a number, got the string \"0.2\""
    );
    assert_eq!(
        parse_err(&format!("{HEAD}{drive}[[drive]]\nactuator = \"free\"\n")),
        "link.toml:5:1: drive #2: missing field `from`"
    );
    for bad in ["1.5", "-1"] {
        let e = parse_err(&format!("{HEAD}[coupling]\nmujoco_every = {bad}\n"));
        assert!(
            e.starts_with("link.toml:3:16: `coupling.mujoco_every`: expected a whole number ≥ 1"),
            "{e}"
        );
    }
    let e = parse_err(&format!("{HEAD}[coupling]\nthreads = 1.5\n"));
    assert!(e.contains("`coupling.threads`: expected 1 or 2"), "{e}");
}

#[test]
fn a_variable_listed_twice_in_one_sense_is_refused() {
    let e = run_err(&format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = [\"pr(0.5).probe.a\", \"pr(0.5).probe.a\"]\n"
    ));
    assert_eq!(
        e,
        "DIR/link.toml:4:6: sense #1: `pr(0.5).probe.a` is listed twice in `to`; name each variable once"
    );
}

#[test]
fn a_sense_into_a_state_solved_in_a_newton_loop_is_warned_about() {
    let model = format!("{MODEL}\n[[section]]\nname = \"d\"\n[section.insert.decay]\n");
    let link = format!(
        "{HEAD}[[sense]]\njoint = \"shoulder\"\nto = [\"d(0.5).decay.x\", \"d(0.5).decay.k\"]\n"
    );
    let dir = folder(&model, &link);
    let decay = "NEURON { SUFFIX decay RANGE k }\nPARAMETER { k = 1 }\nSTATE { x }\nINITIAL { x = 1 }\nBREAKPOINT { SOLVE d METHOD derivimplicit }\nDERIVATIVE d { x' = -k*x*x }\n";
    std::fs::write(dir.path().join("decay.mod"), decay).unwrap();
    let sim = neural(dir.path());
    let parsed = LinkFile::load(&dir.path().join("link.toml")).unwrap();
    let mut body = parsed.load_body().unwrap();
    let link = parsed.resolve(&mut body, &sim).unwrap();
    // x (integrated inside derivimplicit's Newton loop) is warned about, k (read only) is not
    assert_eq!(link.warnings.len(), 1, "{:?}", link.warnings);
    assert!(
        link.warnings[0]
            .contains("`d(0.5).decay.x` is a STATE of decay, which integrates it every step"),
        "{:?}",
        link.warnings
    );
}

#[test]
fn a_sense_into_a_played_variable_is_refused() {
    let model = format!("{MODEL}\n[[play]]\nvar = \"stim.amp\"\nt = [0, 1]\nvalues = [1, 2]\n");
    let link = format!("{HEAD}[[sense]]\njoint = \"shoulder\"\nto = \"stim.amp\"\n");
    let dir = folder(&model, &link);
    let sim = neural(dir.path());
    let parsed = LinkFile::load(&dir.path().join("link.toml")).unwrap();
    let mut body = parsed.load_body().unwrap();
    let e = match parsed.resolve(&mut body, &sim) {
        Ok(_) => panic!("a sense into a played variable was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("sense #1: `stim.amp` is played by play[0] of the model file"),
        "{e}"
    );
}
