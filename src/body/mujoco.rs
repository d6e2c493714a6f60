//! A thin wrapper over mujoco-rs: load an MJCF file with a clear error, look objects up by name (an
//! unknown name lists what exists and suggests the closest), read tendon lengths and velocities,
//! joint angles and velocities, actuator forces and sensor values, write actuator controls, step and
//! run `mj_forward`.

use std::fmt;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

use mujoco_rs::mujoco_c::{mjtIntegrator, mjtJoint, mjtStage, mjtWarning};
use mujoco_rs::prelude::*;

use super::names;

/// The kinds of named MuJoCo objects the linking file refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectKind {
    Actuator,
    Tendon,
    Joint,
    Sensor,
    Keyframe,
}

impl ObjectKind {
    fn obj(self) -> MjtObjBase {
        match self {
            ObjectKind::Actuator => MjtObjBase::mjOBJ_ACTUATOR,
            ObjectKind::Tendon => MjtObjBase::mjOBJ_TENDON,
            ObjectKind::Joint => MjtObjBase::mjOBJ_JOINT,
            ObjectKind::Sensor => MjtObjBase::mjOBJ_SENSOR,
            ObjectKind::Keyframe => MjtObjBase::mjOBJ_KEY,
        }
    }

    pub fn noun(self) -> &'static str {
        match self {
            ObjectKind::Actuator => "actuator",
            ObjectKind::Tendon => "tendon",
            ObjectKind::Joint => "joint",
            ObjectKind::Sensor => "sensor",
            ObjectKind::Keyframe => "keyframe",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum BodyError {
    /// The MJCF file could not be read or compiled.
    Load { path: PathBuf, message: String },
    /// A name the model does not have (the message lists what it has).
    UnknownName {
        kind: ObjectKind,
        name: String,
        message: String,
    },
    /// A name that exists but cannot be used the way asked (for instance the angle of a ball joint).
    Unsupported(String),
    /// MuJoCo met a NaN, infinite or huge value and reset the simulation or zeroed a control.
    Unstable(String),
}

impl fmt::Display for BodyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BodyError::Load { path, message } => {
                write!(f, "cannot load MuJoCo model {}: {message}", path.display())
            }
            BodyError::UnknownName { message, .. } => f.write_str(message),
            BodyError::Unsupported(m) | BodyError::Unstable(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for BodyError {}

/// A quantity of the body that can be read each step. Built by [`Body::probe`]; holds array indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Probe {
    /// `ten_length[i]`, m.
    TendonLength(usize),
    /// `ten_velocity[i]`, m/s.
    TendonVelocity(usize),
    /// `qpos[adr]` of a hinge (rad) or slide (m) joint.
    JointPosition(usize),
    /// `qvel[adr]` of a hinge (rad/s) or slide (m/s) joint.
    JointVelocity(usize),
    /// `actuator_force[i]`: the actuator's scalar force (gain · ctrl for a motor; the gear enters
    /// only the transmission, so for the leg's motors it is the tension in N).
    ActuatorForce(usize),
    /// `sensordata[adr]`, one scalar of a named sensor.
    Sensor(usize),
}

/// A loaded MuJoCo model and its simulation state.
pub struct Body {
    data: MjData<Box<MjModel>>,
    path: PathBuf,
    /// Whether `mj_step` skips collision detection (see [`Body::skip_impossible_collisions`]).
    collisions_skipped: bool,
    /// Whether `mj_step` skips friction-loss constraints (see [`Body::skip_absent_frictionloss`]).
    frictionloss_skipped: bool,
    /// The limited joints, when a joint limit is the only constraint the model can make: `mj_step`
    /// then skips the constraint stage while every joint is clear of its limits (see
    /// [`Body::skip_constraints_while_clear`]).
    limits: Option<JointLimits>,
    /// Steps taken with the constraint stage skipped.
    constraint_free_steps: u64,
}

/// The limited hinge and slide joints of a model: where each reads its position and MuJoCo's
/// numbers for its limit (`jnt_range`, `jnt_margin`).
#[derive(Debug, Clone, Default)]
struct JointLimits {
    qpos_adr: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    margin: Vec<f64>,
}

impl JointLimits {
    /// Whether no joint would get a limit constraint at these positions. MuJoCo makes one when
    /// `qpos - lower` or `upper - qpos` is below the margin; this asks for both to be above it (a
    /// NaN position counts as at a limit), so it never skips a constraint MuJoCo would make.
    #[inline]
    fn all_clear(&self, qpos: &[f64]) -> bool {
        (0..self.qpos_adr.len()).all(|j| {
            let q = qpos[self.qpos_adr[j]];
            q - self.lower[j] > self.margin[j] && self.upper[j] - q > self.margin[j]
        })
    }
}

impl Body {
    /// Loads an MJCF file.
    pub fn load(path: &Path) -> Result<Body, BodyError> {
        let err = |message: String| BodyError::Load {
            path: path.to_path_buf(),
            message,
        };
        if !path.is_file() {
            return Err(err("no such file".into()));
        }
        let model = MjModel::from_xml(path).map_err(|e| err(load_error(path, e)))?;
        let mut body = Body::from_model(model, path)?;
        body.skip_idle_stages();
        Ok(body)
    }

    /// Loads an MJCF file exactly as MuJoCo compiles it, without
    /// [`Body::skip_impossible_collisions`] (the benchmark's plain `mj_step` baseline).
    pub fn load_as_compiled(path: &Path) -> Result<Body, BodyError> {
        let model = MjModel::from_xml(path).map_err(|e| BodyError::Load {
            path: path.to_path_buf(),
            message: load_error(path, e),
        })?;
        Body::from_model(model, path)
    }

    /// Compiles an MJCF document held in memory (`label` names it in errors).
    pub fn from_xml_string(xml: &str, label: &str) -> Result<Body, BodyError> {
        let model = MjModel::from_xml_string(xml).map_err(|e| BodyError::Load {
            path: label.into(),
            message: e.to_string().trim().to_string(),
        })?;
        let mut body = Body::from_model(model, Path::new(label))?;
        body.skip_idle_stages();
        Ok(body)
    }

    fn from_model(model: MjModel, path: &Path) -> Result<Body, BodyError> {
        warnings_to_stderr();
        let data = MjData::try_new(Box::new(model)).map_err(|e| BodyError::Load {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(Body {
            data,
            path: path.to_path_buf(),
            collisions_skipped: false,
            frictionloss_skipped: false,
            limits: None,
            constraint_free_steps: 0,
        })
    }

    /// Turns off the parts of `mj_step` that cannot do anything in this model, so every number
    /// stays the same: collision detection where nothing can collide, friction-loss constraints
    /// where nothing has friction loss.
    fn skip_idle_stages(&mut self) {
        self.skip_impossible_collisions();
        self.skip_absent_frictionloss();
        self.limits = self.limits_if_only_constraint();
    }

    /// The model's limited joints, when joint limits are the only constraints it can ever make:
    /// no contact (impossible or disabled), no friction loss, no equality, no flex, no limited
    /// tendon, only hinge and slide joints limited, and no option that works on the constraints'
    /// islands. Then, while every joint is clear of its limits, MuJoCo's constraint stage would make
    /// no row and leave the unconstrained acceleration as it is, and skipping it
    /// (`mjDSBL_CONSTRAINT`, decided before each step from the positions the step starts from)
    /// changes no number. Not for RK4, whose intermediate stages move the joints. `None` otherwise.
    fn limits_if_only_constraint(&self) -> Option<JointLimits> {
        let m = self.model();
        let opt = m.opt();
        let off = |bit: MjtDisableBit| opt.disableflags & bit as i32 != 0;
        let c = m.ffi();
        let island_enables = MjtEnableBit::mjENBL_SLEEP as i32 | MjtEnableBit::mjENBL_IPC as i32;
        if off(MjtDisableBit::mjDSBL_CONSTRAINT)
            || !self.steps_in_halves()
            || !(self.collisions_skipped || off(MjtDisableBit::mjDSBL_CONTACT))
            || !(self.frictionloss_skipped || off(MjtDisableBit::mjDSBL_FRICTIONLOSS))
            || !(c.neq == 0 || off(MjtDisableBit::mjDSBL_EQUALITY))
            || c.nflex != 0
            || opt.enableflags & island_enables != 0
        {
            return None;
        }
        let mut limits = JointLimits::default();
        if off(MjtDisableBit::mjDSBL_LIMIT) {
            return Some(limits);
        }
        if m.tendon_limited().iter().any(|&l| l) {
            return None;
        }
        let (types, qposadr) = (m.jnt_type(), m.jnt_qposadr());
        let (range, margin) = (m.jnt_range(), m.jnt_margin());
        for (j, _) in m.jnt_limited().iter().enumerate().filter(|(_, l)| **l) {
            if !matches!(types[j], mjtJoint::mjJNT_HINGE | mjtJoint::mjJNT_SLIDE) {
                return None;
            }
            limits.qpos_adr.push(qposadr[j].max(0) as usize);
            limits.lower.push(range[j][0]);
            limits.upper.push(range[j][1]);
            limits.margin.push(margin[j]);
        }
        Some(limits)
    }

    /// Before a step: skips MuJoCo's constraint stage when no joint is near a limit, turns it back on
    /// otherwise (see [`Body::limits_if_only_constraint`]).
    #[inline]
    fn skip_constraints_while_clear(&mut self) {
        let Some(limits) = &self.limits else {
            return;
        };
        let clear = limits.all_clear(self.data.qpos());
        let bit = MjtDisableBit::mjDSBL_CONSTRAINT as i32;
        let opt = self.data.model_opt_mut();
        if clear {
            opt.disableflags |= bit;
        } else {
            opt.disableflags &= !bit;
        }
        self.constraint_free_steps += clear as u64;
    }

    /// The constraint stage back on, for everything but a step.
    fn constraints_on(&mut self) {
        if self.limits.is_some() {
            self.data.model_opt_mut().disableflags &= !(MjtDisableBit::mjDSBL_CONSTRAINT as i32);
        }
    }

    /// What `mj_step` skips in this model and why, for reports ("collision detection (no geom can
    /// collide)", ...).
    pub fn skipped_stages(&self) -> Vec<&'static str> {
        let mut stages = Vec::new();
        if self.collisions_skipped {
            stages.push("collision detection (no geom can collide)");
        }
        if self.frictionloss_skipped {
            stages.push("friction-loss constraints (nothing has friction loss)");
        }
        if self.limits.is_some() {
            stages.push(
                "constraint stage while every joint is clear of its limits (the only constraints)",
            );
        }
        stages
    }

    /// Whether `mj_step` skips the constraint stage while every joint is clear of its limits.
    pub fn constraints_skipped_while_clear(&self) -> bool {
        self.limits.is_some()
    }

    /// How many steps skipped the constraint stage (every joint clear of its limits).
    pub fn constraint_free_steps(&self) -> u64 {
        self.constraint_free_steps
    }

    /// Turns MuJoCo's friction-loss constraints off (`mjDSBL_FRICTIONLOSS`) when no degree of
    /// freedom and no tendon has friction loss: MuJoCo would still scan them every step to make no
    /// constraint row.
    fn skip_absent_frictionloss(&mut self) {
        let m = self.model().ffi();
        let all_zero = |p: *const f64, n: i64| {
            // SAFETY: `p` is an mjModel array of `n` numbers (or null when n is 0)
            p.is_null()
                || unsafe { std::slice::from_raw_parts(p, n.max(0) as usize) }
                    .iter()
                    .all(|&x| x == 0.0)
        };
        let none = all_zero(m.dof_frictionloss, m.nv) && all_zero(m.tendon_frictionloss, m.ntendon);
        let bit = MjtDisableBit::mjDSBL_FRICTIONLOSS as i32;
        let opt = self.data.model_opt_mut();
        if none && opt.disableflags & bit == 0 {
            opt.disableflags |= bit;
            self.frictionloss_skipped = true;
        }
    }

    /// Turns MuJoCo's collision detection off (`mjDSBL_CONTACT`) when the model cannot make a
    /// contact: no explicit `<pair>`, no flex, and no geom whose `contype` meets any geom's
    /// `conaffinity` (MuJoCo's filter for a pair is `contype1 & conaffinity2 || contype2 &
    /// conaffinity1`, so with `OR(contype) & OR(conaffinity) == 0` no pair passes). MuJoCo would
    /// still run its broad phase every step to find no contact (a fifth of `mj_step` for the rat
    /// leg, whose geoms are visual only); without it every number is the same. A model that can
    /// collide, or that disables contacts itself, is left as it is.
    fn skip_impossible_collisions(&mut self) {
        let m = self.model().ffi();
        let ngeom = m.ngeom.max(0) as usize;
        if m.npair != 0 || m.nflex != 0 || m.geom_contype.is_null() || m.geom_conaffinity.is_null()
        {
            return;
        }
        // SAFETY: mjModel's geom_contype and geom_conaffinity hold ngeom ints each
        let (contype, conaffinity) = unsafe {
            (
                std::slice::from_raw_parts(m.geom_contype, ngeom),
                std::slice::from_raw_parts(m.geom_conaffinity, ngeom),
            )
        };
        let any = |bits: &[i32]| bits.iter().fold(0, |acc, b| acc | b);
        let contact = MjtDisableBit::mjDSBL_CONTACT as i32;
        let opt = self.data.model_opt_mut();
        if any(contype) & any(conaffinity) == 0 && opt.disableflags & contact == 0 {
            opt.disableflags |= contact;
            self.collisions_skipped = true;
        }
    }

    /// Whether collision detection is skipped because no contact is possible.
    pub fn collisions_skipped(&self) -> bool {
        self.collisions_skipped
    }

    /// Whether friction-loss constraints are skipped because nothing has friction loss.
    pub fn frictionloss_skipped(&self) -> bool {
        self.frictionloss_skipped
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn model(&self) -> &MjModel {
        self.data.model()
    }

    pub fn count(&self, kind: ObjectKind) -> usize {
        let m = self.model().ffi();
        let n = match kind {
            ObjectKind::Actuator => m.nu,
            ObjectKind::Tendon => m.ntendon,
            ObjectKind::Joint => m.njnt,
            ObjectKind::Sensor => m.nsensor,
            ObjectKind::Keyframe => m.nkey,
        };
        n.max(0) as usize
    }

    /// Names of all objects of a kind, in id order (unnamed objects are listed as `#id`).
    pub fn names(&self, kind: ObjectKind) -> Vec<String> {
        (0..self.count(kind))
            .map(|i| {
                self.model()
                    .id_to_name(kind.obj(), i)
                    .map_or_else(|| format!("#{i}"), str::to_string)
            })
            .collect()
    }

    /// The id of a named object, or an error that lists the names there are.
    pub fn id(&self, kind: ObjectKind, name: &str) -> Result<usize, BodyError> {
        match self.model().name_to_id(kind.obj(), name) {
            Some(id) if id < self.count(kind) => Ok(id),
            _ => Err(BodyError::UnknownName {
                kind,
                name: name.to_string(),
                message: names::unknown(kind.noun(), name, &self.names(kind)),
            }),
        }
    }

    fn one_dof_joint(&self, name: &str) -> Result<usize, BodyError> {
        let id = self.id(ObjectKind::Joint, name)?;
        let ty = self.model().jnt_type()[id];
        if ty == mjtJoint::mjJNT_HINGE || ty == mjtJoint::mjJNT_SLIDE {
            Ok(id)
        } else {
            Err(BodyError::Unsupported(format!(
                "joint `{name}` is a {} joint; only hinge and slide joints have one angle or position",
                if ty == mjtJoint::mjJNT_BALL {
                    "ball"
                } else {
                    "free"
                }
            )))
        }
    }

    pub fn tendon_length_probe(&self, tendon: &str) -> Result<Probe, BodyError> {
        Ok(Probe::TendonLength(self.id(ObjectKind::Tendon, tendon)?))
    }
    pub fn tendon_velocity_probe(&self, tendon: &str) -> Result<Probe, BodyError> {
        Ok(Probe::TendonVelocity(self.id(ObjectKind::Tendon, tendon)?))
    }
    pub fn joint_position_probe(&self, joint: &str) -> Result<Probe, BodyError> {
        let id = self.one_dof_joint(joint)?;
        Ok(Probe::JointPosition(
            self.model().jnt_qposadr()[id] as usize,
        ))
    }
    pub fn joint_velocity_probe(&self, joint: &str) -> Result<Probe, BodyError> {
        let id = self.one_dof_joint(joint)?;
        Ok(Probe::JointVelocity(self.model().jnt_dofadr()[id] as usize))
    }
    pub fn actuator_force_probe(&self, actuator: &str) -> Result<Probe, BodyError> {
        Ok(Probe::ActuatorForce(
            self.id(ObjectKind::Actuator, actuator)?,
        ))
    }
    /// Scalar `index` (0-based) of a named sensor's output.
    pub fn sensor_probe(&self, sensor: &str, index: usize) -> Result<Probe, BodyError> {
        let id = self.id(ObjectKind::Sensor, sensor)?;
        let dim = self.model().sensor_dim()[id] as usize;
        if index >= dim {
            return Err(BodyError::Unsupported(format!(
                "sensor `{sensor}` has {dim} value(s); index {index} is out of range"
            )));
        }
        Ok(Probe::Sensor(
            self.model().sensor_adr()[id] as usize + index,
        ))
    }

    /// Whether a probe's value is final after [`Body::step1`]: the second half of the step leaves it
    /// as it is, so after `mj_step1` it already equals what `mj_step` leaves. Tendon lengths and
    /// velocities (computed with positions and velocities) and position- or velocity-stage sensors
    /// are; joint positions and velocities (integrated), actuator forces and acceleration-stage
    /// sensors are not.
    pub fn final_after_step1(&self, probe: Probe) -> bool {
        match probe {
            Probe::TendonLength(_) | Probe::TendonVelocity(_) => true,
            Probe::JointPosition(_) | Probe::JointVelocity(_) | Probe::ActuatorForce(_) => false,
            Probe::Sensor(adr) => {
                let m = self.model();
                let (adrs, dims) = (m.sensor_adr(), m.sensor_dim());
                let stages = m.sensor_needstage();
                let holds = |i: &usize| {
                    let start = adrs[*i].max(0) as usize;
                    (start..start + dims[*i].max(0) as usize).contains(&adr)
                };
                (0..self.count(ObjectKind::Sensor))
                    .find(holds)
                    .is_some_and(|i| {
                        stages[i] == mjtStage::mjSTAGE_POS || stages[i] == mjtStage::mjSTAGE_VEL
                    })
            }
        }
    }

    /// Whether a tendon probe reads a length in metres (m, m/s): a spatial tendon, not a fixed one
    /// (a fixed tendon's length is a sum of joint positions, so rad over hinges).
    pub fn tendon_in_metres(&self, probe: Probe) -> bool {
        let (Probe::TendonLength(i) | Probe::TendonVelocity(i)) = probe else {
            return false;
        };
        let m = self.model();
        let (adr, num, wraps) = (m.tendon_adr()[i], m.tendon_num()[i], m.wrap_type());
        let path = adr.max(0) as usize..(adr.max(0) + num.max(0)) as usize;
        !path
            .into_iter()
            .any(|w| wraps.get(w) == Some(&mujoco_rs::mujoco_c::mjtWrap::mjWRAP_JOINT))
    }

    /// The unit of an actuator-force probe (`actuator_force`, in the actuator's transmission
    /// space): N through a spatial tendon, a slide joint or a slider-crank, N·m through a hinge;
    /// `None` for other transmissions (a fixed tendon, a site, a body, …) and other probes.
    pub fn actuator_force_unit(&self, probe: Probe) -> Option<&'static str> {
        use mujoco_rs::mujoco_c::mjtTrn;
        let Probe::ActuatorForce(i) = probe else {
            return None;
        };
        let m = self.model();
        let target = usize::try_from(*m.actuator_trnid().get(i)?.first()?).ok()?;
        match *m.actuator_trntype().get(i)? {
            mjtTrn::mjTRN_TENDON => self
                .tendon_in_metres(Probe::TendonLength(target))
                .then_some("N"),
            mjtTrn::mjTRN_JOINT => match *m.jnt_type().get(target)? {
                mjtJoint::mjJNT_SLIDE => Some("N"),
                mjtJoint::mjJNT_HINGE => Some("N·m"),
                _ => None,
            },
            mjtTrn::mjTRN_SLIDERCRANK => Some("N"),
            _ => None,
        }
    }

    /// Whether a joint probe reads a slide joint (m, m/s) rather than a hinge (rad, rad/s).
    pub fn joint_is_slide(&self, probe: Probe) -> bool {
        let m = self.model();
        let (types, qpos, dof) = (m.jnt_type(), m.jnt_qposadr(), m.jnt_dofadr());
        let at = |j: usize| match probe {
            Probe::JointPosition(a) => qpos[j] >= 0 && qpos[j] as usize == a,
            Probe::JointVelocity(a) => dof[j] >= 0 && dof[j] as usize == a,
            _ => false,
        };
        (0..types.len()).any(|j| at(j) && types[j] == mjtJoint::mjJNT_SLIDE)
    }

    /// Whether [`Body::step1`] then [`Body::step2`] is the same step as [`Body::step`]: true for
    /// every integrator but RK4 (whose `mj_step2` takes an Euler step).
    pub fn steps_in_halves(&self) -> bool {
        self.model().opt().integrator != mjtIntegrator::mjINT_RK4 as i32
    }

    /// The current value of a probe.
    #[inline]
    pub fn read(&self, probe: Probe) -> f64 {
        match probe {
            Probe::TendonLength(i) => self.data.ten_length()[i],
            Probe::TendonVelocity(i) => self.data.ten_velocity()[i],
            Probe::JointPosition(a) => self.data.qpos()[a],
            Probe::JointVelocity(a) => self.data.qvel()[a],
            Probe::ActuatorForce(i) => self.data.actuator_force()[i],
            Probe::Sensor(a) => self.data.sensordata()[a],
        }
    }

    /// Where a probe's value lives in mjData, or `None` if its index is out of range. The address
    /// stays valid while this `Body` lives: MuJoCo allocates every mjData array once (mj_makeData),
    /// and reset, forward and step only write into them. For the coupling loop, which reads these
    /// values every step without going through [`Body::read`].
    pub fn address(&self, probe: Probe) -> Option<NonNull<f64>> {
        let m = self.model().ffi();
        let d = self.data.ffi();
        let (base, index, len) = match probe {
            Probe::TendonLength(i) => (d.ten_length, i, m.ntendon),
            Probe::TendonVelocity(i) => (d.ten_velocity, i, m.ntendon),
            Probe::JointPosition(a) => (d.qpos, a, m.nq),
            Probe::JointVelocity(a) => (d.qvel, a, m.nv),
            Probe::ActuatorForce(i) => (d.actuator_force, i, m.nu),
            Probe::Sensor(a) => (d.sensordata, a, m.nsensordata),
        };
        element(base, index, len)
    }

    /// Where actuator `id`'s control lives in mjData (see [`Body::address`]).
    pub fn ctrl_address(&mut self, id: usize) -> Option<NonNull<f64>> {
        element(self.data.ffi().ctrl, id, self.model().ffi().nu)
    }

    pub fn tendon_length(&self, tendon: &str) -> Result<f64, BodyError> {
        Ok(self.read(self.tendon_length_probe(tendon)?))
    }
    pub fn joint_position(&self, joint: &str) -> Result<f64, BodyError> {
        Ok(self.read(self.joint_position_probe(joint)?))
    }

    /// Sets actuator `id`'s control (for a tendon motor with gear −1: the pulling tension in N).
    #[inline]
    pub fn set_ctrl(&mut self, id: usize, value: f64) {
        self.data.ctrl_mut()[id] = value;
    }

    pub fn ctrl(&self, id: usize) -> f64 {
        self.data.ctrl()[id]
    }

    /// Whether MuJoCo acts on the actuator with earlier controls (a `delay`: its history buffer)
    /// rather than the current `ctrl`.
    pub fn actuator_has_delay(&self, id: usize) -> bool {
        self.model().actuator_historyadr()[id] >= 0
    }

    /// The range MuJoCo clips the actuator's control to: its ctrlrange when it is ctrllimited and
    /// the model does not turn clipping off (`<flag clampctrl="disable"/>`), else `None`.
    pub fn ctrl_range(&self, id: usize) -> Option<(f64, f64)> {
        let m = self.model();
        let clamps = m.opt().disableflags & MjtDisableBit::mjDSBL_CLAMPCTRL as i32 == 0;
        if clamps && m.actuator_ctrllimited()[id] {
            let r = m.actuator_ctrlrange()[id];
            Some((r[0], r[1]))
        } else {
            None
        }
    }

    /// Sets the position of a one-degree-of-freedom joint (use [`Body::forward`] afterwards).
    pub fn set_joint_position(&mut self, joint: &str, value: f64) -> Result<(), BodyError> {
        let Probe::JointPosition(adr) = self.joint_position_probe(joint)? else {
            unreachable!()
        };
        self.data.qpos_mut()[adr] = value;
        Ok(())
    }

    /// `mj_step`: one time step of `timestep()` seconds.
    #[inline]
    pub fn step(&mut self) {
        self.skip_constraints_while_clear();
        self.data.step();
    }

    /// `mj_step1`: the first half of [`Body::step`], everything that does not depend on the
    /// controls (positions, tendon lengths, velocities, their sensors). [`Body::step2`] then
    /// completes the step: the two halves compute exactly what `mj_step` computes (MuJoCo's Euler
    /// and implicit integrators; RK4 steps as Euler this way).
    #[inline]
    pub fn step1(&mut self) {
        self.skip_constraints_while_clear();
        self.data.step1();
    }

    /// `mj_step2`: the second half of the step begun by [`Body::step1`] (actuation, acceleration,
    /// constraints, integration).
    #[inline]
    pub fn step2(&mut self) {
        self.data.step2();
    }

    /// An error if MuJoCo has met a NaN, infinite or huge value since the last [`Body::reset`]: a
    /// bad joint position, velocity or acceleration makes `mj_step` reset the whole simulation
    /// (`mj_resetData`) and a bad control is set to zero, so the run would go on with other numbers
    /// than it computed. `step` is the number of the `mj_step` (from 1), for the message.
    pub fn check_stable(&self, step: u64) -> Result<(), BodyError> {
        let warnings = &self.data.ffi().warning;
        // every step: the four counters first, the messages only when one has counted
        let counted = |k: mjtWarning| warnings[k as usize].number > 0;
        if !(counted(mjtWarning::mjWARN_BADQPOS)
            || counted(mjtWarning::mjWARN_BADQVEL)
            || counted(mjtWarning::mjWARN_BADQACC)
            || counted(mjtWarning::mjWARN_BADCTRL))
        {
            return Ok(());
        }
        let kinds = [
            (mjtWarning::mjWARN_BADQPOS, "joint position", "dof", true),
            (mjtWarning::mjWARN_BADQVEL, "joint velocity", "dof", true),
            (mjtWarning::mjWARN_BADQACC, "acceleration", "dof", true),
            (mjtWarning::mjWARN_BADCTRL, "control", "actuator", false),
        ];
        for (kind, what, index, resets) in kinds {
            let w = &warnings[kind as usize];
            if w.number > 0 {
                let t = step as f64 * self.timestep();
                let effect = if resets {
                    "so MuJoCo reset the simulation"
                } else {
                    "so MuJoCo set it to zero"
                };
                // MuJoCo's info is a qpos index for positions, a dof index for velocities and
                // accelerations, an actuator index for controls
                let place = match (kind, index) {
                    (_, "actuator") => self.actuator_label(w.lastinfo),
                    (mjtWarning::mjWARN_BADQPOS, _) => self.qpos_label(w.lastinfo),
                    _ => self.dof_label(w.lastinfo),
                };
                return Err(BodyError::Unstable(format!(
                    "{}: MuJoCo step {step} (t = {t:.6} s) met a NaN, infinite or huge {what} ({place}), {effect}: the body became unstable (a smaller timestep, more damping or smaller forces may help)",
                    self.path.display(),
                )));
            }
        }
        Ok(())
    }

    /// "actuator `slide_m`" for MuJoCo's actuator index (`actuator 4` when it has no name).
    fn actuator_label(&self, id: i32) -> String {
        match usize::try_from(id)
            .ok()
            .and_then(|i| self.names(ObjectKind::Actuator).get(i).cloned())
        {
            Some(name) if !name.starts_with('#') => format!("actuator `{name}`"),
            _ => format!("actuator {id}"),
        }
    }

    /// "qpos 3 of joint `elbow`" for an index into qpos (a free or ball joint has several).
    fn qpos_label(&self, index: i32) -> String {
        let m = self.model().ffi();
        let joints = usize::try_from(m.njnt).unwrap_or(0);
        // the last joint whose first qpos is at or before the index
        let joint = (0..joints).rev().find(|&j| {
            // SAFETY: jnt_qposadr has njnt entries
            unsafe { *m.jnt_qposadr.add(j) <= index }
        });
        let name = joint.and_then(|j| self.names(ObjectKind::Joint).get(j).cloned());
        match name {
            Some(name) if index >= 0 && !name.starts_with('#') => {
                format!("qpos {index} of joint `{name}`")
            }
            _ => format!("qpos {index}"),
        }
    }

    /// "dof 3 of joint `elbow`" for MuJoCo's dof index.
    fn dof_label(&self, dof: i32) -> String {
        let m = self.model().ffi();
        let joint = (0..m.nv).contains(&i64::from(dof)).then(|| {
            // SAFETY: dof_jntid has nv entries and dof is within [0, nv)
            unsafe { *m.dof_jntid.add(dof as usize) }
        });
        let name = joint
            .and_then(|j| usize::try_from(j).ok())
            .and_then(|j| self.names(ObjectKind::Joint).get(j).cloned());
        match name {
            Some(name) if !name.starts_with('#') => format!("dof {dof} of joint `{name}`"),
            _ => format!("dof {dof}"),
        }
    }

    /// `mj_forward`: recompute positions, tendon lengths, forces and sensors without advancing time.
    pub fn forward(&mut self) {
        self.constraints_on();
        self.data.forward();
    }

    /// Back to the model's initial state (qpos0, zero velocity and controls, time 0).
    pub fn reset(&mut self) {
        self.data.reset();
    }

    /// Back to the initial state, then (`Some(id)`) to keyframe `id` of the MJCF
    /// (`mj_resetDataKeyframe`: its time, positions, velocities, controls, …).
    pub fn reset_to(&mut self, keyframe: Option<usize>) -> Result<(), BodyError> {
        self.data.reset();
        match keyframe {
            None => Ok(()),
            Some(id) => self.data.reset_keyframe(id).map_err(|e| {
                BodyError::Unsupported(format!("{}: keyframe #{id}: {e}", self.path.display()))
            }),
        }
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.data.ffi().time
    }

    /// `opt.timestep`, s.
    pub fn timestep(&self) -> f64 {
        self.model().opt().timestep
    }
}

/// MuJoCo's whole message for an MJCF file that does not load. mujoco-rs keeps only its first 99
/// characters (an XML error loses the element's name), so the file is given to `mj_loadXML` once
/// more with room for the whole message.
fn load_error(path: &Path, error: MjModelError) -> String {
    let short = error.to_string().trim().to_string();
    let Some(c_path) = path.to_str().and_then(|p| std::ffi::CString::new(p).ok()) else {
        return short;
    };
    let mut message = vec![0 as std::os::raw::c_char; 4096];
    // SAFETY: a NUL-terminated path, no VFS, and a buffer of the size given; a model that loads
    // this time after all is freed at once
    let model = unsafe {
        mujoco_rs::mujoco_c::mj_loadXML(
            c_path.as_ptr(),
            std::ptr::null(),
            message.as_mut_ptr(),
            message.len() as std::os::raw::c_int,
        )
    };
    if !model.is_null() {
        // SAFETY: the model MuJoCo just made, used nowhere else
        unsafe { mujoco_rs::mujoco_c::mj_deleteModel(model) };
        return short;
    }
    // SAFETY: MuJoCo writes a NUL-terminated message into the buffer (zeroed beforehand)
    let whole = unsafe { std::ffi::CStr::from_ptr(message.as_ptr()) };
    match whole.to_string_lossy().trim() {
        "" => short,
        whole => whole.to_string(),
    }
}

/// Sends MuJoCo's warnings to stderr only. MuJoCo's own handler also appends them to
/// `MUJOCO_LOG.TXT` in the current directory, which would leave a stray file wherever a run was
/// started; sinew turns the warnings that matter into errors of its own ([`Body::check_stable`]).
fn warnings_to_stderr() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // SAFETY: MuJoCo reads this hook when it warns; it is set once, before any model of this
        // process steps, and the handler is a plain function valid for the whole process
        unsafe { mujoco_rs::mujoco_c::mju_user_warning = Some(print_warning) };
    });
}

/// MuJoCo's warning hook: `message` is a NUL-terminated string MuJoCo owns for the call.
unsafe extern "C" fn print_warning(message: *const std::os::raw::c_char) {
    use std::io::Write;
    if message.is_null() {
        return;
    }
    // SAFETY: MuJoCo passes a valid NUL-terminated string
    let text = unsafe { std::ffi::CStr::from_ptr(message) }.to_string_lossy();
    // a closed stderr is no reason to stop the simulation
    let _ = writeln!(std::io::stderr(), "MuJoCo warning: {text}");
}

/// `base + index` if `index < len` (mjData's arrays are C arrays of `len` numbers).
fn element(base: *mut f64, index: usize, len: i64) -> Option<NonNull<f64>> {
    if base.is_null() || index >= len.max(0) as usize {
        return None;
    }
    // SAFETY: `base` points to an array of `len` numbers and `index < len`, so the result stays
    // inside that allocation.
    NonNull::new(unsafe { base.add(index) })
}
