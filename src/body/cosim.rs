//! The co-simulation loop: the neural simulator and MuJoCo advanced together.
//!
//! Order inside one coupling step (docs/paper-models.md §1, §9.2): read the neural forces → write the
//! actuator controls → read the body quantities (tendon lengths …) → write them into the neural
//! variables → advance the neural simulator one step → `mj_step` once. With `mujoco_every = k` the
//! first four happen once every k neural steps and `mj_step` (timestep k·dt) runs after the k-th, so
//! the controls and the sensed values are held over the interval. `mj_forward` runs once before the
//! loop so tendon lengths are valid at the first step.

use std::cell::UnsafeCell;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::ptr::NonNull;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::clock::{self, Ticks};
use super::link::{Link, LinkError, LinkFile, Mapped, Reading, Record};
use super::mujoco::{Body, BodyError, ObjectKind, Probe};
use super::plan::{BodyOps, NeuralOps, Plan};
use crate::out::{self, FigureSpec, PanelSpec, Spike, Traces};

/// What the loop needs from the neural simulator. `crate::sim::Simulation` implements it; tests use
/// small fakes.
///
/// # Safety
///
/// The trait is unsafe to implement because of [`NeuralSide::address`]: an address it returns must
/// stay valid, fixed and unaliased by Rust references for as long as the implementor lives, and
/// `get`/`set` of that variable must be plain loads and stores there. The loop writes through it.
/// Implementors that keep the default `address` (always `None`) have nothing to uphold.
pub unsafe trait NeuralSide: Send {
    /// A resolved variable reference (two references to one variable compare equal).
    type Var: Copy + Send + PartialEq;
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
    /// One fixed step (`fadvance`). An error says when it happened (`at t = … ms: …`): the loop
    /// reports it as it is.
    fn step(&mut self) -> Result<(), String>;
    /// ms.
    fn t(&self) -> f64;
    /// ms.
    fn dt(&self) -> f64;
    /// ms.
    fn tstop(&self) -> f64;
    /// Why the recorded traces are incomplete (the recorder ran out of memory), if they are.
    fn recording_error(&self) -> Option<String> {
        None
    }
    /// Whether the neural model itself plays a waveform into `var` (model.toml `[[play]]`,
    /// NEURON's Vector.play): its index there. A sense may not write such a variable too.
    fn played(&self, _var: Self::Var) -> Option<usize> {
        None
    }
    /// The neural recordings (time in ms), to be joined with the body's.
    fn traces(&self) -> Traces {
        Traces::default()
    }
    /// The names of the neural recordings (without `t`).
    fn trace_names(&self) -> Vec<String> {
        self.traces().names
    }
    /// The units of the neural recordings, in the order of [`NeuralSide::trace_names`] (`None`:
    /// not known; missing ones count as `None`), for summary.json's `units`.
    fn trace_units(&self) -> Vec<Option<String>> {
        Vec::new()
    }
    /// The neural recordings at the end of the run, moved out where the implementor can (a long
    /// recording is then not held twice while the outputs are written).
    fn take_traces(&mut self) -> Traces {
        self.traces()
    }
    /// The neural recordings are sampled once every this many steps (and after the
    /// initialisation); the body's samples are kept at the same steps.
    fn record_every(&self) -> u64 {
        1
    }
    fn spikes(&self) -> Vec<Spike> {
        Vec::new()
    }
    /// Whether the neural side itself writes `var` every step, so that a sensed value there would
    /// not last (link.toml refuses or warns). The default: not known, `None`.
    fn overwritten_each_step(&self, _var: Self::Var) -> Option<Overwritten> {
        None
    }
}

/// What the neural model itself writes into a variable every step.
#[derive(Debug, Clone, PartialEq)]
pub enum Overwritten {
    /// `i<ion>` at a place: the simulator sums it afresh from the mechanisms every step.
    IonCurrent { ion: String },
    /// An ASSIGNED variable (or a mechanism's own ion current) that one of the mechanism's
    /// per-step blocks (`block`, its NMODL name) assigns on every path through it.
    ByMechanism {
        mechanism: String,
        block: &'static str,
    },
    /// A PARAMETER that one of the mechanism's per-step blocks (`block`) assigns on every path.
    ParameterByMechanism {
        mechanism: String,
        block: &'static str,
    },
    /// A STATE: the mechanism's state update integrates it from its own value every step, so a
    /// sensed value becomes the start of that step's update and is replaced by its result.
    State { mechanism: String },
    /// The membrane potential of a section: the cable solve replaces it every step.
    MembranePotential,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOptions {
    /// No progress bar.
    pub quiet: bool,
    /// Overrides the model's tstop (ms).
    pub tstop: Option<f64>,
    /// Which traces go into which figure panel (default: one panel per trace).
    pub figure: FigureSpec,
    /// Overrides the linking file's `[coupling] threads` (1 or 2).
    pub threads: Option<usize>,
}

#[derive(Debug)]
pub enum CosimError {
    Link(LinkError),
    Body(BodyError),
    Neural(String),
    Io(std::io::Error),
    /// Ctrl-C or SIGTERM/SIGHUP: the loop stopped at `t` (ms), or (`None`) the outputs were being
    /// written; none was written.
    Interrupted {
        t: Option<f64>,
    },
}

impl fmt::Display for CosimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CosimError::Link(e) => write!(f, "{e}"),
            CosimError::Body(e) => write!(f, "{e}"),
            CosimError::Neural(e) => write!(f, "{e}"),
            CosimError::Io(e) => write!(f, "{e}"),
            CosimError::Interrupted { t: Some(t) } => write!(
                f,
                "{} at t = {t} ms; no output was written",
                out::interrupt::what()
            ),
            CosimError::Interrupted { t: None } => write!(
                f,
                "{} while the outputs were written; no output was written",
                out::interrupt::what()
            ),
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
            CosimError::Interrupted { t: None }
        } else {
            CosimError::Io(e)
        }
    }
}

/// Seconds of wall time spent in each part of the loop.
///
/// On one thread the three parts add up to the loop's wall time. On two threads the neural side
/// steps alongside MuJoCo: `neural_thread_s` of `neural_s` ran on the neural thread, overlapping
/// the rest, and `mujoco_s + coupling_s + wait_s + (neural_s - neural_thread_s)` is the wall time
/// (the last term is non-zero only if the run fell back to one thread).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct TimeSplit {
    pub mujoco_s: f64,
    pub neural_s: f64,
    /// The rest of the loop: reading and writing the coupled values, recording the body, the
    /// progress bar.
    pub coupling_s: f64,
    /// Two threads: the time MuJoCo's thread waited for the neural side to finish its steps (0 on
    /// one thread).
    pub wait_s: f64,
    /// The part of `neural_s` spent on the neural thread (0 on one thread).
    pub neural_thread_s: f64,
    /// 1 or 2.
    pub threads: usize,
    /// Two threads: the neural steps run on the neural thread (all of them unless the threads
    /// stalled on a busy machine and the run went on with one thread).
    pub steps_on_two_threads: u64,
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

    /// One line for the terminal: "MuJoCo 0.41 s (38 %), neural 0.52 s (48 %), coupling 0.15 s (14 %)",
    /// or on two threads "MuJoCo 0.47 s, coupling 0.02 s, waiting for the neural side 0.03 s; neural
    /// 0.38 s alongside MuJoCo".
    pub fn time_split_line(&self) -> String {
        let s = &self.time_split;
        if s.threads > 1 {
            let (fallback, one_thread) = if s.steps_on_two_threads < self.steps {
                (
                    format!(
                        " (the threads stalled, so {} steps ran on one thread)",
                        self.steps - s.steps_on_two_threads
                    ),
                    format!(
                        ", neural {:.3} s on one thread",
                        s.neural_s - s.neural_thread_s
                    ),
                )
            } else {
                (String::new(), String::new())
            };
            return format!(
                "{} steps in {:.3} s, the neural side on its own thread{fallback}: MuJoCo {:.3} s, coupling {:.3} s, waiting for the neural side {:.3} s{one_thread}; neural {:.3} s alongside MuJoCo",
                self.steps, self.wall_s, s.mujoco_s, s.coupling_s, s.wait_s, s.neural_thread_s
            );
        }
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
        read: Reading::Probe(probe),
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
    let ctrl_names = if link.records.is_empty() {
        default_ctrl_columns(link)
    } else {
        Vec::new()
    };
    // the body's columns join the neural ones in one table: names must be unique, and not `t`
    // (a linking file's own records were checked with their place in it; these are the defaults)
    let neural_traces = neural.trace_names();
    let body_columns = (records.iter().map(|r| &r.name)).chain(ctrl_names.iter().map(|(n, _)| n));
    for name in body_columns {
        if name == "t" || neural_traces.contains(name) {
            return Err(CosimError::Neural(format!(
                "the body's recording `{name}` (with no [[record]] in link.toml every joint, tendon length and driven actuator's control is recorded) has the name of {}; rename that, or list the body's records in link.toml",
                if name == "t" {
                    "the time column".to_string()
                } else {
                    "a recording of the neural model (model.toml [[record]])".to_string()
                }
            )));
        }
    }
    let ctrl_ids: Vec<usize> = ctrl_names.iter().map(|(_, a)| *a).collect();
    let plan = Plan::new(neural, body, link, &records, &ctrl_ids)?;

    body.reset_to(link.keyframe)?;
    body.forward();
    // the sensed values are in place before the neural initialisation (INITIAL blocks may use them)
    plan.sense(neural, &mut vec![0.0; plan.neural.senses()]);
    neural.initialize().map_err(CosimError::Neural)?;

    let threads = opts.threads.unwrap_or(link.threads).clamp(1, 2);
    let every = neural.record_every().max(1);
    let mut run = Loop::new(plan.columns(), k, nsteps, every, opts.quiet)?;
    plan.sample(&mut run.samples.row);
    run.samples.push(1);
    let start = Instant::now();
    let start_tick = run.clock.now();
    let outcome = if threads > 1 {
        run.two_threads(neural, body, &plan)
    } else {
        run.sequential(neural, body, &plan, None)
    };
    let loop_ticks = run.clock.now().saturating_sub(start_tick);
    let wall_s = start.elapsed().as_secs_f64();
    run.progress.finish();
    let outcome = outcome.map_err(|e| match e {
        CosimError::Neural(why) => CosimError::Neural(why + &wild_senses(neural, link)),
        e => e,
    });
    outcome?;
    if let Some(why) = neural.recording_error() {
        return Err(CosimError::Neural(format!(
            "{why}; {}; no output was written",
            out::limits::how_to_record_less("simulation.tstop or --tstop")
        )));
    }
    let split = run.split(loop_ticks, wall_s, threads);
    let (body_cols, mujoco_steps) = (run.samples.cols, run.mujoco_steps);

    // join: the body was sampled at the neural samples' steps, so the columns line up row by row
    let mut traces = neural.take_traces();
    if traces.t.is_empty() && traces.names.is_empty() {
        traces.t = (0..=nsteps)
            .step_by(every as usize)
            .map(|i| i as f64 * dt)
            .collect();
    }
    let names = records
        .iter()
        .map(|r| r.name.clone())
        .chain(ctrl_names.iter().map(|(n, _)| n.clone()));
    for (name, col) in names.zip(body_cols) {
        if col.len() != traces.t.len() {
            return Err(CosimError::Neural(format!(
                "internal error: the body's recording `{name}` has {} samples, the neural traces {}",
                col.len(),
                traces.t.len()
            )));
        }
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

/// For the error of a failed neural step: the sensed variables that hold a value that is not
/// finite or beyond ±1e15 (`""` when none does), since a value the body fed in is a likely cause.
fn wild_senses<N: NeuralSide>(neural: &N, link: &Link<N::Var>) -> String {
    let wild: Vec<String> = (link.senses.iter().enumerate())
        .flat_map(|(i, s)| {
            (s.targets.iter().zip(&s.target_names)).filter_map(move |(&var, name)| {
                let x = neural.get(var);
                (!x.is_finite() || x.abs() > 1e15)
                    .then(|| format!("{name} = {x:e} from sense #{} ({})", i + 1, s.label))
            })
        })
        .collect();
    if wild.is_empty() {
        return String::new();
    }
    format!(
        "; the body's senses last set {} (check the sense's scale and offset in {})",
        wild.join(", "),
        link.file.display()
    )
}

/// Stack of the neural thread of a two-thread run, bytes (reserved address space, not memory).
const NEURAL_THREAD_STACK: usize = 256 << 20;

/// The body recordings, one column each, and the reading that is pushed next. A reading is
/// offered for every neural step (and one for the initialisation) and kept at the steps the neural
/// recorder samples, every `every`-th.
struct BodySamples {
    cols: Vec<Vec<f64>>,
    row: Vec<f64>,
    every: u64,
    /// Readings offered so far (the initialisation's is number 0).
    offered: u64,
}

impl BodySamples {
    /// The last reading for the next `times` steps (0 in lockstep before `mj_step`: nothing to do).
    fn push(&mut self, times: u64) {
        let first = self.offered;
        self.offered += times;
        // the multiples of `every` in first .. offered
        let kept = self.offered.div_ceil(self.every) - first.div_ceil(self.every);
        match kept {
            0 => {}
            1 => {
                for (c, &x) in self.cols.iter_mut().zip(&self.row) {
                    c.push(x);
                }
            }
            _ => {
                for (c, &x) in self.cols.iter_mut().zip(&self.row) {
                    c.extend(std::iter::repeat_n(x, kept as usize));
                }
            }
        }
    }
}

/// The loop's running state, shared by its one- and two-thread forms: a two-thread run whose
/// threads stall (a busy machine) goes on with one thread from where it is.
struct Loop {
    k: u64,
    nsteps: u64,
    /// Neural steps done.
    done: u64,
    mujoco_steps: u64,
    samples: BodySamples,
    progress: out::progress::Progress,
    clock: Ticks,
    /// Neural steps on this thread.
    neural_ticks: u64,
    /// Neural steps on the neural thread (its own clock).
    neural_thread_ticks: u64,
    mujoco_ticks: u64,
    wait_ticks: u64,
    /// Neural steps run on the neural thread.
    parallel_steps: u64,
}

impl Loop {
    /// The body's sample columns are reserved for the whole run here, so that a run too long for
    /// the memory fails before it starts, with a message rather than an abort.
    fn new(
        columns: usize,
        k: u64,
        nsteps: u64,
        every: u64,
        quiet: bool,
    ) -> Result<Loop, CosimError> {
        let samples = nsteps / every + 1;
        let mut cols = Vec::with_capacity(columns);
        for _ in 0..columns {
            let mut col: Vec<f64> = Vec::new();
            col.try_reserve_exact(samples as usize).map_err(|_| {
                CosimError::Neural(format!(
                    "out of memory: the body's {columns} recorded columns of {samples} samples ({}) do not fit; {}",
                    out::limits::human_bytes(columns as u128 * u128::from(samples) * 8),
                    out::limits::how_to_record_less("simulation.tstop or --tstop")
                ))
            })?;
            cols.push(col);
        }
        Ok(Loop {
            k,
            nsteps,
            done: 0,
            mujoco_steps: 0,
            samples: BodySamples {
                cols,
                row: vec![0.0; columns],
                every,
                offered: 0,
            },
            progress: out::progress::Progress::new(nsteps, quiet),
            clock: Ticks::new(),
            neural_ticks: 0,
            neural_thread_ticks: 0,
            mujoco_ticks: 0,
            wait_ticks: 0,
            parallel_steps: 0,
        })
    }

    /// The next interval's neural steps, and whether MuJoCo steps after them (a final incomplete
    /// interval does not step MuJoCo).
    fn interval(&self) -> (u64, bool) {
        let len = self.k.min(self.nsteps - self.done);
        (len, len == self.k)
    }

    /// After an interval of `len` steps: the count, the progress bar (in whole blocks of its update
    /// period) and Ctrl-C (every 256 steps, or every interval if longer). True: stop, interrupted.
    fn finish_interval(&mut self, len: u64) -> bool {
        self.done += len;
        let done = self.done;
        if done % out::progress::UPDATE_EVERY < len {
            self.progress
                .update(done - done % out::progress::UPDATE_EVERY);
        }
        done % 256 < len && out::interrupt::requested()
    }

    /// Runs `f` (a MuJoCo call), counting its time as MuJoCo's.
    #[inline]
    /// Returns the clock's reading at the end, for a timing that follows right after.
    fn time_mujoco(&mut self, f: impl FnOnce()) -> u64 {
        let t = self.clock.now();
        f();
        let end = self.clock.now();
        self.mujoco_ticks += end.saturating_sub(t);
        end
    }

    /// `mj_step` and the body samples of an interval of `len` steps (see [`Loop::sample_after_step`]).
    fn step_body(
        &mut self,
        body: &mut Body,
        plan_body: &BodyOps,
        len: u64,
    ) -> Result<(), CosimError> {
        self.time_mujoco(|| body.step());
        self.sample_after_step(body, plan_body, len)
    }

    /// The body samples of an interval of `len` steps once its `mj_step` is done: the first
    /// `len - 1` are the reading in `samples.row` taken before the step. An error if MuJoCo met a
    /// bad value in the step ([`Body::check_stable`]).
    fn sample_after_step(
        &mut self,
        body: &Body,
        plan_body: &BodyOps,
        len: u64,
    ) -> Result<(), CosimError> {
        self.mujoco_steps += 1;
        body.check_stable(self.mujoco_steps)?;
        self.samples.push(len - 1);
        plan_body.sample(&mut self.samples.row);
        self.samples.push(1);
        Ok(())
    }

    /// MuJoCo and the neural side on one thread, one after the other, to the end of the run or,
    /// with `for_at_most`, until about that long has passed (checked every 256 steps).
    fn sequential<N: NeuralSide>(
        &mut self,
        neural: &mut N,
        body: &mut Body,
        plan: &Plan<N::Var>,
        for_at_most: Option<Duration>,
    ) -> Result<(), CosimError> {
        let mut drives = vec![0.0; plan.neural.drives()];
        let mut senses = vec![0.0; plan.neural.senses()];
        let started = Instant::now();
        while self.done < self.nsteps {
            if let Some(limit) = for_at_most
                && self.done % 256 < self.k
                && started.elapsed() > limit
            {
                return Ok(());
            }
            let (len, stepped) = self.interval();
            plan.drive(neural, &mut drives);
            plan.sense(neural, &mut senses);
            if len > 1 || !stepped {
                // the body as the neural steps before the last one leave it: with the new controls
                plan.sample(&mut self.samples.row);
            }
            let t = self.clock.now();
            for _ in 0..len {
                neural.step().map_err(CosimError::Neural)?;
            }
            self.neural_ticks += self.clock.now().saturating_sub(t);
            if stepped {
                self.step_body(body, &plan.body, len)?;
            } else {
                self.samples.push(len);
            }
            if self.finish_interval(len) {
                return Err(CosimError::Interrupted {
                    t: Some(neural.t()),
                });
            }
        }
        Ok(())
    }

    /// MuJoCo on this thread, the neural side on a thread of its own, stepping at the same time.
    ///
    /// Within an interval neither simulator needs the other's new state: the neural steps use the
    /// sensed values of the interval's start and `mj_step` the controls of its start. So each
    /// interval the two threads swap those numbers (the drives' values one way, the senses' the
    /// other) and step side by side. Every number is the one [`Loop::sequential`] computes: the
    /// same operations in the same order on each side.
    ///
    /// When every sensed quantity is final after `mj_step1` (tendon lengths, position and velocity
    /// sensors) the MuJoCo thread steps in the two halves `mj_step1` / `mj_step2` and hands the next
    /// interval's senses over between them (in lockstep, before it even needs the drives of this
    /// one). The neural thread then works one interval ahead of the controls MuJoCo is waiting for,
    /// so in lockstep neither thread waits for the other's round trip: a step costs about one
    /// `mj_step`.
    ///
    /// If the threads stall too long (the machine is busy; see [`too_stalled`]), this returns
    /// Ok(true) with steps left, for [`Loop::two_threads`] to go on with one thread.
    fn parallel<N: NeuralSide>(
        &mut self,
        neural: &mut N,
        body: &mut Body,
        plan: &Plan<N::Var>,
    ) -> Result<bool, CosimError> {
        let to_neural = Handoff::new(plan.neural.senses());
        let to_body = Handoff::new(plan.neural.drives());
        let halves = body.steps_in_halves() && plan.body.senses_final_after_step1();
        // round 0 of the drives and round 1 of the senses: the first interval's start
        // SAFETY: the neural thread has not started, nothing else reads the handoffs
        unsafe {
            plan.neural.read_drives(neural, to_body.values(0));
            plan.body.read_senses(to_neural.values(1));
        }
        to_neural.publish(1, self.interval().0, 0);
        let start_done = self.done;
        let (outcome, neural_ticks) = std::thread::scope(|scope| {
            let ops = NeuralOpsRef(&plan.neural);
            let (to_neural, to_body, side) = (&to_neural, &to_body, &mut *neural);
            // the stack of the CLI's worker thread (src/main.rs): a .mod recursion may go as deep
            // as its run-time limit allows (src/mech/recursion.rs), also in the interpreter
            let worker = std::thread::Builder::new()
                .stack_size(NEURAL_THREAD_STACK)
                .spawn_scoped(scope, move || neural_thread(side, ops, to_neural, to_body));
            let Ok(worker) = worker else {
                return (
                    Err(CosimError::Neural(
                        "cannot start the neural thread (--threads 1 runs without it)".into(),
                    )),
                    0,
                );
            };
            let outcome = {
                // however the body thread's part ends (a panic included), the neural thread stops
                let _stop = StopNeuralThread(to_neural);
                self.body_thread(body, &plan.body, to_neural, to_body, halves)
            };
            // a panic has already been reported through `to_body` (`FailOnUnwind`)
            (outcome, worker.join().unwrap_or(0))
        });
        self.neural_thread_ticks += neural_ticks;
        self.parallel_steps += self.done - start_done;
        match outcome {
            Ok(stalled) => Ok(stalled),
            // the neural thread may have run the next interval before it saw the stop
            Err(CosimError::Interrupted { .. }) => Err(CosimError::Interrupted {
                t: Some(self.done as f64 * neural.dt()),
            }),
            Err(e) => Err(e),
        }
    }

    /// The run on two threads ([`Loop::parallel`]). When the threads stall, the run goes on with
    /// one thread for a while and then tries two again: the i-th time for
    /// [`ONE_THREAD_FIRST`]·2^i, and after [`TWO_THREAD_TRIES`] tries on one thread to the end. So
    /// a moment's disturbance of a shared machine does not cost the rest of the run, and a machine
    /// that stays busy costs a stall budget only a few times. The numbers are the same either way.
    fn two_threads<N: NeuralSide>(
        &mut self,
        neural: &mut N,
        body: &mut Body,
        plan: &Plan<N::Var>,
    ) -> Result<(), CosimError> {
        for retry in 0..=TWO_THREAD_TRIES {
            if !self.parallel(neural, body, plan)? {
                return Ok(());
            }
            let one_thread = (retry < TWO_THREAD_TRIES).then(|| ONE_THREAD_FIRST * (1 << retry));
            self.sequential(neural, body, plan, one_thread)?;
            if self.done >= self.nsteps {
                return Ok(());
            }
        }
        Ok(())
    }

    /// The body thread's part of [`Loop::parallel`]. Round n: (`mj_step1` in lockstep with
    /// `halves`), wait for the drives' values of the interval's start (the neural thread's round
    /// n − 1), apply them, (`mj_step1` otherwise with `halves`), hand over the senses of interval
    /// n + 1 (round n + 1 for the neural thread), `mj_step2` (or the whole `mj_step`, and the
    /// senses after it, without `halves`). Ok(true): the threads stalled, go on with one.
    fn body_thread(
        &mut self,
        body: &mut Body,
        plan_body: &BodyOps,
        to_neural: &Handoff,
        to_body: &Handoff,
        halves: bool,
    ) -> Result<bool, CosimError> {
        let mut round = 0u64;
        let (mut stalled, started) = (Duration::ZERO, Instant::now());
        let mut stop = false;
        // MuJoCo's ticks at the last handover: the work sent with the next (see `Waited::stall`)
        let mut handed_over_at = self.mujoco_ticks;
        while self.done < self.nsteps && !stop {
            round += 1;
            let (len, stepped) = self.interval();
            // lockstep: no reading before the step, so its first half need not wait for the drives
            let step1_first = halves && stepped && len == 1;
            // the wait starts where the first half ends (one clock reading less per step)
            let t = if step1_first {
                to_body.prefetch(round - 1);
                self.time_mujoco(|| body.step1())
            } else {
                self.clock.now()
            };
            let waited = to_body.wait(round - 1);
            self.wait_ticks += self.clock.now().saturating_sub(t);
            if let Some(e) = to_body.failure() {
                return Err(CosimError::Neural(e));
            }
            // SAFETY: the neural thread published round − 1 and writes its slot again only after
            // the senses of round + 1, handed over below
            unsafe { plan_body.apply_drives(to_body.values(round - 1)) };
            if len > 1 || !stepped {
                // the body as the neural steps before the last one leave it: with the new controls
                plan_body.sample(&mut self.samples.row);
            }
            // the neural thread's stall time (µs) comes with its values
            stalled += waited.stall(&self.clock);
            let stalled_in_all = stalled + Duration::from_micros(waited.count);
            // the budget alone first, so a round without stalls reads no clock
            stop = stalled_in_all > STALL_BUDGET && too_stalled(stalled_in_all, started.elapsed());
            // the next interval's steps; 0 ends the neural thread (the run's end, or a stall)
            let next = if stop {
                0
            } else {
                self.k.min(self.nsteps - self.done - len)
            };
            let mut hand_over = |lp: &mut Loop| {
                // SAFETY: this slot's last values were round − 1's, which the neural thread read
                // before it published the drives waited for above
                unsafe { plan_body.read_senses(to_neural.values(round + 1)) };
                let work = lp.mujoco_ticks - handed_over_at;
                handed_over_at = lp.mujoco_ticks;
                to_neural.publish(round + 1, next, work);
            };
            if !stepped {
                hand_over(self);
                self.samples.push(len);
            } else if halves {
                if !step1_first {
                    self.time_mujoco(|| body.step1());
                }
                hand_over(self);
                self.time_mujoco(|| body.step2());
                self.sample_after_step(body, plan_body, len)?;
            } else {
                self.step_body(body, plan_body, len)?;
                hand_over(self);
            }
            if self.finish_interval(len) {
                return Err(CosimError::Interrupted { t: None });
            }
        }
        // the neural thread's last round: its steps are part of the run (or of the one-thread rest)
        let t = self.clock.now();
        to_body.wait(round);
        self.wait_ticks += self.clock.now().saturating_sub(t);
        if let Some(e) = to_body.failure() {
            return Err(CosimError::Neural(e));
        }
        Ok(stop && self.done < self.nsteps)
    }

    /// The time split, from the tick counts and the loop's wall time (see [`clock`]).
    fn split(&self, loop_ticks: u64, wall_s: f64, threads: usize) -> TimeSplit {
        let per_tick = clock::seconds_per_tick(loop_ticks, wall_s);
        let [here_s, there_s, mujoco_s, wait_s] = [
            self.neural_ticks,
            self.neural_thread_ticks,
            self.mujoco_ticks,
            self.wait_ticks,
        ]
        .map(|t| t as f64 * per_tick);
        // this thread's view: the neural thread's steps overlap MuJoCo's
        let coupling_s = wall_s - mujoco_s - wait_s - here_s;
        TimeSplit {
            mujoco_s,
            neural_s: here_s + there_s,
            coupling_s: coupling_s.max(0.0),
            wait_s,
            neural_thread_s: there_s,
            threads,
            steps_on_two_threads: self.parallel_steps,
        }
    }
}

/// Whether the threads have stalled too long to go on with two: stalls (waits more than a
/// millisecond longer than the partner's work in the round, on either thread; see [`stall_time`])
/// of more than [`STALL_BUDGET`] plus a tenth of the time the two threads have run. A healthy
/// round takes microseconds; a stall means a thread lost its CPU (to another process, or, in the
/// first milliseconds, to its partner before the scheduler moves one of them), so a run whose
/// stalls cost more than a tenth of its time is faster on one thread. The budget keeps one slow
/// start from deciding the whole run.
fn too_stalled(stalled: Duration, elapsed: Duration) -> bool {
    stalled > STALL_BUDGET + elapsed / 10
}

const STALL_BUDGET: Duration = Duration::from_millis(20);

/// `&NeuralOps` for the neural thread.
struct NeuralOpsRef<'a, V>(&'a NeuralOps<V>);

// SAFETY: while the neural thread runs, only it uses the plan's neural half (the body thread uses
// only the body half), and `NeuralOps` itself may move to that thread (it is `Send`).
unsafe impl<V: Send> Send for NeuralOpsRef<'_, V> {}

/// The neural thread of [`Loop::parallel`]: round after round, writes the sensed values, runs the
/// round's steps and hands back the drives' values (and its stall count), until a round of 0 steps
/// or a failure. Returns its ticks in the steps.
fn neural_thread<N: NeuralSide>(
    neural: &mut N,
    ops: NeuralOpsRef<'_, N::Var>,
    to_neural: &Handoff,
    to_body: &Handoff,
) -> u64 {
    // a panic below (none is expected) must not leave the body thread waiting
    let guard = FailOnUnwind(to_body);
    let clock = Ticks::new();
    let mut ticks = 0u64;
    let mut stalled = Duration::ZERO;
    let mut round = 0u64;
    loop {
        round += 1;
        let waited = to_neural.wait(round);
        stalled += waited.stall(&clock);
        let steps = waited.count;
        if steps == 0 {
            break;
        }
        // SAFETY: the body thread wrote this round's values before publishing it and writes this
        // slot again only for round + 2, after the drives of this round are published below
        unsafe { ops.0.write_senses(neural, to_neural.values(round)) };
        let t = clock.now();
        for _ in 0..steps {
            if let Err(e) = neural.step() {
                to_body.fail(e);
                std::mem::forget(guard);
                return ticks;
            }
        }
        let work = clock.now().saturating_sub(t);
        ticks += work;
        // SAFETY: this slot's last values were round − 2's, which the body thread applied before
        // it published the senses of this round
        unsafe { ops.0.read_drives(neural, to_body.values(round)) };
        to_body.publish(round, stalled.as_micros() as u64, work);
    }
    std::mem::forget(guard);
    ticks
}

/// Stops the neural thread when dropped: rounds of 0 steps, numbered past any it waits for.
struct StopNeuralThread<'a>(&'a Handoff);

impl Drop for StopNeuralThread<'_> {
    fn drop(&mut self) {
        for slot in &self.0.slots {
            slot.publish(u64::MAX, 0, 0);
        }
    }
}

/// Publishes a failure if the neural thread unwinds.
struct FailOnUnwind<'a>(&'a Handoff);

impl Drop for FailOnUnwind<'_> {
    fn drop(&mut self) {
        self.0.fail("the neural side panicked".into());
    }
}

/// One direction of the two-thread loop's swap: numbered rounds, each with a count and some numbers.
///
/// Round r goes through slot r mod 2. The writer fills the slot's values, then publishes the round
/// (a release store); the reader waits until it sees the round (an acquire load), then reads. The
/// loop lets a thread write a slot only after its partner has shown (by a round of its own) that it
/// is done with that slot's previous values, so the values are never written and read at once; two
/// slots let each thread hand over the next round while its partner may still be on this one.
struct Handoff {
    slots: [HandoffSlot; 2],
    len: usize,
    failed: AtomicBool,
    failure: Mutex<Option<String>>,
}

/// One slot of a [`Handoff`]. Round, count and up to [`INLINE_VALUES`] numbers share one cache line
/// (the slot is aligned to its own lines), so a handoff moves one line between the cores: the reader
/// gets the numbers with the round it was polling for. More numbers go to a vector on other lines.
#[repr(C, align(128))]
struct HandoffSlot {
    round: AtomicU64,
    count: AtomicU64,
    /// The writer's time working in the round it publishes (clock ticks): its partner tells a
    /// stall from a long round with it.
    work: AtomicU64,
    inline: UnsafeCell<[f64; INLINE_VALUES]>,
    spill: UnsafeCell<Vec<f64>>,
}

/// Numbers a [`HandoffSlot`] keeps in its first cache line (with round, count and work: 8 × 8 bytes).
const INLINE_VALUES: usize = 5;

// SAFETY: `inline` and `spill` are reached only through `Handoff::values`, whose callers keep to
// the turn-taking above; everything else is atomic or behind a mutex.
unsafe impl Sync for Handoff {}

impl HandoffSlot {
    fn new(len: usize) -> HandoffSlot {
        HandoffSlot {
            round: AtomicU64::new(0),
            count: AtomicU64::new(0),
            work: AtomicU64::new(0),
            inline: UnsafeCell::new([0.0; INLINE_VALUES]),
            spill: UnsafeCell::new(if len > INLINE_VALUES {
                vec![0.0; len]
            } else {
                Vec::new()
            }),
        }
    }

    fn publish(&self, round: u64, count: u64, work: u64) {
        self.count.store(count, Ordering::Relaxed);
        self.work.store(work, Ordering::Relaxed);
        self.round.store(round, Ordering::Release);
    }
}

impl Handoff {
    fn new(len: usize) -> Handoff {
        Handoff {
            slots: [HandoffSlot::new(len), HandoffSlot::new(len)],
            len,
            failed: AtomicBool::new(false),
            failure: Mutex::new(None),
        }
    }

    fn slot(&self, round: u64) -> &HandoffSlot {
        &self.slots[(round % 2) as usize]
    }

    /// The numbers of `round`'s slot.
    ///
    /// # Safety
    /// Only the thread whose turn it is on that slot may call this (see the type's comment), and
    /// it must not keep the slice past publishing.
    #[allow(clippy::mut_from_ref)]
    unsafe fn values(&self, round: u64) -> &mut [f64] {
        let slot = self.slot(round);
        // SAFETY: the caller has the turn, so no other reference to the numbers exists now
        unsafe {
            if self.len <= INLINE_VALUES {
                &mut (&mut *slot.inline.get())[..self.len]
            } else {
                &mut *slot.spill.get()
            }
        }
    }

    fn publish(&self, round: u64, count: u64, work: u64) {
        self.slot(round).publish(round, count, work);
    }

    /// Asks the core to fetch `round`'s slot now (a hint: nothing is read). The partner thread
    /// wrote that line on its own core; fetched ahead, it arrives while this thread does other
    /// work instead of when it next polls the round.
    #[inline]
    fn prefetch(&self, round: u64) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            let line = std::ptr::from_ref(self.slot(round)).cast::<i8>();
            // SAFETY: a prefetch reads nothing and cannot fault; the address is a live slot
            unsafe { _mm_prefetch::<_MM_HINT_T0>(line) };
        }
    }

    /// Marks a failure and publishes rounds no one waits beyond, so the other thread stops waiting.
    fn fail(&self, message: String) {
        if let Ok(mut f) = self.failure.lock() {
            f.get_or_insert(message);
        }
        self.failed.store(true, Ordering::Release);
        for slot in &self.slots {
            slot.round.store(u64::MAX, Ordering::Release);
        }
    }

    fn failure(&self) -> Option<String> {
        if !self.failed.load(Ordering::Acquire) {
            return None;
        }
        let message = self.failure.lock().ok().and_then(|f| f.clone());
        Some(message.unwrap_or_else(|| "the neural side failed".into()))
    }

    /// Waits until `round` (or a later one, or a failure) is published.
    ///
    /// Spins: a round takes microseconds, and waking a sleeping thread would cost more than that.
    /// The clock is read only every 1024 polls; after a millisecond the thread yields between
    /// polls, so a long round of the partner's does not keep a CPU at full speed.
    fn wait(&self, round: u64) -> Waited {
        let slot = self.slot(round);
        let mut polls = 0u32;
        let mut since: Option<Instant> = None;
        let mut yielding = false;
        while slot.round.load(Ordering::Acquire) < round {
            polls = polls.wrapping_add(1);
            if yielding {
                std::thread::yield_now();
            } else if polls.is_multiple_of(1024) {
                let t0 = *since.get_or_insert_with(Instant::now);
                yielding = t0.elapsed() > STALL;
            } else {
                std::hint::spin_loop();
            }
        }
        Waited {
            count: slot.count.load(Ordering::Relaxed),
            partner_work: slot.work.load(Ordering::Relaxed),
            long: since.map(|t0| t0.elapsed()),
        }
    }
}

/// What [`Handoff::wait`] saw.
struct Waited {
    count: u64,
    /// The partner's time working in the round (clock ticks).
    partner_work: u64,
    /// How long the wait took, if it was long enough to read the clock (~1024 polls).
    long: Option<Duration>,
}

impl Waited {
    /// The wait's stall time (see [`stall_time`]).
    fn stall(&self, clock: &Ticks) -> Duration {
        self.long.map_or(Duration::ZERO, |waited| {
            let work = clock.seconds(self.partner_work).max(0.0);
            stall_time(waited, Duration::from_secs_f64(work))
        })
    }
}

/// How much of a wait of `waited` for a partner that worked `work` in the round was a stall: none
/// unless the wait took more than a millisecond beyond the partner's own work (a thread lost its
/// CPU), so a partner with long rounds of real work (a heavy MuJoCo model, many neural steps per
/// interval) is not taken for a stalled one; otherwise the time beyond that work.
fn stall_time(waited: Duration, work: Duration) -> Duration {
    if waited > work + STALL {
        waited - work
    } else {
        Duration::ZERO
    }
}

/// After the threads stalled for the first time, the run stays on one thread this long before it
/// tries two again (twice as long after each further stall; see [`Loop::two_threads`]).
const ONE_THREAD_FIRST: Duration = Duration::from_millis(50);

/// How often a run whose threads stalled goes back to two threads.
const TWO_THREAD_TRIES: u32 = 5;

/// A wait longer than the partner's work by this much is a stall.
const STALL: Duration = Duration::from_millis(1);

/// What a body record reads, as the figure's panels name it (`joint position`, …), and its unit,
/// as the panels' labels and summary.json's `units` give it: MuJoCo's own (rad or m for a joint's
/// position, rad/s or m/s for its velocity, m and m/s for a spatial tendon), `None` where it is not
/// known: a fixed tendon (a linear combination of joint positions), an actuator's force through
/// a transmission other than a spatial tendon or a joint ([`Body::actuator_force_unit`]), a
/// control, a sensor (units by its type), and a record with a scale or an offset (subtracting its
/// `reference` keeps the unit).
fn body_quantity(body: &Body, r: &Record) -> (&'static str, Option<&'static str>) {
    let native = r.source.scale == 1.0 && r.source.offset == 0.0;
    let slide = |p| body.joint_is_slide(p);
    let (what, unit) = match r.source.read {
        Reading::Probe(p @ Probe::TendonLength(_)) => {
            ("tendon length", body.tendon_in_metres(p).then_some("m"))
        }
        Reading::Probe(p @ Probe::TendonVelocity(_)) => {
            ("tendon velocity", body.tendon_in_metres(p).then_some("m/s"))
        }
        Reading::Probe(p @ Probe::JointPosition(_)) => {
            ("joint position", Some(if slide(p) { "m" } else { "rad" }))
        }
        Reading::Probe(p @ Probe::JointVelocity(_)) => (
            "joint velocity",
            Some(if slide(p) { "m/s" } else { "rad/s" }),
        ),
        Reading::Probe(p @ Probe::ActuatorForce(_)) => {
            ("actuator force", body.actuator_force_unit(p))
        }
        Reading::Probe(Probe::Sensor(_)) => ("sensor", None),
        Reading::Ctrl { .. } => ("actuator ctrl", None),
    };
    (what, unit.filter(|_| native))
}

/// The figure's panels for the body's traces when `[analysis]` does not choose them: one panel per
/// kind of quantity (joint positions, tendon lengths, …, in the order first recorded, labelled with
/// [`body_quantity`]'s unit; each sensor, whose units depend on its type, on a panel of its own),
/// then the actuator controls `ctrl` (the default records' `<actuator>_ctrl` columns).
fn body_panels(body: &Body, records: &[Record], ctrl: Vec<String>) -> Vec<PanelSpec> {
    let mut panels: Vec<PanelSpec> = Vec::new();
    for r in records {
        let label = match (r.source.read, body_quantity(body, r)) {
            (Reading::Probe(Probe::Sensor(_)), _) => r.name.clone(),
            (_, (what, Some(unit))) => format!("{what} ({unit})"),
            (_, (what, None)) => what.to_string(),
        };
        match panels.iter_mut().find(|p| p.y_label == label) {
            Some(p) => p.columns.push(r.name.clone()),
            None => panels.push(PanelSpec {
                y_label: label,
                columns: vec![r.name.clone()],
            }),
        }
    }
    if !ctrl.is_empty() {
        panels.push(PanelSpec {
            y_label: "actuator ctrl".into(),
            columns: ctrl,
        });
    }
    panels
}

/// The unit of every column of `traces` (without `t`), for summary.json's `units`: the neural
/// recordings' (`neural`, in their order), the body records' ([`body_quantity`]), `None` for the
/// default records' `<actuator>_ctrl` columns and N for `[analysis]`'s `<muscle>_pull` columns
/// (`derived`).
fn column_units(
    traces: &Traces,
    neural: (&[String], Vec<Option<String>>),
    body: &Body,
    records: &[Record],
    derived: &[String],
) -> Vec<Option<String>> {
    let mut known: BTreeMap<&str, Option<String>> = BTreeMap::new();
    let (names, mut units) = neural;
    units.resize(names.len(), None);
    known.extend(names.iter().map(String::as_str).zip(units));
    for r in records {
        let unit = body_quantity(body, r).1.map(str::to_string);
        known.insert(&r.name, unit);
    }
    for d in derived {
        known.insert(d, Some("N".into()));
    }
    (traces.names.iter())
        .map(|n| known.get(n.as_str()).cloned().flatten())
        .collect()
}

/// The body's columns when the linking file has no `[[record]]`: [`default_records`], then
/// `<actuator>_ctrl` of every driven actuator.
fn default_columns<V>(body: &Body, link: &Link<V>) -> Vec<String> {
    let mut names: Vec<String> = default_records(body).into_iter().map(|r| r.name).collect();
    names.extend(default_ctrl_columns(link).into_iter().map(|(n, _)| n));
    names
}

/// The `<actuator>_ctrl` columns a linking file without `[[record]]` gets: one per driven
/// actuator, with its id.
fn default_ctrl_columns<V>(link: &Link<V>) -> Vec<(String, usize)> {
    (link.drives.iter())
        .map(|d| (format!("{}_ctrl", d.actuator_name), d.actuator))
        .collect()
}

/// What a linking file without `[[record]]` records, for messages about those records' names.
fn default_records_why(parsed: &super::link::ParsedLink) -> String {
    format!(
        "{} has no [[record]], so the run records every joint of {} (named after it), every tendon length (`<tendon>_length`) and every driven actuator's control (`<actuator>_ctrl`)",
        parsed.path.display(),
        parsed.mjcf_path().display()
    )
}

/// The error for a default body record (`name`) whose name the neural model's recordings (or the
/// time column) already take: at the model.toml `[[record]]` of that name when it is found there,
/// else at the linking file.
fn default_record_clash(
    parsed: &super::link::ParsedLink,
    model_file: &Path,
    name: &str,
) -> LinkError {
    let why = default_records_why(parsed);
    if name == "t" {
        return LinkError {
            file: parsed.path.clone(),
            line_col: None,
            message: format!(
                "{why}; one of them would be `t`, the time column: list the body's records in the linking file ([[record]])"
            ),
        };
    }
    let found = std::fs::read_to_string(model_file).ok().and_then(|text| {
        let m: crate::sim::model::ModelFile = toml::from_str(&text).ok()?;
        let i = m.records.iter().position(|r| r.name == name)?;
        crate::sim::model::place_of_key(&text, &format!("record[{i}].name"))
    });
    let message = format!(
        "[[record]] `{name}` of the neural model has the name of a body recording: {why}; rename this record, or list the body's records in the linking file"
    );
    match found {
        Some(line_col) => LinkError {
            file: model_file.to_path_buf(),
            line_col: Some(line_col),
            message,
        },
        None => LinkError {
            file: parsed.path.clone(),
            line_col: None,
            message: format!(
                "the body recording `{name}` has the name of a recording of the neural model: {why}; rename that recording, or list the body's records in the linking file"
            ),
        },
    }
}

/// Loads the linking file `link_file` and its MJCF, resolves the links against `neural` (built
/// from `model_file`, named in errors), runs the loop and, when `out_dir` is given, writes the
/// run's files there (all or nothing).
pub fn run_linked_with<N: NeuralSide>(
    neural: &mut N,
    model_file: &Path,
    link_file: &Path,
    out_dir: Option<&Path>,
    opts: &RunOptions,
) -> Result<CosimResult, CosimError> {
    let parsed = LinkFile::load(link_file)?;
    let mut body = parsed.load_body()?;
    let link = parsed.resolve(&mut body, neural)?;
    let notes = link.notes.iter().filter(|_| !opts.quiet);
    for w in link.warnings.iter().chain(notes) {
        eprintln!("{w}");
    }
    let mut columns = neural.trace_names();
    if link.records.is_empty() {
        // the default body records: their names must not be taken by the neural model's
        let defaults = default_columns(&body, &link);
        if let Some(name) = defaults.iter().find(|n| *n == "t" || columns.contains(n)) {
            return Err(default_record_clash(&parsed, model_file, name).into());
        }
        // and not each other's (a joint `m_ctrl` beside a driven actuator `m`)
        let twice = (defaults.iter().enumerate()).find(|(i, n)| defaults[..*i].contains(n));
        if let Some((_, name)) = twice {
            return Err(LinkError {
                file: parsed.path.clone(),
                line_col: None,
                message: format!(
                    "{}, and two of them would be named `{name}`: list the body's records in the linking file ([[record]])",
                    default_records_why(&parsed)
                ),
            }
            .into());
        }
        columns.extend(defaults);
    } else {
        columns.extend(link.records.iter().map(|r| r.name.clone()));
    }
    // `[analysis]`: its names are checked against the columns the run will write, before the run
    let analysis = match &parsed.file.analysis {
        Some(spec) => Some(spec.resolve(&parsed.path, &parsed.text, &columns)?),
        None => None,
    };
    let derived = analysis
        .as_ref()
        .map_or(0, |a| a.derived_columns(&columns).count());
    check_trace_size(neural, model_file, opts, columns.len() + derived)?;
    out::interrupt::install();
    let mut result = cosimulate(neural, &mut body, &link, opts)?;
    // a signal after the loop's last look at the flag: the run is not reported as done
    if out::interrupt::requested() {
        return Err(CosimError::Interrupted {
            t: Some(neural.t()),
        });
    }
    let mut figure = opts.figure.clone();
    let body_records = if link.records.is_empty() {
        default_records(&body)
    } else {
        link.records.clone()
    };
    let mut derived: Vec<String> = Vec::new();
    if let Some(a) = &analysis {
        result.summary.extra.extend(a.summarize(&result.traces));
        derived.extend(a.derived_columns(&result.traces.names).map(|(d, _, _)| d));
        a.add_derived_traces(&mut result.traces);
        figure = a.figure_spec(&opts.figure.title);
    } else {
        let ctrl = if link.records.is_empty() {
            default_ctrl_columns(&link)
                .into_iter()
                .map(|(n, _)| n)
                .collect()
        } else {
            Vec::new()
        };
        let of_the_body = body_panels(&body, &body_records, ctrl);
        if figure.panels.is_empty() {
            // no panels means one per trace: keep that for the neural traces
            let of_body = |name: &String| of_the_body.iter().any(|p| p.columns.contains(name));
            figure.panels = (result.traces.names.iter().filter(|n| !of_body(n)))
                .map(|name| PanelSpec {
                    y_label: name.clone(),
                    columns: vec![name.clone()],
                })
                .collect();
        }
        figure.panels.extend(of_the_body);
    }
    result.summary.extra.insert(
        "mjcf".into(),
        serde_json::Value::String(link.mjcf.display().to_string()),
    );
    let neural_names = neural.trace_names();
    let neural_units = (&neural_names[..], neural.trace_units());
    let units = column_units(&result.traces, neural_units, &body, &body_records, &derived);
    out::units::describe_columns(&mut result.summary.extra, &result.traces.names, &units);
    let lines = super::analysis::results_lines(&result.summary.extra);
    if !opts.quiet {
        eprintln!("{}", result.summary.time_split_line());
        for line in &lines {
            eprintln!("  {line}");
        }
    } else if let Some(empty) = lines
        .iter()
        .find(|l| l.starts_with("the analysis starts at"))
    {
        // every value of the summary is null: -q must not hide why
        eprintln!("warning: {empty}");
    }
    if let Some(dir) = out_dir {
        out::write_run(
            dir,
            &result.traces,
            &result.spikes,
            &result.summary.to_json(),
            &figure,
        )?;
        if !opts.quiet {
            eprintln!("wrote {}", dir.display());
        }
    }
    Ok(result)
}

/// Refuses a run whose traces (`columns` besides t, sampled as the neural recorder samples) would
/// not fit in memory, before it starts, and notes one whose outputs will be large
/// ([`out::limits::check_traces`]).
fn check_trace_size<N: NeuralSide>(
    neural: &N,
    model_file: &Path,
    opts: &RunOptions,
    columns: usize,
) -> Result<(), CosimError> {
    let tstop = opts.tstop.unwrap_or_else(|| neural.tstop());
    let every = neural.record_every().max(1);
    let estimate = |steps| out::limits::Estimate::of_run(steps, every, columns);
    out::limits::check_run_size(tstop / neural.dt(), estimate, opts.tstop.is_some()).map_err(
        |why| {
            let e = crate::sim::model::stop_time_error(model_file, opts.tstop, &why);
            CosimError::Neural(e)
        },
    )
}

/// Builds the neural side from `model_dir/model.toml` and runs [`run_linked_with`].
pub fn run_linked(
    model_dir: &Path,
    out_dir: &Path,
    opts: &RunOptions,
) -> Result<Summary, CosimError> {
    let model_file = model_dir.join("model.toml");
    let mut sim = crate::sim::Simulation::from_model_file(&model_file)
        .map_err(|e| CosimError::Neural(e.to_string()))?;
    sim.set_kernel_timing(false);
    let link_file = model_dir.join("link.toml");
    Ok(run_linked_with(&mut sim, &model_file, &link_file, Some(out_dir), opts)?.summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Round trips of `len` numbers between two threads: each side adds one to what it got.
    fn ping_pong(len: usize, rounds: u64) -> Vec<f64> {
        let (there, back) = (Handoff::new(len), Handoff::new(len));
        std::thread::scope(|scope| {
            scope.spawn(|| {
                for round in 1..=rounds {
                    assert_eq!(there.wait(round).count, round);
                    // SAFETY: this thread's turn on both handoffs until it publishes `back`
                    unsafe {
                        let got = there.values(round).to_vec();
                        for (x, g) in back.values(round).iter_mut().zip(got) {
                            *x = g + 1.0;
                        }
                    }
                    back.publish(round, 0, 0);
                }
            });
            for round in 1..=rounds {
                // SAFETY: this thread's turn until it publishes `there`
                unsafe {
                    let got = back.values(round - 1).to_vec();
                    for (x, g) in there.values(round).iter_mut().zip(got) {
                        *x = g + 1.0;
                    }
                }
                there.publish(round, round, 0);
                back.wait(round);
            }
        });
        // SAFETY: both threads are done
        unsafe { back.values(rounds).to_vec() }
    }

    #[test]
    fn handoffs_carry_their_numbers_inline_or_spilled() {
        for len in [0, 1, INLINE_VALUES, INLINE_VALUES + 1, 20] {
            let got = ping_pong(len, 100);
            assert_eq!(got, vec![200.0; len], "{len} numbers");
        }
    }

    #[test]
    fn a_long_wait_is_a_stall_only_beyond_the_partners_work() {
        let (ms, us) = (Duration::from_millis, Duration::from_micros);
        // a partner that worked 5 ms: waiting 5.5 ms is its work, 6.5 ms is 1.5 ms of stall
        assert_eq!(stall_time(ms(5) + ms(1) / 2, ms(5)), Duration::ZERO);
        assert_eq!(stall_time(ms(6) + ms(1) / 2, ms(5)), ms(1) + ms(1) / 2);
        // a partner of microseconds: a wait past a millisecond is a stall
        assert_eq!(stall_time(ms(2), us(3)), ms(2) - us(3));
        assert_eq!(stall_time(us(900), ms(0)), Duration::ZERO);
    }

    #[test]
    fn stalls_end_two_threads_past_a_budget_and_a_tenth_of_the_run() {
        let ms = Duration::from_millis;
        // a slow start: 15 ms of stalls in the first 10 ms is within the budget
        assert!(!too_stalled(ms(15), ms(10)));
        assert!(too_stalled(ms(25), ms(10)));
        // later the allowance grows with the run: 60 ms in a 500 ms run is fine, 80 ms is not
        assert!(!too_stalled(ms(60), ms(500)));
        assert!(too_stalled(ms(80), ms(500)));
    }

    #[test]
    fn a_failure_wakes_the_waiting_side_with_its_message() {
        let h = Handoff::new(2);
        std::thread::scope(|scope| {
            scope.spawn(|| h.fail("broke".into()));
            h.wait(7);
        });
        assert_eq!(h.failure().as_deref(), Some("broke"));
    }

    #[test]
    fn body_records_get_their_quantitys_unit_in_the_panels_and_the_summary() {
        let xml = r#"<mujoco><worldbody><site name="a"/>
          <body><joint name="h" type="hinge"/><geom size="0.1" mass="1"/><site name="b" pos="0 0 -0.1"/>
          <body><joint name="s" type="slide"/><geom size="0.1" mass="1"/></body></body>
          </worldbody><tendon><fixed name="f"><joint joint="h" coef="1"/></fixed>
          <spatial name="sp"><site site="a"/><site site="b"/></spatial></tendon>
          <actuator><motor name="m" tendon="sp"/><motor name="hm" joint="h"/>
          <motor name="fm" tendon="f"/></actuator></mujoco>"#;
        let body = Body::from_xml_string(xml, "units.xml").unwrap();
        let record = |name: &str, probe, scale, offset, reference| Record {
            name: name.into(),
            source: Mapped {
                read: Reading::Probe(probe),
                scale,
                offset,
                reference,
            },
        };
        let hinge = body.joint_position_probe("h").unwrap();
        let records = [
            record("h", hinge, 1.0, 0.0, 0.0),
            record(
                "h_vel",
                body.joint_velocity_probe("h").unwrap(),
                1.0,
                0.0,
                0.0,
            ),
            record("s", body.joint_position_probe("s").unwrap(), 1.0, 0.0, 0.0),
            record(
                "s_vel",
                body.joint_velocity_probe("s").unwrap(),
                1.0,
                0.0,
                0.0,
            ),
            record("sp", body.tendon_length_probe("sp").unwrap(), 1.0, 0.0, 0.0),
            // a change from the initial length is still in m
            record(
                "sp_rel",
                body.tendon_length_probe("sp").unwrap(),
                1.0,
                0.0,
                0.2,
            ),
            record(
                "sp_v",
                body.tendon_velocity_probe("sp").unwrap(),
                1.0,
                0.0,
                0.0,
            ),
            record("f", body.tendon_length_probe("f").unwrap(), 1.0, 0.0, 0.0),
            record("h_deg", hinge, 57.3, 0.0, 0.0),
            record("h_off", hinge, 1.0, 1.0, 0.0),
            record(
                "m_force",
                body.actuator_force_probe("m").unwrap(),
                1.0,
                0.0,
                0.0,
            ),
            record(
                "hm_force",
                body.actuator_force_probe("hm").unwrap(),
                1.0,
                0.0,
                0.0,
            ),
            record(
                "fm_force",
                body.actuator_force_probe("fm").unwrap(),
                1.0,
                0.0,
                0.0,
            ),
            Record {
                name: "m_ctrl".into(),
                source: Mapped {
                    read: Reading::Ctrl {
                        actuator: 0,
                        range: None,
                    },
                    scale: 1.0,
                    offset: 0.0,
                    reference: 0.0,
                },
            },
        ];
        let units: Vec<Option<&str>> = records.iter().map(|r| body_quantity(&body, r).1).collect();
        let m = Some("m");
        assert_eq!(
            units,
            [
                Some("rad"),
                Some("rad/s"),
                m,
                Some("m/s"),
                m,
                m,
                Some("m/s"),
                None,
                None,
                None,
                Some("N"),
                Some("N·m"),
                None,
                None
            ]
        );
        let labels: Vec<String> = (body_panels(&body, &records, Vec::new()).into_iter())
            .map(|p| p.y_label)
            .collect();
        assert_eq!(
            labels,
            [
                "joint position (rad)",
                "joint velocity (rad/s)",
                "joint position (m)",
                "joint velocity (m/s)",
                "tendon length (m)",
                "tendon velocity (m/s)",
                "tendon length",
                "joint position",
                "actuator force (N)",
                "actuator force (N·m)",
                "actuator force",
                "actuator ctrl"
            ]
        );
        // the summary's units of a run's columns: neural ones as the neural side gives them,
        // derived `_pull` ones in N
        let traces = Traces {
            names: ["v", "x", "h", "f", "m_pull"].map(String::from).to_vec(),
            ..Traces::default()
        };
        let neural = ["v".to_string(), "x".to_string()];
        let units = column_units(
            &traces,
            (&neural, vec![Some("mV".into())]),
            &body,
            &records,
            &["m_pull".to_string()],
        );
        let units: Vec<Option<&str>> = units.iter().map(Option::as_deref).collect();
        assert_eq!(units, [Some("mV"), None, Some("rad"), None, Some("N")]);
    }
}
