//! The simulator: a model file (`model`) becomes cells (`build`: sections and nodes in `cable`,
//! mechanism instances in structure-of-arrays storage, `ions`, `events`), advanced by NEURON's exact
//! fixed step (`step`), with recordings (`record`).
//!
//! The public entry point is [`Simulation`]: `from_model_file`, `finitialize`, `step`, `resolve` /
//! `get` / `set`, and the recorded traces and spikes. Mechanisms come from `.mod` files compiled by
//! `crate::mech` and run by the JIT or the interpreter (a [`Backend`]), or from a [`Library`] of ready
//! [`Executable`]s supplied by the caller.

pub mod build;
pub mod cable;
pub mod diffusion;
pub mod events;
pub mod fornetcons;
pub mod function_tables;
pub mod ions;
pub mod model;
pub mod morphology;
pub mod play;
pub mod random;
pub mod record;
pub mod step;

use crate::clock::Ticks;
use crate::mech::Executable;
use crate::mech::ir::{IonField, KernelKind, MechanismKind};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::time::Duration;

pub use model::ModelError;

/// Which back end runs the kernels of mechanisms compiled from `.mod` files.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Backend {
    /// Cranelift machine code (the default).
    #[default]
    Jit,
    /// The reference interpreter over the kernel IR.
    Interp,
}

/// Ready-made executable mechanisms by name; they take precedence over `.mod` files of that name.
#[derive(Default)]
pub struct Library {
    entries: BTreeMap<String, Box<dyn Executable>>,
}

impl Library {
    pub fn new() -> Library {
        Library::default()
    }

    /// Adds a mechanism under its IR name.
    pub fn insert(&mut self, exe: Box<dyn Executable>) {
        self.entries.insert(exe.ir().name.clone(), exe);
    }

    pub fn names(&self) -> impl Iterator<Item = &String> {
        self.entries.keys()
    }

    pub(crate) fn take(&mut self, name: &str) -> Option<Box<dyn Executable>> {
        self.entries.remove(name)
    }
}

/// How to build a simulation.
#[derive(Default)]
pub struct SimOptions {
    pub backend: Backend,
    /// Mechanisms to use instead of compiling `.mod` files of the same name.
    pub library: Library,
    /// More folders to search for `.mod` files (after the model file's own `mechanisms`).
    pub mechanism_dirs: Vec<PathBuf>,
}

/// A run-time failure: NaN/Inf in a state, a kernel failure, …
#[derive(Debug, Clone, PartialEq)]
pub struct SimError {
    pub t: f64,
    pub message: String,
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at t = {} ms: {}", self.t, self.message)
    }
}

impl std::error::Error for SimError {}

/// A resolved variable (see docs/model-format.md, "Names of places and variables").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarRef {
    Time,
    /// Membrane potential of a node.
    V(u32),
    /// Column `column` of instance `instance` of mechanism `mech`.
    Column {
        mech: u32,
        column: u32,
        instance: u32,
    },
    Global {
        mech: u32,
        global: u32,
    },
    Ion {
        ion: u32,
        entry: u32,
        field: IonField,
    },
}

/// One mechanism's instances and storage.
pub struct MechSet {
    pub exe: Box<dyn Executable>,
    pub count: usize,
    /// Column c of all instances.
    pub columns: Vec<Vec<f64>>,
    pub globals: Vec<f64>,
    /// Node of each instance (empty for artificial cells).
    pub node_index: Vec<u32>,
    /// For each of the mechanism's ion slots: index into `Simulation::ions` and each instance's entry.
    pub ion_of_slot: Vec<u32>,
    pub ion_index: Vec<Vec<u32>>,
    /// For each POINTER slot: the bound address of each instance.
    pub pointers: Vec<Vec<*mut f64>>,
    /// Where each instance is, for messages: `soma(0.5)` or the point process name.
    pub labels: Vec<String>,
    /// NET_RECEIVE arguments for self-events sent without a NetCon.
    pub scratch_args: Vec<f64>,
    /// The kernels' [`crate::mech::KernelData`] and the pointer tables it points into, filled on
    /// the first kernel call after `finitialize` and reused by every later one.
    pub(crate) abi: AbiTables,
}

/// The addresses a kernel call of one mechanism passes, worked out once (see `step::bind_tables`
/// for why they stay valid).
#[derive(Default)]
pub(crate) struct AbiTables {
    pub columns: Vec<*mut f64>,
    pub ion_index: Vec<*const u32>,
    pub ion_fields: Vec<*mut f64>,
    pub pointers: Vec<*const *mut f64>,
    /// Every address filled in (a call sets only its instance, t, dt, flag, NET_RECEIVE arguments
    /// and runtime); `None` until the first call after `finitialize`.
    pub data: Option<crate::mech::KernelData>,
    /// `Executable::kernel_fn` of each kernel kind (by `KernelKind as usize`), found with `data`.
    pub kernel_fns: [Option<crate::mech::runtime::KernelFn>; KERNEL_KINDS],
}

/// More than the number of kernel kinds (a kind beyond it is run through `Executable::run`).
pub(crate) const KERNEL_KINDS: usize = 16;

impl MechSet {
    pub fn name(&self) -> &str {
        &self.exe.ir().name
    }

    pub fn kind(&self) -> MechanismKind {
        self.exe.ir().kind
    }
}

/// Time spent in kernels, by kind, and step counts: the `time_in_kernels` counters.
///
/// Kernel time is measured once per phase of a step (all mechanisms' kernels of one kind, or all
/// events delivered at one point), not per kernel call, and with [`Ticks`] (the time-stamp counter
/// where it can be trusted): a `clock_gettime` call costs about as much as one of the small kernels
/// of a co-simulation model, and four per step were a tenth of its neural step.
#[derive(Clone, Debug, Default)]
pub struct Counters {
    pub steps: u64,
    /// Steps whose matrix was skipped because no current flowed and the cells were at rest
    /// ([`cable::Cable::at_rest`]).
    pub resting_steps: u64,
    pub kernel_calls: u64,
    /// Indexed by `KernelKind as usize` (grown on first use of a kind).
    kernel_ticks: Vec<u64>,
    pub events_delivered: u64,
    pub(crate) clock: Ticks,
    /// Off: no kernel time is measured (see [`Simulation::set_kernel_timing`]).
    untimed: bool,
}

impl Counters {
    pub fn time_in_kernels(&self) -> Duration {
        self.duration(self.kernel_ticks.iter().sum())
    }

    /// Time spent in kernels of one kind.
    pub fn kernel_time(&self, kind: KernelKind) -> Duration {
        self.duration(self.kernel_ticks.get(kind as usize).copied().unwrap_or(0))
    }

    fn duration(&self, ticks: u64) -> Duration {
        Duration::from_secs_f64(self.clock.seconds(ticks).max(0.0))
    }

    /// The clock's reading now, to pass back to [`Counters::add_kernel_time`].
    #[inline(always)]
    pub(crate) fn start(&self) -> u64 {
        if self.untimed { 0 } else { self.clock.now() }
    }

    /// Adds the time since `start` (a [`Counters::start`] reading) to `kind`.
    #[inline]
    pub(crate) fn add_kernel_time(&mut self, kind: KernelKind, start: u64) {
        if self.untimed {
            return;
        }
        let spent = self.clock.now().saturating_sub(start);
        let k = kind as usize;
        if k >= self.kernel_ticks.len() {
            self.kernel_ticks.resize(k + 1, 0);
        }
        self.kernel_ticks[k] += spent;
    }
}

/// Spikes recorded for a `[[spikes]]` entry (or a NetCon source).
#[derive(Clone, Debug, Default)]
pub struct SpikeRecord {
    pub name: String,
    pub times: Vec<f64>,
}

/// The simulation: cells, mechanisms, ions, events, recordings and the clock.
pub struct Simulation {
    pub(crate) file: PathBuf,
    pub(crate) dt: f64,
    pub(crate) tstop: f64,
    pub(crate) celsius: f64,
    pub(crate) v_init: f64,
    pub(crate) secondorder: u32,
    pub(crate) t: f64,
    pub(crate) cable: cable::Cable,
    pub(crate) ions: Vec<ions::Ion>,
    pub(crate) mechs: Vec<MechSet>,
    /// Point processes and artificial cells by name.
    pub(crate) named: BTreeMap<String, events::Target>,
    pub(crate) events: step::EventState,
    /// NET_RECEIVE arguments of each NetCon (kept apart from `events` because kernels write them
    /// while the runtime holds the queue).
    pub(crate) netcon_args: Vec<Vec<f64>>,
    pub(crate) recorder: record::Recorder,
    pub(crate) counters: Counters,
    /// Which mechanisms run which kernels (rebuilt by finitialize).
    pub(crate) plan: step::KernelPlan,
    pub(crate) initialized: bool,
    /// FOR_NETCONS loops (`fornetcons`) and LONGITUDINAL_DIFFUSION (`diffusion`), set up by build.
    pub(crate) for_netcons: fornetcons::ForNetcons,
    pub(crate) diffusion: diffusion::Diffusion,
    /// `[[play]]` waveforms (`play`), set up by build.
    pub(crate) plays: play::Plays,
}

impl Simulation {
    pub fn t(&self) -> f64 {
        self.t
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn tstop(&self) -> f64 {
        self.tstop
    }

    /// Whether the time in kernels is measured (on by default; `time_in_kernels` stays 0 when
    /// off). The co-simulation loop turns it off: it reports its own time split, and two clock
    /// reads per kernel kind per step are a visible share of a small model's step.
    pub fn set_kernel_timing(&mut self, on: bool) {
        self.counters.untimed = !on;
    }

    /// Overrides the model file's tstop (ms).
    pub fn set_tstop(&mut self, tstop: f64) {
        self.tstop = tstop;
    }

    pub fn celsius(&self) -> f64 {
        self.celsius
    }

    pub fn secondorder(&self) -> u32 {
        self.secondorder
    }

    /// The model file this simulation was built from.
    pub fn file(&self) -> &std::path::Path {
        &self.file
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Total wall time spent inside mechanism kernels.
    pub fn time_in_kernels(&self) -> Duration {
        self.counters.time_in_kernels()
    }

    /// Number of nodes (segment centres and section ends).
    pub fn node_count(&self) -> usize {
        self.cable.len()
    }

    /// Names of the mechanisms in use, in the order they run.
    pub fn mechanism_names(&self) -> Vec<String> {
        self.mechs.iter().map(|m| m.name().to_string()).collect()
    }

    /// The recorded traces (`[[record]]`), sampled every `record_interval`.
    pub fn traces(&self) -> crate::out::Traces {
        self.recorder.traces()
    }

    /// Spike times per `[[spikes]]` entry.
    pub fn spike_records(&self) -> &[SpikeRecord] {
        &self.events.spike_records
    }

    /// All spikes, ordered by time, for `spikes.csv`.
    pub fn spikes(&self) -> Vec<crate::out::Spike> {
        let mut all: Vec<crate::out::Spike> = self
            .events
            .spike_records
            .iter()
            .flat_map(|r| {
                r.times.iter().map(|&t| crate::out::Spike {
                    source: r.name.clone(),
                    t,
                })
            })
            .collect();
        all.sort_by(|a, b| a.t.total_cmp(&b.t));
        all
    }

    /// Reads a variable.
    pub fn get(&self, r: VarRef) -> f64 {
        read_var(self.t, &self.cable, &self.mechs, &self.ions, r)
    }

    /// Writes a variable (setting `t` moves the clock).
    pub fn set(&mut self, r: VarRef, value: f64) {
        *self.slot(r) = value;
    }

    /// The storage of a variable; its address stays valid for the simulation's lifetime (the arrays
    /// are never resized after building).
    pub(crate) fn slot(&mut self, r: VarRef) -> &mut f64 {
        match r {
            VarRef::Time => &mut self.t,
            VarRef::V(n) => &mut self.cable.v[n as usize],
            VarRef::Column {
                mech,
                column,
                instance,
            } => &mut self.mechs[mech as usize].columns[column as usize][instance as usize],
            VarRef::Global { mech, global } => {
                &mut self.mechs[mech as usize].globals[global as usize]
            }
            VarRef::Ion { ion, entry, field } => {
                &mut self.ions[ion as usize].fields[field as usize][entry as usize]
            }
        }
    }

    /// The address of a variable's slot (`None` for `t`, a field, and for a place out of range).
    /// It is worked out from the array's buffer pointer, without making a reference to the
    /// element, so that the safe accesses the simulation makes to the array later leave it valid
    /// (`Vec::as_mut_ptr`'s aliasing guarantee; the arrays are never resized after building).
    pub(crate) fn slot_address(&mut self, r: VarRef) -> Option<NonNull<f64>> {
        fn at(array: &mut [f64], i: usize) -> Option<NonNull<f64>> {
            // `wrapping_add` stays inside the array: i < len.
            (i < array.len()).then(|| NonNull::new(array.as_mut_ptr().wrapping_add(i)))?
        }
        match r {
            VarRef::Time => None,
            VarRef::V(n) => at(&mut self.cable.v, n as usize),
            VarRef::Column {
                mech,
                column,
                instance,
            } => at(
                self.mechs
                    .get_mut(mech as usize)?
                    .columns
                    .get_mut(column as usize)?,
                instance as usize,
            ),
            VarRef::Global { mech, global } => at(
                &mut self.mechs.get_mut(mech as usize)?.globals,
                global as usize,
            ),
            VarRef::Ion { ion, entry, field } => at(
                self.ions
                    .get_mut(ion as usize)?
                    .fields
                    .get_mut(field as usize)?,
                entry as usize,
            ),
        }
    }

    /// Runs `finitialize` and steps until `tstop` (the last step ends within dt/2 of it).
    pub fn run(&mut self) -> Result<(), SimError> {
        self.finitialize()?;
        self.run_until(self.tstop)
    }

    /// Steps until t reaches `until` (to within dt/2).
    pub fn run_until(&mut self, until: f64) -> Result<(), SimError> {
        while self.t < until - 0.5 * self.dt {
            self.step()?;
        }
        Ok(())
    }
}

impl Simulation {
    /// The figure of a run: all recorded voltages in one panel, every other recording in its own.
    pub fn figure_spec(&self) -> crate::out::FigureSpec {
        let mut voltages = Vec::new();
        let mut panels = Vec::new();
        for (name, r) in self.recorder.names.iter().zip(&self.recorder.refs) {
            if matches!(r, VarRef::V(_)) {
                voltages.push(name.clone());
            } else {
                panels.push(crate::out::PanelSpec {
                    y_label: name.clone(),
                    columns: vec![name.clone()],
                });
            }
        }
        if !voltages.is_empty() {
            panels.insert(
                0,
                crate::out::PanelSpec {
                    y_label: "v (mV)".into(),
                    columns: voltages,
                },
            );
        }
        crate::out::FigureSpec {
            title: figure_title(&self.file),
            panels,
        }
    }

    /// Every variable name `resolve` accepts at the first segment of each section and for each named
    /// cell (for suggestions).
    pub fn known_variables(&self) -> Vec<String> {
        let mut known = vec!["t".to_string()];
        for sec in &self.cable.sections {
            let x = 0.5 / sec.nseg as f64;
            let seg = sec.segment_node(x);
            known.push(format!("{}({x}).v", sec.name));
            for set in self
                .mechs
                .iter()
                .filter(|s| s.kind() == MechanismKind::Density)
            {
                if set.node_index.contains(&seg) {
                    for c in set
                        .exe
                        .ir()
                        .columns
                        .iter()
                        .filter(|c| c.class != crate::mech::ir::VarClass::Internal)
                    {
                        known.push(format!("{}({x}).{}.{}", sec.name, set.name(), c.name));
                    }
                }
            }
        }
        for (name, target) in &self.named {
            for c in self.mechs[target.mech as usize].exe.ir().columns.iter() {
                if c.class != crate::mech::ir::VarClass::Internal {
                    known.push(format!("{name}.{}", c.name));
                }
            }
        }
        known
    }
}

/// Reads a variable from the parts of a simulation (so that recording can borrow them while it
/// writes the recorder).
#[inline]
pub(crate) fn read_var(
    t: f64,
    cable: &cable::Cable,
    mechs: &[MechSet],
    ions: &[ions::Ion],
    r: VarRef,
) -> f64 {
    match r {
        VarRef::Time => t,
        VarRef::V(n) => cable.v[n as usize],
        VarRef::Column {
            mech,
            column,
            instance,
        } => mechs[mech as usize].columns[column as usize][instance as usize],
        VarRef::Global { mech, global } => mechs[mech as usize].globals[global as usize],
        VarRef::Ion { ion, entry, field } => {
            ions[ion as usize].fields[field as usize][entry as usize]
        }
    }
}

// SAFETY: what keeps a Simulation from being `Send` automatically is its raw pointers: those in its
// mechanism sets (POINTER bindings, the kernels' argument tables), which point into the same
// Simulation's own arrays. Moving it to another thread moves those arrays with it; it is never used
// from two threads at once (it is not `Sync`). Everything else in it is `Send` on its own (the
// mechanisms' executables by `Executable: Send`). The co-simulation loop runs it on a thread of its
// own (`crate::body::cosim`).
unsafe impl Send for Simulation {}

/// The neural side of the MuJoCo co-simulation (`crate::body::cosim`).
// SAFETY: `address` returns slots of the simulator's arrays, which are allocated once when the
// model is built and never resized (the POINTER wiring relies on the same), and `get`/`set` of
// those variables are plain loads and stores of the same slots.
unsafe impl crate::body::NeuralSide for Simulation {
    type Var = VarRef;

    /// An ion current at a place (summed afresh every step), or an ASSIGNED column a mechanism's
    /// per-step block assigns on every path ([`crate::mech::ir::Mechanism::assigns_every_step`]).
    fn overwritten_each_step(&self, var: VarRef) -> Option<crate::body::cosim::Overwritten> {
        use crate::body::cosim::Overwritten;
        use crate::mech::ir::{IonField, VarClass};
        match var {
            VarRef::Ion {
                ion,
                field: IonField::I,
                ..
            } => Some(Overwritten::IonCurrent {
                ion: self.ions.get(ion as usize)?.name.clone(),
            }),
            VarRef::Column { mech, column, .. } => {
                let ir = self.mechs.get(mech as usize)?.exe.ir();
                let class = ir.columns.get(column as usize)?.class;
                let mechanism = ir.name.clone();
                match class {
                    VarClass::Assigned | VarClass::IonCurrent => Some(Overwritten::ByMechanism {
                        mechanism,
                        block: ir.assigns_every_step(column)?,
                    }),
                    VarClass::Parameter => Some(Overwritten::ParameterByMechanism {
                        mechanism,
                        block: ir.assigns_every_step(column)?,
                    }),
                    // a STATE with an equation the state update integrates (a STATE without one,
                    // such as a length the mechanism only reads, takes a sensed value as it is),
                    // also inside derivimplicit's or sparse's Newton loop
                    VarClass::State => (ir.assigns_every_step(column).is_some()
                        || ir.state_update_may_assign(column))
                    .then_some(Overwritten::State { mechanism }),
                    _ => None,
                }
            }
            VarRef::V(_) => Some(Overwritten::MembranePotential),
            _ => None,
        }
    }

    fn resolve(&self, name: &str) -> Result<VarRef, String> {
        Simulation::resolve(self, name)
    }

    fn recording_error(&self) -> Option<String> {
        self.recorder.out_of_memory()
    }

    fn known_variables(&self) -> Vec<String> {
        Simulation::known_variables(self)
    }

    fn get(&self, var: VarRef) -> f64 {
        Simulation::get(self, var)
    }

    fn set(&mut self, var: VarRef, value: f64) {
        Simulation::set(self, var, value)
    }

    /// Every array slot (not `t`, a field): `get`/`set` only read and write it (see `slot` and
    /// `slot_address`).
    fn address(&mut self, var: VarRef) -> Option<NonNull<f64>> {
        self.slot_address(var)
    }

    fn initialize(&mut self) -> Result<(), String> {
        self.finitialize().map_err(|e| e.to_string())
    }

    fn step(&mut self) -> Result<(), String> {
        Simulation::step(self).map_err(|e| e.to_string())
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn dt(&self) -> f64 {
        self.dt
    }

    fn tstop(&self) -> f64 {
        self.tstop
    }

    fn traces(&self) -> crate::out::Traces {
        Simulation::traces(self)
    }

    fn trace_names(&self) -> Vec<String> {
        self.recorder.names.clone()
    }

    fn trace_units(&self) -> Vec<Option<String>> {
        crate::out::units::of_recordings(self)
    }

    fn take_traces(&mut self) -> crate::out::Traces {
        self.recorder.take_traces()
    }

    fn record_every(&self) -> u64 {
        self.recorder.every
    }

    fn played(&self, var: VarRef) -> Option<usize> {
        self.plays.items.iter().position(|p| p.var == var)
    }

    fn spikes(&self) -> Vec<crate::out::Spike> {
        Simulation::spikes(self)
    }
}

/// The figure's title for a model file: its folder's name for a model.toml (`models/x/model.toml`
/// and `./model.toml` run in models/x both give "x"), else the file's name without `.toml`.
fn figure_title(file: &Path) -> String {
    let is_model_toml = file.file_name().is_some_and(|n| n == "model.toml");
    let folder = || {
        let parent = file.parent().filter(|p| !p.as_os_str().is_empty());
        let parent = parent.unwrap_or(Path::new("."));
        let named = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
        named(parent).or_else(|| {
            std::fs::canonicalize(parent)
                .ok()
                .as_deref()
                .and_then(named)
        })
    };
    let stem = || file.file_stem().map(|n| n.to_string_lossy().into_owned());
    let title = if is_model_toml {
        folder().or_else(stem)
    } else {
        stem()
    };
    title.unwrap_or_default()
}

#[cfg(test)]
mod title_tests {
    use super::figure_title;
    use std::path::Path;

    #[test]
    fn the_figure_is_titled_after_the_model_folder_or_file() {
        assert_eq!(figure_title(Path::new("models/x/model.toml")), "x");
        assert_eq!(figure_title(Path::new("models/x/variant.toml")), "variant");
        // run from inside the folder: its real name
        let here = std::env::current_dir().unwrap();
        let name = here.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(figure_title(Path::new("./model.toml")), name);
        assert_eq!(figure_title(Path::new("model.toml")), name);
        assert_eq!(figure_title(Path::new("src/../model.toml")), name);
    }
}
