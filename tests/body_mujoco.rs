//! The MuJoCo wrapper on the paper's leg: rest lengths, moment arms, the actuator sign, name errors.

use sinew::body::mujoco::{Body, ObjectKind};
use std::path::Path;

const OPEN: &str = "models/rat_hindlimb/rat_hindlimb_openloop.xml";

fn leg() -> Body {
    Body::load(Path::new(OPEN)).unwrap()
}

#[test]
fn lists_the_legs_objects() {
    let b = leg();
    assert_eq!(b.names(ObjectKind::Actuator), ["extensor_m", "flexor_m"]);
    assert_eq!(b.names(ObjectKind::Tendon), ["extensor", "flexor"]);
    assert_eq!(b.names(ObjectKind::Joint), ["hip"]);
    assert!(b.names(ObjectKind::Sensor).is_empty());
    assert_eq!(b.timestep(), 2.5e-5);
}

#[test]
fn tendon_rest_lengths_and_moment_arms_at_theta_zero() {
    let mut b = leg();
    b.forward();
    assert_eq!(b.joint_position("hip").unwrap(), 0.0);
    let ext = b.tendon_length("extensor").unwrap() * 1e3;
    let flx = b.tendon_length("flexor").unwrap() * 1e3;
    assert!((ext - 23.657).abs() < 5e-4, "extensor rest length {ext} mm");
    assert!((flx - 24.022).abs() < 5e-4, "flexor rest length {flx} mm");
    // moment arm = dℓ/dθ by a central difference
    let h = 1e-6;
    let mut at = |theta: f64| {
        b.set_joint_position("hip", theta).unwrap();
        b.forward();
        (
            b.tendon_length("extensor").unwrap(),
            b.tendon_length("flexor").unwrap(),
        )
    };
    let (e1, f1) = at(h);
    let (e0, f0) = at(-h);
    let arm_ext = (e1 - e0) / (2.0 * h) * 1e3;
    let arm_flx = (f1 - f0) / (2.0 * h) * 1e3;
    assert!(
        (arm_ext - -7.177).abs() < 2e-3,
        "extensor moment arm {arm_ext} mm"
    );
    assert!(
        (arm_flx - 14.248).abs() < 2e-3,
        "flexor moment arm {arm_flx} mm"
    );
}

fn hip_after_pulling(actuator: &str, tension: f64) -> (f64, f64) {
    let mut b = leg();
    b.forward();
    let id = b.id(ObjectKind::Actuator, actuator).unwrap();
    let probe = b
        .tendon_length_probe(actuator.trim_end_matches("_m"))
        .unwrap();
    let before = b.read(probe);
    for _ in 0..4000 {
        b.set_ctrl(id, tension);
        b.step();
    }
    b.forward();
    (b.joint_position("hip").unwrap(), b.read(probe) - before)
}

#[test]
fn pulling_the_extensor_extends_the_hip_and_the_flexor_flexes_it() {
    let (theta_e, dl_e) = hip_after_pulling("extensor_m", 0.5);
    let (theta_f, dl_f) = hip_after_pulling("flexor_m", 0.5);
    assert!(theta_e > 1e-3, "extensor pull: hip {theta_e}");
    assert!(theta_f < -1e-3, "flexor pull: hip {theta_f}");
    // a pull shortens the pulled tendon (gear −1: ctrl is the tension)
    assert!(dl_e < 0.0 && dl_f < 0.0, "{dl_e} {dl_f}");
    // quasi-static with stiffness 2 N·m/rad: θ ≈ T·r/k to within the change of r with θ
    assert!(
        (theta_e - 0.5 * 7.177e-3 / 2.0).abs() < 0.2 * theta_e,
        "{theta_e}"
    );
    assert!(
        (theta_f + 0.5 * 14.248e-3 / 2.0).abs() < 0.2 * -theta_f,
        "{theta_f}"
    );
}

#[test]
fn actuator_force_is_the_tension_and_ctrl_is_kept() {
    let mut b = leg();
    let id = b.id(ObjectKind::Actuator, "flexor_m").unwrap();
    b.set_ctrl(id, 0.25);
    b.forward();
    assert_eq!(b.ctrl(id), 0.25);
    let f = b.read(b.actuator_force_probe("flexor_m").unwrap());
    // the actuator's own force (gain · ctrl); the gear −1 only enters the transmission
    assert_eq!(f, 0.25);
    assert_eq!(b.ctrl_range(id), None);
}

#[test]
fn unknown_names_list_what_exists_and_suggest_the_closest() {
    let b = leg();
    let msgs = [
        b.id(ObjectKind::Tendon, "flexr").unwrap_err().to_string(),
        b.id(ObjectKind::Actuator, "extensor")
            .unwrap_err()
            .to_string(),
        b.id(ObjectKind::Joint, "knee").unwrap_err().to_string(),
        b.sensor_probe("hip_angle", 0).unwrap_err().to_string(),
        Body::load(Path::new("models/rat_hindlimb/no_such_leg.xml"))
            .err()
            .unwrap()
            .to_string(),
        Body::from_xml_string(
            "<mujoco><worldbody><body><joint type='bogus'/></body></worldbody></mujoco>",
            "bad.xml",
        )
        .err()
        .unwrap()
        .to_string(),
    ];
    insta::assert_snapshot!(msgs.join("\n"));
}

#[test]
fn sensors_are_read_by_name() {
    let xml = r#"<mujoco><option timestep="0.001"/>
      <worldbody><body><joint name="j" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.1" size="0.01" mass="0.1"/></body></worldbody>
      <sensor><jointpos name="jp" joint="j"/><jointvel name="jv" joint="j"/></sensor></mujoco>"#;
    let mut b = Body::from_xml_string(xml, "pendulum.xml").unwrap();
    b.set_joint_position("j", 0.3).unwrap();
    b.forward();
    assert_eq!(b.read(b.sensor_probe("jp", 0).unwrap()), 0.3);
    assert_eq!(b.read(b.sensor_probe("jv", 0).unwrap()), 0.0);
    let err = b.sensor_probe("jp", 1).unwrap_err().to_string();
    assert!(
        err.contains("has 1 value(s); index 1 is out of range"),
        "{err}"
    );
}

/// The hip angle after every step of a pull-release-pull protocol on both muscles; `halves`: each
/// step as `mj_step1`, the controls, `mj_step2` (as the co-simulation steps).
fn hip_trajectory(b: &mut Body, steps: usize, halves: bool) -> Vec<u64> {
    let (ext, flx) = (
        b.id(ObjectKind::Actuator, "extensor_m").unwrap(),
        b.id(ObjectKind::Actuator, "flexor_m").unwrap(),
    );
    b.reset();
    b.forward();
    let hip = b.joint_position_probe("hip").unwrap();
    (0..steps)
        .map(|i| {
            let phase = (i / 20_000) % 2 == 0;
            if halves {
                b.step1();
            }
            b.set_ctrl(ext, if phase { 0.4 } else { 0.0 });
            b.set_ctrl(flx, if phase { 0.0 } else { 2.0 });
            if halves {
                b.step2();
            } else {
                b.step();
            }
            b.read(hip).to_bits()
        })
        .collect()
}

#[test]
fn collision_detection_is_skipped_only_where_nothing_can_collide_and_changes_nothing() {
    // the leg's geoms are visual only (contype = conaffinity = 0) and nothing has friction loss:
    // both skipped, and the motion is the same bit for bit as with MuJoCo's collision detection
    // and friction-loss constraints on, up to the joint limit (-1.07 rad) and back, with
    // MuJoCo's constraint stage skipped while the hip is clear of its limits
    let closed = Path::new("models/rat_hindlimb/rat_hindlimb_closedloop.xml");
    let mut fast = Body::load(closed).unwrap();
    let mut plain = Body::load_as_compiled(closed).unwrap();
    assert!(fast.collisions_skipped() && fast.frictionloss_skipped());
    assert!(fast.constraints_skipped_while_clear());
    assert!(!plain.collisions_skipped() && !plain.frictionloss_skipped());
    assert!(!plain.constraints_skipped_while_clear());
    let a = hip_trajectory(&mut fast, 80_000, false);
    assert_eq!(a, hip_trajectory(&mut plain, 80_000, false));
    let mut halves = Body::load(closed).unwrap();
    assert_eq!(a, hip_trajectory(&mut halves, 80_000, true));
    // the constraint stage ran while the hip was at its limit (the positions steps start from)
    let at_limit = a[..a.len() - 1]
        .iter()
        .filter(|&&x| f64::from_bits(x) <= -1.072665)
        .count() as u64;
    let skipped = fast.constraint_free_steps();
    assert!(
        at_limit > 1000,
        "the hip was at its limit for {at_limit} steps"
    );
    assert!(
        skipped > 40_000 && skipped <= 80_000 - at_limit,
        "{skipped} steps without constraints, {at_limit} at the limit"
    );
    let widest = a
        .iter()
        .map(|&x| f64::from_bits(x).abs())
        .fold(0.0, f64::max);
    assert!(
        widest > 1.0,
        "the leg moved only {widest} rad, short of its limit"
    );
    // a geom that can touch another (the default contype = conaffinity = 1): left on
    let xml = r#"<mujoco><worldbody><geom type="plane" size="1 1 0.1"/>
      <body pos="0 0 0.2"><freejoint/><geom type="sphere" size="0.05"/></body></worldbody></mujoco>"#;
    assert!(
        !Body::from_xml_string(xml, "ball.xml")
            .unwrap()
            .collisions_skipped()
    );
    // an explicit <pair> collides whatever the filters say: left on
    let xml = r#"<mujoco><worldbody>
      <geom name="floor" type="plane" size="1 1 0.1" contype="0" conaffinity="0"/>
      <body pos="0 0 0.2"><freejoint/><geom name="ball" type="sphere" size="0.05" contype="0" conaffinity="0"/></body>
      </worldbody><contact><pair geom1="floor" geom2="ball"/></contact></mujoco>"#;
    assert!(
        !Body::from_xml_string(xml, "pair.xml")
            .unwrap()
            .collisions_skipped()
    );
    // a joint limit is the only constraint a model may have for the constraint stage to be skipped
    let xml = r#"<mujoco><worldbody><body><joint type="hinge" range="-1 1"/>
      <geom type="sphere" size="0.05" contype="0" conaffinity="0"/></body>
      <body pos="1 0 0"><joint name="b" type="hinge"/><geom type="sphere" size="0.05" contype="0" conaffinity="0"/></body></worldbody>
      <equality><joint joint1="b"/></equality></mujoco>"#;
    assert!(
        !Body::from_xml_string(xml, "equality.xml")
            .unwrap()
            .constraints_skipped_while_clear()
    );
    // a joint with friction loss keeps its friction-loss constraint
    let xml = r#"<mujoco><worldbody><body><joint type="hinge" frictionloss="0.1"/>
      <geom type="sphere" size="0.05" contype="0" conaffinity="0"/></body></worldbody></mujoco>"#;
    let rough = Body::from_xml_string(xml, "rough.xml").unwrap();
    assert!(rough.collisions_skipped() && !rough.frictionloss_skipped());
    assert!(!rough.constraints_skipped_while_clear());
}

#[test]
fn an_mjcf_that_does_not_load_gets_mujocos_whole_message() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("broken.xml");
    std::fs::write(
        &file,
        "<mujoco>\n  <worldbody>\n    <body name=\"b\">\n      <geom size=\"0.1\"/>\n  </worldbody>\n</mujoco>\n",
    )
    .unwrap();
    let err = match Body::load(&file) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a mismatched element loaded"),
    };
    // past mujoco-rs's 99 characters: the line and the element's name
    assert!(err.contains("broken.xml"), "{err}");
    assert!(err.contains("Line number=3: XMLElement name=body"), "{err}");
}

#[test]
fn a_spatial_tendon_is_in_metres_a_fixed_one_is_not() {
    let leg = leg();
    assert!(leg.tendon_in_metres(leg.tendon_length_probe("extensor").unwrap()));
    let xml = r#"<mujoco><worldbody><site name="a"/>
      <body><joint name="j" type="hinge"/><geom size="0.1" mass="1"/><site name="b" pos="0 0 -0.1"/></body>
      </worldbody><tendon><fixed name="f"><joint joint="j" coef="1"/></fixed>
      <spatial name="s"><site site="a"/><site site="b"/></spatial></tendon></mujoco>"#;
    let b = Body::from_xml_string(xml, "tendons.xml").unwrap();
    assert!(!b.tendon_in_metres(b.tendon_length_probe("f").unwrap()));
    assert!(!b.tendon_in_metres(b.tendon_velocity_probe("f").unwrap()));
    assert!(b.tendon_in_metres(b.tendon_velocity_probe("s").unwrap()));
}

#[test]
fn the_constraint_stage_is_skipped_with_the_same_numbers_for_margins_slides_and_implicitfast() {
    let xml = r#"<mujoco><compiler angle="radian"/><option timestep="0.001" integrator="implicitfast"/>
      <worldbody>
        <body><joint name="h" type="hinge" axis="0 1 0" range="-0.3 0.4" margin="0.02" damping="0.1"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02" mass="1" contype="0" conaffinity="0"/>
          <body pos="0 0 -0.3"><joint name="s" type="slide" axis="1 0 0" range="-0.05 0.05" margin="0.01"/>
            <geom type="sphere" size="0.03" mass="0.2" contype="0" conaffinity="0"/></body>
        </body>
      </worldbody>
      <actuator><motor name="mh" joint="h"/><motor name="ms" joint="s"/></actuator></mujoco>"#;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("two_limits.xml");
    std::fs::write(&file, xml).unwrap();
    let mut fast = Body::load(&file).unwrap();
    let mut plain = Body::load_as_compiled(&file).unwrap();
    assert!(fast.constraints_skipped_while_clear());
    // both joints pushed into both of their limits and back, 4000 steps
    let trajectory = |b: &mut Body| {
        let (h, s) = (
            b.joint_position_probe("h").unwrap(),
            b.joint_position_probe("s").unwrap(),
        );
        b.forward();
        let mut out = Vec::new();
        for i in 0..4000 {
            let push = if (i / 500) % 2 == 0 { 1.0 } else { -1.0 };
            b.set_ctrl(0, 3.0 * push);
            b.set_ctrl(1, -0.5 * push);
            b.step();
            out.push((b.read(h).to_bits(), b.read(s).to_bits()));
        }
        out
    };
    let a = trajectory(&mut fast);
    assert_eq!(a, trajectory(&mut plain));
    let (hs, ss): (Vec<f64>, Vec<f64>) = a
        .iter()
        .map(|&(h, s)| (f64::from_bits(h), f64::from_bits(s)))
        .unzip();
    let reach =
        |v: &[f64], lo: f64, hi: f64| v.iter().any(|&x| x <= lo) && v.iter().any(|&x| x >= hi);
    let range = |v: &[f64]| {
        v.iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)))
    };
    assert!(
        reach(&hs, -0.3, 0.4),
        "the hinge went over {:?}",
        range(&hs)
    );
    assert!(
        reach(&ss, -0.05, 0.05),
        "the slide went over {:?}",
        range(&ss)
    );
    let skipped = fast.constraint_free_steps();
    assert!(skipped > 100 && skipped < 3900, "{skipped} steps skipped");
}
