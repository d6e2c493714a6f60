//! The co-simulation loop: the neural simulator and MuJoCo advanced together.
//!
//! Order inside one coupling step (docs/paper-models.md §1, §9.2): read the neural forces → write the
//! actuator controls → read the body quantities (tendon lengths …) → write them into the neural
//! variables → advance the neural simulator one step → `mj_step` once. With `mujoco_every = k` the
//! first four happen once every k neural steps and `mj_step` (timestep k·dt) runs after the k-th, so
//! the controls and the sensed values are held over the interval. `mj_forward` runs once before the
//! loop so tendon lengths are valid at the first step.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::ptr::NonNull;
use std::time::Instant;

use super::clock::{self, Ticks};
use super::link::{Link, LinkError, LinkFile, Mapped, Record};
use super::mujoco::{Body, BodyError, ObjectKind};
use super::plan::Plan;
use crate::out::{self, FigureSpec, Spike, Traces};

/// What the loop needs from the neural simulator. `crate::sim::Simulation` implements it; tests use
/// small fakes.
///
/// # Safety
///
/// The trait is unsafe to implement because of [`NeuralSide::address`]: an address it returns must
/// stay valid, fixed and unaliased by Rust references for as long as the implementor lives, and
/// `get`/`set` of that variable must be plain loads and stores there. The loop writes through it.
/// Implementors that keep the default `address` (always `None`) have nothing to uphold.
pub unsafe trait NeuralSide {
    /// A resolved variable reference.
    type Var: Copy;
    /// Resolves a variable reference such as `extensor_force.F`; the error says what exists.
    fn resolve(&self, name: &str) -> Result<Self::Var, String>;
    /// Names to suggest from when `resolve` fails (optional).
    fn known_variables(&self) -> Vec<String> {
        Vec::new()
    }
    fn get(&self, var: Self::Var) -> f64;
    fn set(&mut self, var: Self::Var, value: f64);
    /// Where `var` is stored, if that address stays valid and fixed while `self` lives and `get` and
    /// `set` only read and write the number there. The loop then reads and writes it in place each
    /// step instead of calling `get` and `set` (see [`super::plan`]). The default, `None`, keeps the
    /// calls.
    fn address(&mut self, _var: Self::Var) -> Option<NonNull<f64>> {
        None
    }
    /// `finitialize`.
    fn initialize(&mut self) -> Result<(), String>;
    /// One fixed step (`fadvance`).
    fn step(&mut self) -> Result<(), String>;
    /// ms.
    fn t(&self) -> f64;
    /// ms.
    fn dt(&self) -> f64;
    /// ms.
    fn tstop(&self) -> f64;
    /// The neural recordings (time in ms), to be joined with the body's.
    fn traces(&self) -> Traces {
        Traces::default()
    }
    fn spikes(&self) -> Vec<Spike> {
        Vec::new()
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOptions {
    /// No progress bar.
    pub quiet: bool,
    /// Overrides the model's tstop (ms).
    pub tstop: Option<f64>,
    /// Which traces go into which figure panel (default: one panel per trace).
    pub figure: FigureSpec,
}

#[derive(Debug)]
pub enum CosimError {
    Link(LinkError),
    Body(BodyError),
    Neural(String),
    Io(std::io::Error),
    /// Ctrl-C: the loop stopped and no output was written.
    Interrupted {
        t: f64,
    },
}

impl fmt::Display for CosimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CosimError::Link(e) => write!(f, "{e}"),
            CosimError::Body(e) => write!(f, "{e}"),
            CosimError::Neural(e) => write!(f, "{e}"),
            CosimError::Io(e) => write!(f, "{e}"),
            CosimError::Interrupted { t } => {
                write!(f, "interrupted at t = {t} ms; no output was written")
            }
        }
    }
}

impl std::error::Error for CosimError {}

impl From<LinkError> for CosimError {
    fn from(e: LinkError) -> Self {
        CosimError::Link(e)
    }
}
impl From<BodyError> for CosimError {
    fn from(e: BodyError) -> Self {
        CosimError::Body(e)
    }
}
impl From<std::io::Error> for CosimError {
    fn from(e: std::io::Error) -> Self {
        if e.kind() == std::io::ErrorKind::Interrupted {
            CosimError::Interrupted { t: f64::NAN }
        } else {
            CosimError::Io(e)
        }
    }
}

/// Seconds of wall time spent in each part of the loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct TimeSplit {
    pub mujoco_s: f64,
    pub neural_s: f64,
    /// The rest of the loop: reading and writing the coupled values, recording the body, the
    /// progress bar.
    pub coupling_s: f64,
}

#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    pub steps: u64,
    pub mujoco_steps: u64,
    pub dt_ms: f64,
    pub mujoco_every: usize,
    pub tstop_ms: f64,
    /// Wall time of the loop, s.
    pub wall_s: f64,
    pub time_split: TimeSplit,
    pub spike_counts: BTreeMap<String, usize>,
    /// Further entries (model name, versions, analyses …).
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl Summary {
    /// The summary as summary.json writes it: the fields above, `extra` merged at the top level.
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let serde_json::Value::Object(map) = &mut v {
            map.remove("extra");
            for (k, x) in &self.extra {
                map.insert(k.clone(), x.clone());
            }
        }
        v
    }

    /// One line for the terminal: "MuJoCo 0.41 s (38 %), neural 0.52 s (48 %), coupling 0.15 s (14 %)".
    pub fn time_split_line(&self) -> String {
        let s = &self.time_split;
        let total = (s.mujoco_s + s.neural_s + s.coupling_s).max(f64::MIN_POSITIVE);
        let pc = |x: f64| 100.0 * x / total;
        format!(
            "{} steps in {:.3} s: MuJoCo {:.3} s ({:.0} %), neural {:.3} s ({:.0} %), coupling {:.3} s ({:.0} %)",
            self.steps,
            self.wall_s,
            s.mujoco_s,
            pc(s.mujoco_s),
            s.neural_s,
            pc(s.neural_s),
            s.coupling_s,
            pc(s.coupling_s)
        )
    }
}

/// What a co-simulation produced.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CosimResult {
    pub summary: Summary,
    /// Neural recordings joined with the body's (`[[record]]`s, sampled at the neural trace times).
    pub traces: Traces,
    pub spikes: Vec<Spike>,
}

/// The default body recordings when the linking file has no `[[record]]`: every hinge or slide joint
/// (named after the joint), every tendon length (`<tendon>_length`, m) and every actuator control
/// (`<actuator>_ctrl`).
pub fn default_records(body: &Body) -> Vec<Record> {
    let plain = |probe| Mapped {
        probe,
        scale: 1.0,
        offset: 0.0,
        reference: 0.0,
    };
    let mut out = Vec::new();
    for j in body.names(ObjectKind::Joint) {
        if let Ok(p) = body.joint_position_probe(&j) {
            out.push(Record {
                name: j,
                source: plain(p),
            });
        }
    }
    for t in body.names(ObjectKind::Tendon) {
        if let Ok(p) = body.tendon_length_probe(&t) {
            out.push(Record {
                name: format!("{t}_length"),
                source: plain(p),
            });
        }
    }
    out
}

/// Runs the loop for `nsteps` neural steps (0 = until the neural side's tstop). No files are written.
///
/// The loop goes interval by interval (one interval = `mujoco_every` neural steps, 1 in lockstep):
/// drive, sense, the interval's neural steps, `mj_step`, then the interval's body samples. The body
/// does not move during the neural steps, so the samples after all but the last step of an interval
/// are one reading taken before `mj_step`, and the last is read after it.
pub fn cosimulate<N: NeuralSide>(
    neural: &mut N,
    body: &mut Body,
    link: &Link<N::Var>,
    opts: &RunOptions,
) -> Result<CosimResult, CosimError> {
    let dt = neural.dt();
    let tstop = opts.tstop.unwrap_or_else(|| neural.tstop());
    let nsteps = (tstop / dt).round().max(0.0) as u64;
    let k = link.mujoco_every.max(1) as u64;
    let records: Vec<Record> = if link.records.is_empty() {
        default_records(body)
    } else {
        link.records.clone()
    };
    let ctrl_names: Vec<(String, usize)> = if link.records.is_empty() {
        link.drives
            .iter()
            .map(|d| (format!("{}_ctrl", d.actuator_name), d.actuator))
            .collect()
    } else {
        Vec::new()
    };
    let ctrl_ids: Vec<usize> = ctrl_names.iter().map(|(_, a)| *a).collect();
    let plan = Plan::new(neural, body, link, &records, &ctrl_ids)?;

    body.reset();
    body.forward();
    // the sensed values are in place before the neural initialisation (INITIAL blocks may use them)
    plan.sense(neural);
    neural.initialize().map_err(CosimError::Neural)?;

    let mut body_cols: Vec<Vec<f64>> =
        vec![Vec::with_capacity(nsteps as usize + 1); plan.columns()];
    // one body reading, pushed `times` times
    let mut row = vec![0.0; plan.columns()];
    let push = |cols: &mut [Vec<f64>], row: &[f64], times: u64| {
        for (c, &x) in cols.iter_mut().zip(row) {
            c.extend(std::iter::repeat_n(x, times as usize));
        }
    };
    plan.sample(&mut row);
    push(&mut body_cols, &row, 1);

    let progress = out::progress::Progress::new(nsteps, opts.quiet);
    let clock = Ticks::new();
    let (mut neural_ticks, mut mujoco_ticks) = (0u64, 0u64);
    let mut mujoco_steps = 0u64;
    let mut done = 0u64;
    let start = Instant::now();
    let start_tick = clock.now();
    // Three clock reads per interval (the TSC where it can be trusted, see `clock`): neural and
    // MuJoCo time are measured, the coupling is the rest of the loop.
    while done < nsteps {
        // a final incomplete interval does not step MuJoCo
        let len = k.min(nsteps - done);
        let stepped = len == k;
        plan.drive(neural);
        plan.sense(neural);
        if len > 1 || !stepped {
            // the body as the neural steps before the last one leave it: with the new controls
            plan.sample(&mut row);
        }
        let t1 = clock.now();
        for _ in 0..len {
            neural
                .step()
                .map_err(|e| CosimError::Neural(format!("at t = {} ms: {e}", neural.t())))?;
        }
        let t2 = clock.now();
        neural_ticks += t2.saturating_sub(t1);
        if stepped {
            body.step();
            mujoco_steps += 1;
            mujoco_ticks += clock.now().saturating_sub(t2);
            push(&mut body_cols, &row, len - 1);
            plan.sample(&mut row);
            push(&mut body_cols, &row, 1);
        } else {
            push(&mut body_cols, &row, len);
        }
        done += len;
        // the bar moves in whole blocks of its update period; Ctrl-C is checked every 256 steps
        // (or every interval, if longer)
        if done % out::progress::UPDATE_EVERY < len {
            progress.update(done - done % out::progress::UPDATE_EVERY);
        }
        if done % 256 < len && out::interrupt::requested() {
            progress.finish();
            return Err(CosimError::Interrupted { t: neural.t() });
        }
    }
    let loop_ticks = clock.now().saturating_sub(start_tick);
    let wall_s = start.elapsed().as_secs_f64();
    let per_tick = clock::seconds_per_tick(loop_ticks, wall_s);
    let mut split = TimeSplit {
        neural_s: neural_ticks as f64 * per_tick,
        mujoco_s: mujoco_ticks as f64 * per_tick,
        coupling_s: 0.0,
    };
    split.coupling_s = (wall_s - split.neural_s - split.mujoco_s).max(0.0);
    progress.finish();

    // join: the neural traces' times pick the body samples (one per neural step)
    let mut traces = neural.traces();
    if traces.t.is_empty() && traces.names.is_empty() {
        traces.t = (0..=nsteps).map(|i| i as f64 * dt).collect();
    }
    let index: Vec<usize> = traces
        .t
        .iter()
        .map(|t| ((t / dt).round().max(0.0) as usize).min(nsteps as usize))
        .collect();
    // the usual case, one neural sample per step: the body columns are used as they are
    let every_step =
        index.len() == nsteps as usize + 1 && index.iter().enumerate().all(|(i, &j)| i == j);
    let names = records
        .iter()
        .map(|r| r.name.clone())
        .chain(ctrl_names.iter().map(|(n, _)| n.clone()));
    for (name, col) in names.zip(body_cols) {
        if traces.names.contains(&name) {
            return Err(CosimError::Neural(format!(
                "the body recording `{name}` has the same name as a neural recording; rename one of them"
            )));
        }
        let col = if every_step {
            col
        } else {
            index.iter().map(|&i| col[i]).collect()
        };
        traces.push(name, col);
    }
    let spikes = neural.spikes();
    let mut spike_counts = BTreeMap::new();
    for s in &spikes {
        *spike_counts.entry(s.source.clone()).or_insert(0) += 1;
    }
    let summary = Summary {
        steps: nsteps,
        mujoco_steps,
        dt_ms: dt,
        mujoco_every: link.mujoco_every,
        tstop_ms: tstop,
        wall_s,
        time_split: split,
        spike_counts,
        extra: serde_json::Map::new(),
    };
    Ok(CosimResult {
        summary,
        traces,
        spikes,
    })
}

/// Loads `model_dir/link.toml` and its MJCF, resolves the links against `neural`, runs the loop and,
/// when `out` is given, writes the run's files there (all or nothing).
pub fn run_linked_with<N: NeuralSide>(
    neural: &mut N,
    model_dir: &Path,
    out_dir: Option<&Path>,
    opts: &RunOptions,
) -> Result<CosimResult, CosimError> {
    let parsed = LinkFile::load(&model_dir.join("link.toml"))?;
    let mut body = Body::load(&parsed.mjcf_path()).map_err(|e| match e {
        BodyError::Load { path, message } => CosimError::Link(LinkError {
            file: parsed.path.clone(),
            line_col: None,
            message: format!(
                "mjcf = \"{}\": cannot load {}: {message}",
                parsed.file.mjcf.get_ref(),
                path.display()
            ),
        }),
        other => CosimError::Body(other),
    })?;
    let link = parsed.resolve(&mut body, neural)?;
    // `[analysis]`: its names are checked against the columns the run will write, before the run
    let analysis = match &parsed.file.analysis {
        Some(spec) => {
            let mut columns = neural.traces().names;
            if link.records.is_empty() {
                columns.extend(default_records(&body).into_iter().map(|r| r.name));
                columns.extend(
                    link.drives
                        .iter()
                        .map(|d| format!("{}_ctrl", d.actuator_name)),
                );
            } else {
                columns.extend(link.records.iter().map(|r| r.name.clone()));
            }
            Some(spec.resolve(&parsed.path, &parsed.text, &columns)?)
        }
        None => None,
    };
    out::interrupt::install();
    let mut result = cosimulate(neural, &mut body, &link, opts)?;
    let mut figure = opts.figure.clone();
    if let Some(a) = &analysis {
        result.summary.extra.extend(a.summarize(&result.traces));
        a.add_derived_traces(&mut result.traces);
        figure = a.figure_spec(&opts.figure.title);
    }
    result.summary.extra.insert(
        "mjcf".into(),
        serde_json::Value::String(link.mjcf.display().to_string()),
    );
    if !opts.quiet {
        eprintln!("{}", result.summary.time_split_line());
    }
    if let Some(dir) = out_dir {
        out::write_run(
            dir,
            &result.traces,
            &result.spikes,
            &result.summary.to_json(),
            &figure,
        )?;
    }
    Ok(result)
}

/// Builds the neural side from `model_dir/model.toml` and runs [`run_linked_with`].
pub fn run_linked(
    model_dir: &Path,
    out_dir: &Path,
    opts: &RunOptions,
) -> Result<Summary, CosimError> {
    let mut sim = crate::sim::Simulation::from_model_file(&model_dir.join("model.toml"))
        .map_err(|e| CosimError::Neural(e.to_string()))?;
    Ok(run_linked_with(&mut sim, model_dir, Some(out_dir), opts)?.summary)
}
