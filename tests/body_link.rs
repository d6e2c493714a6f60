//! link.toml parsing and resolution (errors snapshotted) and the coupling loop, against a fake
//! neural side whose behaviour is known exactly.

use sinew::body::cosim::{self, NeuralSide, RunOptions};
use sinew::body::link::LinkFile;
use sinew::body::mujoco::Body;
use std::path::Path;

/// A fake neural model: variables by name; each step, `F1`/`F2` become a known function of the step
/// count, and it logs the value of `L1` it saw at each step.
struct Fake {
    names: Vec<&'static str>,
    values: Vec<f64>,
    steps: u64,
    dt: f64,
    tstop: f64,
    seen_l1: Vec<f64>,
    /// The value of the flexor's `L` at each step.
    seen_flx: Vec<f64>,
    sets_of_l1: u64,
    /// `step` fails when it would make this step.
    fail_at: Option<u64>,
    /// Before these steps, writing L1 takes 2 ms: outside the steps, so to the loop it looks like
    /// a thread that lost its CPU (a slow step would be real work, not a stall).
    slow_steps: std::ops::Range<u64>,
    /// Its trace is sampled every this many steps (a record_interval).
    record_every: u64,
}

impl Fake {
    fn new(dt: f64, tstop: f64) -> Fake {
        Fake {
            names: vec![
                "ext.F",
                "flx.F",
                "ext(0.5).yt.L",
                "ext(0.5).sr.L",
                "flx(0.5).yt.L",
                "ext(0.5).sr.x",
                "ext(0.5).v",
                "ext(0.5).sr.p",
            ],
            values: vec![0.0; 8],
            steps: 0,
            dt,
            tstop,
            seen_l1: Vec::new(),
            seen_flx: Vec::new(),
            sets_of_l1: 0,
            fail_at: None,
            slow_steps: 0..0,
            record_every: 1,
        }
    }
    fn force(step: u64) -> f64 {
        0.01 * (step as f64 * 0.37).sin().abs()
    }
}

// SAFETY: the fake keeps the default `address` (None): nothing to uphold.
unsafe impl NeuralSide for Fake {
    type Var = usize;
    fn resolve(&self, name: &str) -> Result<usize, String> {
        self.names
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| format!("no variable `{name}` in the model"))
    }
    fn known_variables(&self) -> Vec<String> {
        self.names.iter().map(|s| s.to_string()).collect()
    }
    fn get(&self, v: usize) -> f64 {
        self.values[v]
    }
    fn set(&mut self, v: usize, x: f64) {
        if v == 2 {
            self.sets_of_l1 += 1;
            if self.slow_steps.contains(&self.steps) {
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
        }
        self.values[v] = x;
    }
    fn initialize(&mut self) -> Result<(), String> {
        self.steps = 0;
        self.values[0] = Fake::force(0);
        self.values[1] = Fake::force(1000);
        Ok(())
    }
    fn step(&mut self) -> Result<(), String> {
        if self.fail_at == Some(self.steps + 1) {
            return Err(format!("at t = {} ms: the fake gave up", self.t()));
        }

        self.seen_l1.push(self.values[2]);
        self.seen_flx.push(self.values[4]);
        self.steps += 1;
        self.values[0] = Fake::force(self.steps);
        self.values[1] = Fake::force(self.steps + 1000);
        Ok(())
    }
    fn t(&self) -> f64 {
        self.steps as f64 * self.dt
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn tstop(&self) -> f64 {
        self.tstop
    }
    /// `sr.x` is a STATE, `v` a membrane potential, `sr.p` a PARAMETER sr's BREAKPOINT assigns.
    fn overwritten_each_step(&self, v: usize) -> Option<cosim::Overwritten> {
        match v {
            5 => Some(cosim::Overwritten::State {
                mechanism: "sr".into(),
            }),
            6 => Some(cosim::Overwritten::MembranePotential),
            7 => Some(cosim::Overwritten::ParameterByMechanism {
                mechanism: "sr".into(),
                block: "BREAKPOINT",
            }),
            _ => None,
        }
    }
    /// One trace, the extensor's L as each step saw it (the first sample repeated at t = 0),
    /// every `record_every`-th step.
    fn traces(&self) -> sinew::out::Traces {
        let first = self.seen_l1.first().copied().unwrap_or(0.0);
        let mut column = vec![first];
        column.extend(&self.seen_l1);
        let every = self.record_every as usize;
        sinew::out::Traces {
            names: vec!["fake_L1".into()],
            t: (0..=self.steps)
                .step_by(every)
                .map(|i| i as f64 * self.dt)
                .collect(),
            columns: vec![column.into_iter().step_by(every).collect()],
        }
    }
    fn record_every(&self) -> u64 {
        self.record_every
    }
}

const FILE: &str = "models/openloop_hh/link.toml";

const GOOD: &str = r#"
mjcf = "../rat_hindlimb/rat_hindlimb_closedloop.xml"

[[drive]]
from = "ext.F"
actuator = "extensor_m"
scale = 2.0

[[drive]]
from = "flx.F"
actuator = "flexor_m"
sign = -1
offset = 0.05
clamp = [0.0, 0.045]

[[sense]]
tendon = "extensor"
to = ["ext(0.5).yt.L", "ext(0.5).sr.L"]
scale = 1000
offset = 50
reference = true

[[record]]
name = "hip"
joint = "hip"

[[record]]
name = "ext_len"
tendon = "extensor"
"#;

fn body_for(parsed: &sinew::body::link::ParsedLink) -> Body {
    Body::load(&parsed.mjcf_path()).unwrap()
}

#[test]
fn a_good_file_resolves() {
    let parsed = LinkFile::parse(GOOD, Path::new(FILE)).unwrap();
    let mut body = body_for(&parsed);
    let link = parsed.resolve(&mut body, &Fake::new(0.025, 1.0)).unwrap();
    assert_eq!(link.mujoco_every, 1);
    assert_eq!(link.drives.len(), 2);
    assert_eq!(link.drives[1].ctrl(0.0), 0.045, "offset then clamp");
    assert!((link.drives[1].ctrl(0.02) - 0.03).abs() < 1e-15);
    assert_eq!(link.drives[0].ctrl(0.02), 0.04);
    assert_eq!(link.senses[0].targets, vec![2, 3]);
    // the reference is the rest length at θ = 0
    assert!((link.senses[0].source.reference * 1e3 - 23.657).abs() < 5e-4);
    body.forward();
    assert!((link.senses[0].source.value(&body) - 50.0).abs() < 1e-9);
}

#[test]
fn lockstep_order_drive_sense_neural_step_then_mujoco_step() {
    let parsed = LinkFile::parse(GOOD, Path::new(FILE)).unwrap();
    let mut body = body_for(&parsed);
    let mut fake = Fake::new(0.025, 50.0);
    let link = parsed.resolve(&mut body, &fake).unwrap();
    let res = cosim::cosimulate(
        &mut fake,
        &mut body,
        &link,
        &RunOptions {
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap();
    let n = 2000;
    assert_eq!(res.summary.steps, n);
    assert_eq!(res.summary.mujoco_steps, n);
    assert_eq!(res.traces.t.len(), n as usize + 1);
    // the value the neural side saw at step i is the tendon length MuJoCo held when step i began
    // (sensed before the neural step): so it was computed from ext_len recorded after step i-1
    let ext_len = res.traces.column("ext_len").unwrap();
    for i in [0usize, 1, 7, 500, 1999] {
        let expect = 1000.0 * (ext_len[i] - link.senses[0].source.reference) + 50.0;
        assert!(
            (fake.seen_l1[i] - expect).abs() < 1e-9,
            "step {i}: {} vs {expect}",
            fake.seen_l1[i]
        );
    }
    // the force that MuJoCo applied during step i is the neural force before step i
    let ctrl = res.traces.column("extensor_m_ctrl");
    assert!(
        ctrl.is_none(),
        "explicit [[record]]s replace the default recordings"
    );
    // the hip moved: the extensor pull is twice the flexor's at most, and positive θ is extension
    let hip = res.traces.column("hip").unwrap();
    assert!(hip.iter().all(|x| x.is_finite()));
    assert!(hip.iter().any(|x| *x != 0.0));
}

#[test]
fn multi_rate_holds_forces_and_lengths_over_the_interval() {
    // a copy of the leg with a 4× longer MuJoCo step
    let xml = std::fs::read_to_string("models/rat_hindlimb/rat_hindlimb_closedloop.xml")
        .unwrap()
        .replace(r#"timestep="2.5e-5""#, r#"timestep="1e-4""#);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("leg.xml"), xml).unwrap();
    let text = r#"
mjcf = "leg.xml"
[coupling]
mujoco_every = 4
[[drive]]
from = "ext.F"
actuator = "extensor_m"
[[sense]]
tendon = "extensor"
to = "ext(0.5).yt.L"
"#;
    let path = dir.path().join("link.toml");
    let parsed = LinkFile::parse(text, &path).unwrap();
    let mut body = body_for(&parsed);
    let mut fake = Fake::new(0.025, 10.0);
    let link = parsed.resolve(&mut body, &fake).unwrap();
    let res = cosim::cosimulate(
        &mut fake,
        &mut body,
        &link,
        &RunOptions {
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(res.summary.steps, 400);
    assert_eq!(res.summary.mujoco_steps, 100);
    // one sense write before initialisation, then one per interval
    assert_eq!(fake.sets_of_l1, 1 + 100);
    let ctrl = res.traces.column("extensor_m_ctrl").unwrap();
    for i in 0..400usize {
        // ctrl during neural step i was set at the start of its interval from the force there
        let start = (i / 4) * 4;
        assert_eq!(ctrl[i + 1], Fake::force(start as u64), "step {i}");
        // and the neural side saw the same length for all four steps of an interval
        assert_eq!(fake.seen_l1[i], fake.seen_l1[start], "step {i}");
    }
    let hip = res.traces.column("hip").unwrap();
    // MuJoCo only moves at the end of each interval
    for i in 0..400usize {
        if (i + 1) % 4 != 0 {
            assert_eq!(
                hip[i + 1],
                hip[i],
                "hip changed inside an interval at step {i}"
            );
        }
    }
}

fn resolve_err(text: &str) -> String {
    match LinkFile::parse(text, Path::new(FILE)) {
        Err(e) => e.to_string(),
        Ok(parsed) => {
            let mut body = match Body::load(&parsed.mjcf_path()) {
                Ok(b) => b,
                Err(e) => return e.to_string(),
            };
            match parsed.resolve(&mut body, &Fake::new(0.025, 1.0)) {
                Err(e) => e.to_string(),
                Ok(_) => "(no error)".into(),
            }
        }
    }
}

#[test]
fn errors_name_the_file_line_and_what_exists() {
    let head = "mjcf = \"../rat_hindlimb/rat_hindlimb_openloop.xml\"\n";
    let cases = [
        // a misspelt key
        format!("{head}[[drive]]\nfrom = \"ext.F\"\nactuatr = \"extensor_m\"\n"),
        // an unknown actuator
        format!("{head}[[drive]]\nfrom = \"ext.F\"\nactuator = \"extensor\"\n"),
        // an unknown mechanism variable
        format!("{head}[[drive]]\nfrom = \"ext.f\"\nactuator = \"extensor_m\"\n"),
        // an unknown tendon
        format!("{head}[[sense]]\ntendon = \"flexr\"\nto = \"ext(0.5).yt.L\"\n"),
        // a wrong quantity
        format!(
            "{head}[[sense]]\ntendon = \"flexor\"\nquantity = \"lenght\"\nto = \"ext(0.5).yt.L\"\n"
        ),
        // two sources
        format!("{head}[[sense]]\ntendon = \"flexor\"\njoint = \"hip\"\nto = \"ext(0.5).yt.L\"\n"),
        // no source
        format!("{head}[[sense]]\nto = \"ext(0.5).yt.L\"\n"),
        // a bad target
        format!("{head}[[sense]]\njoint = \"hip\"\nto = 3\n"),
        // one control per actuator
        format!(
            "{head}[[drive]]\nfrom = \"ext.F\"\nactuator = \"extensor_m\"\n[[drive]]\nfrom = \"flx.F\"\nactuator = \"extensor_m\"\n"
        ),
        // record names: not `t`, not a neural trace's
        format!("{head}[[record]]\nname = \"t\"\njoint = \"hip\"\n"),
        format!("{head}[[record]]\nname = \"fake_L1\"\njoint = \"hip\"\n"),
        // the clock is not a sense's to write
        format!("{head}[[sense]]\njoint = \"hip\"\nto = \"t\"\n"),
        // an unknown joint
        format!("{head}[[record]]\nname = \"knee\"\njoint = \"knee\"\n"),
        // sign and clamp
        format!("{head}[[drive]]\nfrom = \"ext.F\"\nactuator = \"extensor_m\"\nsign = 2\n"),
        format!("{head}[[drive]]\nfrom = \"ext.F\"\nactuator = \"extensor_m\"\nclamp = [1, 0]\n"),
        // a timestep that is not k·dt
        format!("{head}[coupling]\nmujoco_every = 2\n"),
        format!("{head}[coupling]\nmujoco_every = 0\n"),
        "mjcf = \"../rat_hindlimb/missing.xml\"\n".to_string(),
        "[[drive]]\nfrom = \"ext.F\"\nactuator = \"extensor_m\"\n".to_string(),
    ];
    let out: Vec<String> = cases.iter().map(|c| resolve_err(c)).collect();
    insta::assert_snapshot!(out.join("\n\n"));
}

#[test]
fn run_linked_with_writes_the_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model");
    std::fs::create_dir(&model).unwrap();
    let leg = std::fs::canonicalize("models/rat_hindlimb/rat_hindlimb_openloop.xml").unwrap();
    std::fs::write(
        model.join("link.toml"),
        format!(
            "mjcf = {:?}\n[[drive]]\nfrom = \"ext.F\"\nactuator = \"extensor_m\"\n",
            leg.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let mut fake = Fake::new(0.025, 5.0);
    let res = cosim::run_linked_with(
        &mut fake,
        &model.join("model.toml"),
        &model.join("link.toml"),
        Some(&out),
        &RunOptions {
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(res.summary.steps, 200);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["steps"], 200);
    assert!(json["time_split"]["mujoco_s"].as_f64().unwrap() > 0.0);
    let header = std::fs::read_to_string(out.join("traces.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert_eq!(
        header,
        "t,fake_L1,hip,extensor_length,flexor_length,extensor_m_ctrl"
    );
    // summary.json names traces.npy's columns, in traces.csv's order, with their units (the
    // default body records: a hinge in rad, a spatial tendon's length in m, a control without)
    assert_eq!(
        json["columns"],
        serde_json::json!(header.split(',').collect::<Vec<_>>())
    );
    assert_eq!(
        json["units"],
        serde_json::json!({
            "t": "ms",
            "fake_L1": null,
            "hip": "rad",
            "extensor_length": "m",
            "flexor_length": "m",
            "extensor_m_ctrl": null,
        })
    );
    // without [analysis] the figure still shows the body: a panel per kind of recorded quantity,
    // after the neural traces' panels
    let svg = std::fs::read_to_string(out.join("figure.svg")).unwrap();
    // the texts in drawing order, so that a label drawn on two lines reads as one
    let texts: Vec<&str> = (svg.split("</text>"))
        .filter_map(|piece| piece.rsplit_once('>').map(|(_, text)| text))
        .collect();
    let texts = texts.join(" ");
    for label in [
        "fake_L1",
        "joint position (rad)",
        "tendon length (m)",
        "actuator ctrl",
        "extensor_length",
        "extensor_m_ctrl",
    ] {
        assert!(texts.contains(label), "figure.svg lacks `{label}`: {texts}");
    }
}

/// The multi-rate link of `multi_rate_holds_forces_and_lengths_over_the_interval`, in `dir`.
fn multi_rate_link(dir: &Path, every: usize) -> sinew::body::link::ParsedLink {
    multi_rate_link_sensing(dir, every, FLEXOR_LENGTH, "Euler")
}

/// The flexor's sense of [`multi_rate_link`], and others the two-thread loop must treat alike:
/// tendon length and velocity and position- or velocity-stage sensors are final after `mj_step1`
/// (handed over between the step's halves); joint angles, actuator forces and acceleration-stage
/// sensors only after the whole `mj_step`.
const FLEXOR_LENGTH: &str = "tendon = \"flexor\"";
const FLEXOR_SENSES: [&str; 7] = [
    FLEXOR_LENGTH,
    "tendon = \"flexor\"\nquantity = \"velocity\"",
    "sensor = \"hip_angle\"",
    "sensor = \"hip_speed\"",
    "sensor = \"flexor_force\"",
    "joint = \"hip\"",
    "actuator = \"flexor_m\"\nquantity = \"force\"",
];

/// [`multi_rate_link`] with another sense of the flexor and another integrator; the leg has
/// sensors `hip_angle` (jointpos), `hip_speed` (jointvel) and `flexor_force` (actuatorfrc).
fn multi_rate_link_sensing(
    dir: &Path,
    every: usize,
    flexor_sense: &str,
    integrator: &str,
) -> sinew::body::link::ParsedLink {
    let xml = std::fs::read_to_string("models/rat_hindlimb/rat_hindlimb_closedloop.xml")
        .unwrap()
        .replace(
            r#"timestep="2.5e-5""#,
            &format!(r#"timestep="{:e}""#, every as f64 * 2.5e-5),
        )
        .replace(
            r#"integrator="Euler""#,
            &format!(r#"integrator="{integrator}""#),
        )
        .replace(
            "</mujoco>",
            r#"<sensor><jointpos name="hip_angle" joint="hip"/><jointvel name="hip_speed" joint="hip"/>
               <actuatorfrc name="flexor_force" actuator="flexor_m"/></sensor></mujoco>"#,
        );
    std::fs::write(dir.join("leg.xml"), xml).unwrap();
    let text = format!(
        r#"
mjcf = "leg.xml"
[coupling]
mujoco_every = {every}
[[drive]]
from = "ext.F"
actuator = "extensor_m"
[[drive]]
from = "flx.F"
actuator = "flexor_m"
[[sense]]
tendon = "extensor"
to = ["ext(0.5).yt.L", "ext(0.5).sr.L"]
scale = 1000
[[sense]]
{flexor_sense}
to = "flx(0.5).yt.L"
"#
    );
    let path = dir.join("link.toml");
    LinkFile::parse(&text, &path).unwrap()
}

/// Runs of the loop in this file take turns: the stall tests need the machine's two CPUs for
/// their own two threads (another test's run beside them makes stalls of its own).
static ONE_RUN_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_run_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_RUN_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// One run of `fake` on a fresh body of `parsed`, on `threads` threads.
fn run_fake(
    parsed: &sinew::body::link::ParsedLink,
    fake: &mut Fake,
    threads: usize,
) -> Result<cosim::CosimResult, cosim::CosimError> {
    let _turn = one_run_at_a_time();
    let mut body = body_for(parsed);
    let link = parsed.resolve(&mut body, &*fake).unwrap();
    cosim::cosimulate(
        fake,
        &mut body,
        &link,
        &RunOptions {
            quiet: true,
            threads: Some(threads),
            ..Default::default()
        },
    )
}

#[test]
fn one_and_two_threads_give_the_same_run_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    // lockstep, multi-rate, and multi-rate with a final incomplete interval (10.01 ms = 400.4 steps
    // -> 400 steps; with k = 3 the last interval has 1 step and does not step MuJoCo)
    for (every, tstop) in [(1usize, 20.0), (4, 10.0), (3, 10.01)] {
        for (sense, integrator) in FLEXOR_SENSES
            .iter()
            .map(|s| (*s, "Euler"))
            .chain([(FLEXOR_LENGTH, "implicitfast"), (FLEXOR_LENGTH, "RK4")])
        {
            let parsed = multi_rate_link_sensing(dir.path(), every, sense, integrator);
            let case = format!("k = {every}, {sense:?}, {integrator}");
            same_run_on_one_and_two_threads(&parsed, tstop, &case);
        }
    }
}

#[test]
fn with_a_record_interval_the_body_is_sampled_at_the_neural_samples_steps() {
    let dir = tempfile::tempdir().unwrap();
    // k = 3 with samples every 4 steps: samples inside intervals and at their ends; 10.01 ms
    // (400 steps) leaves a last interval of one step without mj_step
    for (k, every) in [(1usize, 4u64), (3, 4), (4, 4), (10, 3)] {
        let parsed = multi_rate_link(dir.path(), k);
        for threads in [1usize, 2] {
            let case = format!("k = {k}, every {every} steps, {threads} thread(s)");
            let mut all = Fake::new(0.025, 10.01);
            let full = run_fake(&parsed, &mut all, threads).unwrap();
            let mut fake = Fake::new(0.025, 10.01);
            fake.record_every = every;
            let sampled = run_fake(&parsed, &mut fake, threads).unwrap();
            assert_eq!(sampled.traces.names, full.traces.names, "{case}");
            assert_eq!(sampled.traces.t.len(), 400 / every as usize + 1, "{case}");
            for name in &full.traces.names {
                let want: Vec<f64> = (full.traces.column(name).unwrap().iter())
                    .step_by(every as usize)
                    .copied()
                    .collect();
                let got = sampled.traces.column(name).unwrap();
                assert_same_bits(got, &want, &format!("{case}: {name}"));
            }
        }
    }
}

#[test]
fn a_failed_step_names_a_sensed_value_out_of_all_proportion() {
    let dir = tempfile::tempdir().unwrap();
    let sense = "tendon = \"flexor\"\nscale = 1e300";
    for threads in [1usize, 2] {
        let parsed = multi_rate_link_sensing(dir.path(), 1, sense, "Euler");
        let mut fake = Fake::new(0.025, 10.0);
        fake.fail_at = Some(10);
        let err = run_fake(&parsed, &mut fake, threads).expect_err("the run must fail");
        let err = err.to_string();
        assert!(
            err.starts_with(
                "at t = 0.225 ms: the fake gave up; the body's senses last set flx(0.5).yt.L = "
            ) && err.contains("e29")
                && err.contains("from sense #2 (tendon flexor length) (check the sense's scale"),
            "{err}"
        );
        // a sensible scale: nothing added
        let parsed = multi_rate_link_sensing(dir.path(), 1, "tendon = \"flexor\"", "Euler");
        let mut fake = Fake::new(0.025, 10.0);
        fake.fail_at = Some(10);
        let err = run_fake(&parsed, &mut fake, threads).expect_err("the run must fail");
        assert_eq!(err.to_string(), "at t = 0.225 ms: the fake gave up");
    }
}

/// A link in `dir` to a copy of the leg with `keyframes` (XML inside <keyframe>) and the linking
/// file's `keyframe` line (may be empty).
fn keyframe_link(dir: &Path, keyframes: &str, line: &str) -> sinew::body::link::ParsedLink {
    let xml = std::fs::read_to_string("models/rat_hindlimb/rat_hindlimb_closedloop.xml").unwrap();
    let xml = if keyframes.is_empty() {
        xml
    } else {
        xml.replace(
            "</mujoco>",
            &format!("<keyframe>{keyframes}</keyframe></mujoco>"),
        )
    };
    std::fs::write(dir.join("leg.xml"), xml).unwrap();
    let text = format!(
        "mjcf = \"leg.xml\"\n{line}\n[[drive]]\nfrom = \"ext.F\"\nactuator = \"extensor_m\"\n[[sense]]\ntendon = \"extensor\"\nto = \"ext(0.5).yt.L\"\nreference = true\n"
    );
    LinkFile::parse(&text, &dir.join("link.toml")).unwrap()
}

#[test]
fn the_body_starts_from_the_keyframe_the_linking_file_names() {
    let dir = tempfile::tempdir().unwrap();
    let keys = r#"<key name="bent" qpos="0.2"/><key qpos="-0.1" qvel="0.5"/>"#;
    for (line, hip0) in [
        ("keyframe = \"bent\"", 0.2),
        ("keyframe = \"#1\"", -0.1),
        ("", 0.0),
    ] {
        let parsed = keyframe_link(dir.path(), keys, line);
        let mut body = body_for(&parsed);
        let mut fake = Fake::new(0.025, 1.0);
        let link = parsed.resolve(&mut body, &fake).unwrap();
        let note = link
            .notes
            .iter()
            .any(|w| w.contains("note: the MJCF has keyframes (bent, #1)"));
        assert_eq!(note, line.is_empty(), "{line}: {:?}", link.notes);
        let res = cosim::cosimulate(
            &mut fake,
            &mut body,
            &link,
            &RunOptions {
                quiet: true,
                ..Default::default()
            },
        )
        .unwrap();
        let hip = res.traces.column("hip").unwrap();
        assert_eq!(hip[0], hip0, "{line}");
        // the reference of `reference = true` stays the model's own configuration (qpos0): at
        // hip 0 the sensed value is 0, so away from it, it is not
        assert_eq!(
            fake.seen_l1[0] == 0.0,
            hip0 == 0.0,
            "{line}: {}",
            fake.seen_l1[0]
        );
    }
    // names that are not there
    let parsed = keyframe_link(dir.path(), keys, "keyframe = \"bnet\"");
    let e = parsed
        .resolve(&mut body_for(&parsed), &Fake::new(0.025, 1.0))
        .unwrap_err();
    let e = e.to_string();
    assert!(
        e.contains("link.toml:2:12: ") && e.contains("did you mean `bent`"),
        "{e}"
    );
    let parsed = keyframe_link(dir.path(), keys, "keyframe = \"#5\"");
    let e = parsed
        .resolve(&mut body_for(&parsed), &Fake::new(0.025, 1.0))
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("has 2 keyframes (#0 to #1: bent, #1)"),
        "{e}"
    );
    let parsed = keyframe_link(dir.path(), "", "keyframe = \"bent\"");
    let e = parsed
        .resolve(&mut body_for(&parsed), &Fake::new(0.025, 1.0))
        .unwrap_err();
    assert!(e.to_string().contains("has no keyframes"), "{e}");
}

/// `a` and `b` are the same numbers bit for bit; otherwise says where they first differ.
fn assert_same_bits(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    if let Some(i) = (0..a.len()).find(|&i| a[i].to_bits() != b[i].to_bits()) {
        panic!("{what}: first difference at {i}: {} vs {}", a[i], b[i]);
    }
}

/// Runs the fake on `parsed` on one and on two threads and compares everything bit for bit.
fn same_run_on_one_and_two_threads(parsed: &sinew::body::link::ParsedLink, tstop: f64, case: &str) {
    let mut runs = Vec::new();
    for threads in [1usize, 2] {
        let mut fake = Fake::new(0.025, tstop);
        let res = run_fake(parsed, &mut fake, threads).unwrap();
        assert_eq!(res.summary.time_split.threads, threads);
        runs.push((res, fake.seen_l1, fake.seen_flx, fake.sets_of_l1));
    }
    let ((one, l1_one, flx_one, sets_one), (two, l1_two, flx_two, sets_two)) = (&runs[0], &runs[1]);
    assert_eq!(one.summary.steps, two.summary.steps, "{case}");
    assert_eq!(one.summary.mujoco_steps, two.summary.mujoco_steps);
    assert_eq!(sets_one, sets_two, "{case}: sense writes");
    assert_same_bits(l1_one, l1_two, &format!("{case}: lengths seen"));
    assert_same_bits(flx_one, flx_two, &format!("{case}: flexor values seen"));
    assert!(
        flx_one.iter().any(|x| *x != flx_one[0]),
        "{case}: the flexor's sensed value changed"
    );
    assert_eq!(one.traces.names, two.traces.names);
    for name in &one.traces.names {
        let (a, b) = (one.traces.column(name), two.traces.column(name));
        assert_same_bits(a.unwrap(), b.unwrap(), &format!("{case}: column {name}"));
    }
    assert!(
        one.traces.column("hip").unwrap().iter().any(|x| *x != 0.0),
        "the body moved"
    );
}

#[test]
fn a_neural_failure_on_either_thread_count_stops_the_run_and_says_when() {
    let dir = tempfile::tempdir().unwrap();
    for (every, threads) in [(1usize, 1usize), (1, 2), (4, 2)] {
        let parsed = multi_rate_link(dir.path(), every);
        let mut fake = Fake::new(0.025, 10.0);
        fake.fail_at = Some(123);
        let err = run_fake(&parsed, &mut fake, threads).expect_err("the run must fail");
        // the fake fails making step 123, i.e. at t = 122 dt
        assert_eq!(
            err.to_string(),
            format!("at t = {} ms: the fake gave up", 122.0 * 0.025),
            "k = {every}, {threads} threads"
        );
    }
}

#[test]
fn an_unstable_body_stops_the_run_on_either_thread_count_at_the_same_step() {
    // a drive of 1e8 N makes a huge acceleration (MuJoCo would reset the simulation and go on
    // from the start), one of 1e28 N a huge control (MuJoCo would zero it): the run stops there
    // instead, the same way on one and on two threads
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        "models/rat_hindlimb/rat_hindlimb_closedloop.xml",
        dir.path().join("leg.xml"),
    )
    .unwrap();
    for (scale, expect) in [
        (
            "1e10",
            "step 13 (t = 0.000325 s) met a NaN, infinite or huge acceleration (dof 0 of joint `hip`), so MuJoCo reset the simulation",
        ),
        (
            "1e30",
            "step 2 (t = 0.000050 s) met a NaN, infinite or huge control (actuator `extensor_m`), so MuJoCo set it to zero",
        ),
    ] {
        let text = format!(
            "mjcf = \"leg.xml\"\n[[drive]]\nfrom = \"ext.F\"\nactuator = \"extensor_m\"\nscale = {scale}\n\
             [[sense]]\ntendon = \"extensor\"\nto = \"ext(0.5).yt.L\"\n"
        );
        let parsed = LinkFile::parse(&text, &dir.path().join("link.toml")).unwrap();
        let mut errors = Vec::new();
        for threads in [1usize, 2] {
            let mut fake = Fake::new(0.025, 10.0);
            let err = run_fake(&parsed, &mut fake, threads).expect_err("the body must blow up");
            errors.push(err.to_string());
        }
        assert_eq!(errors[0], errors[1], "scale {scale}");
        let e = &errors[0];
        let want = format!("leg.xml: MuJoCo {expect}: the body became unstable");
        assert!(e.contains(&want), "{e}");
    }
}

#[test]
fn threads_other_than_one_or_two_are_refused_with_their_place() {
    let text = "mjcf = \"leg.xml\"\n[coupling]\nthreads = 3\n";
    let err = LinkFile::parse(text, Path::new("x/link.toml"))
        .expect_err("threads = 3 must be refused")
        .to_string();
    assert!(
        err.starts_with("x/link.toml:3:11: [coupling] threads must be 1"),
        "{err}"
    );
}

#[test]
fn the_closed_loop_model_is_the_same_on_one_and_two_threads() {
    let model = Path::new("models/closedloop_cpg");
    let mut columns = Vec::new();
    for threads in [1usize, 2] {
        let mut sim = sinew::sim::Simulation::from_model_file(&model.join("model.toml")).unwrap();
        let _turn = one_run_at_a_time();
        let res = cosim::run_linked_with(
            &mut sim,
            &model.join("model.toml"),
            &model.join("link.toml"),
            None,
            &RunOptions {
                quiet: true,
                tstop: Some(1500.0),
                threads: Some(threads),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(res.summary.steps, 60_000);
        columns.push(res.traces);
    }
    assert_eq!(columns[0].names, columns[1].names);
    for name in &columns[0].names {
        let a = columns[0].column(name).unwrap();
        let b = columns[1].column(name).unwrap();
        assert!(
            a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "column {name} differs between one and two threads"
        );
    }
}

#[test]
fn stalled_threads_go_on_with_one_thread_and_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let parsed = multi_rate_link(dir.path(), 1);
    let mut runs = Vec::new();
    for (threads, slow) in [(1usize, 0..0), (2, 100..120)] {
        let mut fake = Fake::new(0.025, 10.0);
        fake.slow_steps = slow;
        runs.push(run_fake(&parsed, &mut fake, threads).unwrap());
    }
    let split = &runs[1].summary.time_split;
    assert_eq!(split.threads, 2);
    // 20 waits of 2 ms: past the limit of stalls, so the run went on with one thread (earlier, if
    // the machine is busy enough for stalls of its own)
    assert!(split.steps_on_two_threads < 120, "{split:?}");
    assert!(
        runs[1]
            .summary
            .time_split_line()
            .contains("ran on one thread")
    );
    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    for name in &runs[0].traces.names {
        let (a, b) = (runs[0].traces.column(name), runs[1].traces.column(name));
        assert_eq!(bits(a.unwrap()), bits(b.unwrap()), "column {name}");
    }
}

/// After a stall the run goes back to two threads (after 50 ms on one), in lockstep with the senses
/// handed over between MuJoCo's halves and in multi-rate with a final incomplete interval, and
/// every number is still the one-thread run's.
#[test]
fn after_a_stall_the_run_goes_back_to_two_threads_with_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    // long enough for the 50 ms on one thread and more (the fake's steps cost next to nothing)
    for (every, tstop) in [(1usize, 5000.0), (4, 20000.05)] {
        let parsed = multi_rate_link(dir.path(), every);
        // a busy machine makes stalls of its own, and a run whose every try at two threads stalls
        // at once stays on one: then the run is tried again (the numbers must agree every time)
        let mut back_on_two = None;
        for _attempt in 0..4 {
            let mut runs = Vec::new();
            // L1 is written once per interval: 20 slow writes of 2 ms, past the stall budget
            let slow = 100..100 + 20 * every as u64;
            for (threads, slow) in [(1usize, 0..0), (2, slow)] {
                let mut fake = Fake::new(0.025, tstop);
                fake.slow_steps = slow;
                runs.push(run_fake(&parsed, &mut fake, threads).unwrap());
            }
            let (steps, split) = (runs[1].summary.steps, &runs[1].summary.time_split);
            assert!(
                every == 1 || steps % every as u64 != 0,
                "every {every}: a final incomplete interval"
            );
            assert!(
                split.steps_on_two_threads < steps,
                "every {every}: the threads stalled: {split:?}"
            );
            for name in &runs[0].traces.names {
                let (a, b) = (runs[0].traces.column(name), runs[1].traces.column(name));
                assert_same_bits(a.unwrap(), b.unwrap(), &format!("every {every}, {name}"));
            }
            back_on_two = Some(*split);
            if split.steps_on_two_threads > 100 + 20 * every as u64 {
                break;
            }
        }
        let split = back_on_two.unwrap();
        assert!(
            split.steps_on_two_threads > 100 + 20 * every as u64,
            "every {every}: two threads again after the stall (4 tries): {split:?}"
        );
    }
}

#[test]
fn senses_into_a_state_a_voltage_or_an_assigned_parameter_are_warned_about() {
    let text = "mjcf = \"../rat_hindlimb/rat_hindlimb_openloop.xml\"\n[[sense]]\njoint = \"hip\"\nto = [\"ext(0.5).sr.x\", \"ext(0.5).v\", \"ext(0.5).sr.p\", \"ext(0.5).sr.L\"]\n";
    let parsed = LinkFile::parse(text, Path::new(FILE)).unwrap();
    let mut body = Body::load(&parsed.mjcf_path()).unwrap();
    let link = parsed.resolve(&mut body, &Fake::new(0.025, 1.0)).unwrap();
    let w = &link.warnings;
    assert_eq!(w.len(), 3, "{w:?}");
    assert!(
        w[0].contains("`ext(0.5).sr.x` is a STATE of sr, which integrates it every step"),
        "{w:?}"
    );
    assert!(
        w[1].contains("`ext(0.5).v` is a membrane potential")
            && w[1].contains("voltage clamp without a clamp current"),
        "{w:?}"
    );
    assert!(
        w[2].contains("`ext(0.5).sr.p` is a PARAMETER, but sr's BREAKPOINT assigns it every step"),
        "{w:?}"
    );
}
