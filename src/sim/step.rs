//! finitialize and fadvance exactly as NEURON's fixed step (docs/neuron-semantics.md §2.2, §2.3), and the
//! kernel calls with the [`Runtime`] the kernels call back into.

use super::events::{Detector, EventQueue, NetCon, Source, Target};
use super::ions::{self, Ion};
use super::{MechSet, SimError, Simulation, SpikeRecord};
use crate::mech::ir::{FailCode, KernelKind, MechanismKind, VarClass};
use crate::mech::runtime::RuntimeRef;
use crate::mech::{KernelData, Runtime};
use std::collections::HashMap;

/// How much later than the step's t a threshold crossing is dated (ms), as in NEURON.
pub const THRESHOLD_EPS: f64 = 1e-10;

/// Events, NetCons, threshold detectors, random streams and spike records.
#[derive(Debug, Default)]
pub struct EventState {
    pub queue: EventQueue,
    pub netcons: Vec<NetCon>,
    pub detectors: Vec<Detector>,
    /// NetCons whose source is a cell, by that cell.
    pub netcons_of_cell: HashMap<Target, Vec<u32>>,
    /// NetCons whose source is a detector, by detector.
    pub netcons_of_detector: Vec<Vec<u32>>,
    pub spike_records: Vec<SpikeRecord>,
    /// Spike records fed by a detector / by a cell.
    pub records_of_detector: Vec<Vec<u32>>,
    pub records_of_cell: HashMap<Target, Vec<u32>>,
    /// The one stream of `scop_random`, `normrand`, … that every instance draws from in call
    /// order (NEURON's is the process's; here the simulation's, from its build on).
    pub scop: crate::mech::scoprand::ScopRandom,
    /// NEURON 9 RANDOM streams, `randoms[mech][instance][variable]` (`super::random`).
    pub randoms: Vec<Vec<Vec<crate::mech::random123::Random123>>>,
}

impl EventState {
    /// A spike of `cell` at `t` (net_event): NetCon events and spike records.
    fn cell_spike(&mut self, cell: Target, t: f64) {
        if let Some(ncs) = self.netcons_of_cell.get(&cell) {
            for &nc in ncs {
                let n = &self.netcons[nc as usize];
                if let Some(target) = n.target {
                    self.queue.push(t + n.delay, target, 0.0, Some(nc), false);
                }
            }
        }
        if let Some(recs) = self.records_of_cell.get(&cell) {
            for &r in recs {
                self.spike_records[r as usize].times.push(t);
            }
        }
    }

    fn detector_spike(&mut self, detector: usize, t: f64) {
        for &nc in &self.netcons_of_detector[detector] {
            let n = &self.netcons[nc as usize];
            if let Some(target) = n.target {
                self.queue.push(t + n.delay, target, 0.0, Some(nc), false);
            }
        }
        for &r in &self.records_of_detector[detector] {
            self.spike_records[r as usize].times.push(t);
        }
    }
}

/// What kernels of one mechanism reach through `RuntimeFn` calls.
struct Calls<'a> {
    mech: u32,
    events: &'a mut EventState,
    /// The NetCon of the event being delivered (self-events sent now keep it).
    netcon: Option<u32>,
    t: f64,
    dt: f64,
    failure: Option<(u64, u32, f64)>,
}

impl Runtime for Calls<'_> {
    fn net_send(&mut self, instance: u64, t_deliver: f64, flag: f64) {
        let target = Target {
            mech: self.mech,
            instance: instance as u32,
        };
        self.events
            .queue
            .push(t_deliver, target, flag, self.netcon, true);
    }

    fn net_event(&mut self, instance: u64, t: f64) {
        self.events.cell_spike(
            Target {
                mech: self.mech,
                instance: instance as u32,
            },
            t,
        );
    }

    fn net_move(&mut self, instance: u64, t_deliver: f64) {
        self.events.queue.move_self_event(
            Target {
                mech: self.mech,
                instance: instance as u32,
            },
            t_deliver,
        );
    }

    fn uniform(&mut self, _instance: u64) -> f64 {
        self.events.scop.uniform()
    }

    fn normal(&mut self, _instance: u64, mean: f64, sd: f64) -> f64 {
        self.events.scop.normal(mean, sd)
    }

    fn exponential(&mut self, _instance: u64, mean: f64) -> f64 {
        self.events.scop.exponential(mean)
    }

    fn poisson(&mut self, _instance: u64, mean: f64) -> f64 {
        self.events.scop.poisson(mean)
    }

    fn set_seed(&mut self, _instance: u64, seed: f64) {
        self.events.scop.set_seed(seed);
    }

    fn at_time(&mut self, _instance: u64, te: f64) -> f64 {
        // The back ends compute at_time in place; this answers any caller of the trampoline alike.
        crate::mech::runtime::at_time_fixed_step(self.t, self.dt, te)
    }

    fn fail(&mut self, instance: u64, code: u32, value: f64) {
        if self.failure.is_none() {
            self.failure = Some((instance, code, value));
        }
    }

    fn random(
        &mut self,
        instance: u64,
        op: crate::mech::random123::RandomOp,
        var: u32,
        args: [f64; 3],
    ) -> f64 {
        let stream = (self.events.randoms.get_mut(self.mech as usize))
            .and_then(|m| m.get_mut(instance as usize))
            .and_then(|i| i.get_mut(var as usize));
        match stream {
            Some(r) => r.apply(op, args),
            None => f64::NAN,
        }
    }
}

/// One kernel call's non-default inputs.
#[derive(Clone, Copy)]
pub(crate) struct Call {
    pub kind: KernelKind,
    pub t: f64,
    pub dt: f64,
    pub instance: u64,
    pub flag: f64,
    pub netcon: Option<u32>,
}

impl Call {
    pub fn looping(kind: KernelKind, t: f64, dt: f64) -> Call {
        Call {
            kind,
            t,
            dt,
            instance: 0,
            flag: 0.0,
            netcon: None,
        }
    }
}

/// Fills `set`'s kernel-call tables and its [`KernelData`] with every address a call passes, and
/// finds its compiled kernel functions.
///
/// The addresses stay valid for every later call, until the next `finitialize` fills them again:
/// they are the heap buffers of the simulation's arrays (mechanism columns, globals, node and ion
/// indices, POINTER tables, the cable's node arrays, ion fields, the scratch arguments, and the
/// tables here), which `build` allocates once and nothing resizes or frees afterwards (the POINTER
/// bindings and `Simulation::slot` rely on the same). Moving the `Simulation` (to the co-simulation
/// thread) moves only the `Vec` headers, not the buffers. Every address is taken with
/// `as_mut_ptr`/`as_ptr`, which materialise no reference to the buffer, so the safe accesses that
/// the step makes between kernel calls reborrow the buffer from the same origin and do not
/// invalidate them (`Vec::as_mut_ptr`'s documented aliasing guarantee). Arrays taken with
/// `as_ptr` are only read by kernels.
fn bind_tables(set: &mut MechSet, cable: &mut super::cable::Cable, ions: &mut [Ion], celsius: f64) {
    let has_nodes = set.kind() != MechanismKind::ArtificialCell;
    let abi = &mut set.abi;
    abi.columns.clear();
    abi.columns
        .extend(set.columns.iter_mut().map(|c| c.as_mut_ptr()));
    abi.ion_index.clear();
    abi.ion_index
        .extend(set.ion_index.iter().map(|v| v.as_ptr()));
    abi.ion_fields.clear();
    for &ion in &set.ion_of_slot {
        abi.ion_fields
            .extend(ions[ion as usize].fields.iter_mut().map(|f| f.as_mut_ptr()));
    }
    abi.pointers.clear();
    abi.pointers.extend(set.pointers.iter().map(|v| v.as_ptr()));
    abi.kernel_fns = Default::default();
    for &(kind, _) in &set.exe.ir().kernels {
        if let Some(f) = abi.kernel_fns.get_mut(kind as usize) {
            *f = set.exe.kernel_fn(kind);
        }
    }
    abi.data = Some(KernelData {
        count: set.count as u64,
        instance: 0,
        columns: abi.columns.as_ptr(),
        globals: set.globals.as_mut_ptr(),
        node_index: if has_nodes {
            set.node_index.as_ptr()
        } else {
            std::ptr::null()
        },
        node_v: cable.v.as_mut_ptr(),
        node_rhs: cable.rhs.as_mut_ptr(),
        node_d: cable.d.as_mut_ptr(),
        node_area: cable.area.as_ptr(),
        node_diam: cable.diam.as_ptr(),
        ion_index: abi.ion_index.as_ptr(),
        ion_fields: abi.ion_fields.as_ptr(),
        pointers: abi.pointers.as_ptr(),
        net_args: set.scratch_args.as_mut_ptr(),
        t: 0.0,
        dt: 0.0,
        celsius,
        flag: 0.0,
        runtime: std::ptr::null_mut(),
    });
}

/// Runs one kernel of one mechanism over its instances (or one instance for NET_RECEIVE kinds).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn run_kernel(
    m: u32,
    set: &mut MechSet,
    cable: &mut super::cable::Cable,
    ions: &mut [Ion],
    events: &mut EventState,
    netcon_args: &mut [Vec<f64>],
    celsius: f64,
    counters: &mut super::Counters,
    call: Call,
) -> Result<(), SimError> {
    // The caller checked (through the `KernelPlan`) that the kernel exists and there are instances.
    let net_args = match call.netcon {
        Some(nc) => netcon_args[nc as usize].as_mut_ptr(),
        None => set.scratch_args.as_mut_ptr(),
    };
    let mut calls = Calls {
        mech: m,
        events,
        netcon: call.netcon,
        t: call.t,
        dt: call.dt,
        failure: None,
    };
    let mut rref = RuntimeRef {
        runtime: &mut calls,
    };
    if set.abi.data.is_none() {
        bind_tables(set, cable, ions, celsius);
    }
    let MechSet { exe, abi, .. } = set;
    let kernel_fn = abi.kernel_fns.get(call.kind as usize).copied().flatten();
    let Some(data) = abi.data.as_mut() else {
        // Not reached: `bind_tables` has just filled it.
        return Ok(());
    };
    data.instance = call.instance;
    data.net_args = net_args;
    data.t = call.t;
    data.dt = call.dt;
    data.flag = call.flag;
    data.runtime = &mut rref as *mut RuntimeRef<'_> as *mut std::ffi::c_void;
    // SAFETY: every address in `data` was laid out by `build` for this mechanism's IR (one column
    // per IR column, one ion slot per USEION, one pointer array per POINTER, `count` entries each,
    // node and ion indices in range) and is still valid (`bind_tables`); `runtime` points to the
    // live `rref`, and `net_args` to the NetCon's arguments (or the scratch ones). `kernel_fn` is
    // `set.exe`'s own compiled function for this kind, which does what `run` does.
    unsafe {
        match kernel_fn {
            Some(f) => f(data),
            None => exe.run(call.kind, data),
        }
    }
    data.runtime = std::ptr::null_mut();
    counters.kernel_calls += 1;
    match calls.failure {
        None => Ok(()),
        Some(failure) => Err(kernel_failure(set, call, failure)),
    }
}

/// The error of a kernel that called `fail`.
#[cold]
#[inline(never)]
fn kernel_failure(set: &MechSet, call: Call, (instance, code, value): (u64, u32, f64)) -> SimError {
    let what = match code {
        c if c == FailCode::IndexOutOfRange as u32 => {
            format!("array index {value} out of range")
        }
        c if c == FailCode::NoConvergence as u32 => "Newton iteration did not converge".to_string(),
        c if c == FailCode::SingularMatrix as u32 => {
            // the pivot test cannot tell a NaN that reached the matrix from a zero pivot
            "singular matrix in a linear solve (a zero pivot, or a NaN or infinite entry: often a \
             state or rate of the mechanism that became NaN or infinite)"
                .to_string()
        }
        c if c == FailCode::LoopLimit as u32 => {
            "a while loop exceeded the iteration limit".to_string()
        }
        c if c == FailCode::LagHistoryFull as u32 => format!(
            "LAG history full: a `LAG x BY tau` of this mechanism needs more than {value} \
             points (tau longer than about {value} time steps); use a shorter tau or a \
             larger dt"
        ),
        c if c == FailCode::RecursionLimit as u32 => {
            crate::mech::recursion::describe_failure(set.exe.ir(), value)
        }
        _ => format!("failure code {code} (value {value})"),
    };
    let label = set
        .labels
        .get(instance as usize)
        .cloned()
        .unwrap_or_default();
    SimError {
        t: call.t,
        message: format!(
            "mechanism `{}` at {label}, {:?} kernel: {what}",
            set.name(),
            call.kind
        ),
    }
}

/// Which mechanisms run each kernel kind, worked out once from the IRs and instance counts so that
/// a step does not search kernel lists or call mechanisms that have nothing to do. Not `Clone`:
/// once bound it holds addresses into its simulation's arrays, which a copy would keep using.
#[derive(Debug, Default)]
pub(crate) struct KernelPlan {
    /// `by_kind[kind as usize]`: the mechanisms that have the kernel and at least one instance, in
    /// mechanism order, each with whether its State kernel takes dt/2 under second order.
    by_kind: Vec<Vec<(u32, bool)>>,
    /// Per mechanism: bit `kind as usize` is set when it has that kernel and instances.
    kinds_of_mech: Vec<u64>,
    /// (mechanism, column) of every STATE column, for the finiteness check.
    state_columns: Vec<(u32, u32)>,
    /// Bit `kind as usize` is set when some mechanism runs that kernel kind.
    kinds_in_use: u64,
    /// In a small model, the address of every voltage and STATE value, so that `check_finite`
    /// goes through them in one loop instead of one per array (set by `bind_finite_check`; empty
    /// otherwise).
    finite_check: Vec<*const f64>,
}

impl KernelPlan {
    pub(crate) fn new(mechs: &[MechSet]) -> KernelPlan {
        let mut plan = KernelPlan::default();
        for (m, set) in mechs.iter().enumerate() {
            let ir = set.exe.ir();
            let mut bits = 0u64;
            for &(kind, _) in &ir.kernels {
                let k = kind as usize;
                if set.count == 0 || k >= 64 || !set.exe.has(kind) || bits & (1 << k) != 0 {
                    continue;
                }
                bits |= 1 << k;
                if k >= plan.by_kind.len() {
                    plan.by_kind.resize(k + 1, Vec::new());
                }
                let halve = kind == KernelKind::State && ir.halve_dt_for_second_order;
                plan.by_kind[k].push((m as u32, halve));
            }
            plan.kinds_of_mech.push(bits);
            plan.kinds_in_use |= bits;
            for (c, col) in ir.columns.iter().enumerate() {
                if col.class == VarClass::State && set.count > 0 {
                    plan.state_columns.push((m as u32, c as u32));
                }
            }
        }
        plan
    }

    /// Whether no mechanism adds membrane current (none has a Current kernel, which is where
    /// BREAKPOINT currents and electrode currents go): rhs and d stay +0.0 until the matrix.
    pub(crate) fn without_currents(&self) -> bool {
        !self.in_use(KernelKind::Current)
    }

    /// Whether some mechanism runs kernel kind `kind` (kinds past bit 63 are taken as in use).
    #[inline(always)]
    fn in_use(&self, kind: KernelKind) -> bool {
        let k = kind as usize;
        k >= 64 || self.kinds_in_use & (1 << k) != 0
    }

    /// Models with at most this many voltages and STATE values get the one-loop finiteness check.
    const FEW_VALUES: usize = 64;

    /// Fills `finite_check` when the model is small. The addresses are slots of arrays that are
    /// never resized after building, taken with `as_ptr` (no reference to the elements, so later
    /// safe accesses leave them valid; see `bind_tables`); `finitialize` binds them again.
    fn bind_finite_check(&mut self, cable: &super::cable::Cable, mechs: &[MechSet]) {
        self.finite_check.clear();
        let count = cable.v.len()
            + self
                .state_columns
                .iter()
                .map(|&(m, c)| mechs[m as usize].columns[c as usize].len())
                .sum::<usize>();
        if count > Self::FEW_VALUES {
            return;
        }
        let arrays = std::iter::once(&cable.v).chain(
            self.state_columns
                .iter()
                .map(|&(m, c)| &mechs[m as usize].columns[c as usize]),
        );
        for array in arrays {
            let base = array.as_ptr();
            self.finite_check
                .extend((0..array.len()).map(|i| base.wrapping_add(i)));
        }
    }

    fn mechs(&self, kind: KernelKind) -> &[(u32, bool)] {
        self.by_kind
            .get(kind as usize)
            .map(Vec::as_slice)
            .unwrap_or(&[])
    }

    fn has(&self, m: usize, kind: KernelKind) -> bool {
        let k = kind as usize;
        k < 64
            && self
                .kinds_of_mech
                .get(m)
                .is_some_and(|bits| bits & (1 << k) != 0)
    }
}

impl Simulation {
    /// Runs one kernel when mechanism `m` has it (and instances); not timed.
    pub(super) fn kernel(&mut self, m: usize, call: Call) -> Result<(), SimError> {
        if !self.plan.has(m, call.kind) {
            return Ok(());
        }
        run_kernel(
            m as u32,
            &mut self.mechs[m],
            &mut self.cable,
            &mut self.ions,
            &mut self.events,
            &mut self.netcon_args,
            self.celsius,
            &mut self.counters,
            call,
        )
    }

    /// [`Simulation::kernel`], timed into the kernel counters.
    fn timed_kernel(&mut self, m: usize, call: Call) -> Result<(), SimError> {
        if !self.plan.has(m, call.kind) {
            return Ok(());
        }
        let start = self.counters.start();
        let result = self.kernel(m, call);
        self.counters.add_kernel_time(call.kind, start);
        result
    }

    /// Runs a looping kernel kind for all mechanisms, in mechanism order (one clock read before and
    /// one after, and none when no mechanism has the kernel). The test for no mechanism at all is
    /// made in line: most kinds have none in most models.
    #[inline(always)]
    fn all(&mut self, kind: KernelKind, t: f64) -> Result<(), SimError> {
        if !self.plan.in_use(kind) {
            return Ok(());
        }
        self.run_all(kind, t)
    }

    /// A State kernel may move t (METHOD runge does, as NEURON's `runge` moves nrn_threads->_t,
    /// which need not come back exactly): each mechanism gets the t the one before left, and the
    /// last one's is the simulation's t from then on.
    #[inline(never)]
    fn run_all(&mut self, kind: KernelKind, mut t: f64) -> Result<(), SimError> {
        let list = self.plan.mechs(kind);
        let start = self.counters.start();
        let mut result = Ok(());
        for &(m, halve) in list {
            let dt = if halve && self.secondorder > 0 {
                0.5 * self.dt
            } else {
                self.dt
            };
            result = run_kernel(
                m,
                &mut self.mechs[m as usize],
                &mut self.cable,
                &mut self.ions,
                &mut self.events,
                &mut self.netcon_args,
                self.celsius,
                &mut self.counters,
                Call::looping(kind, t, dt),
            );
            if result.is_err() {
                break;
            }
            if kind == KernelKind::State
                && let Some(data) = &self.mechs[m as usize].abi.data
            {
                t = data.t;
            }
        }
        if kind == KernelKind::State {
            self.t = t;
        }
        self.counters.add_kernel_time(kind, start);
        result
    }

    /// NEURON's finitialize(v_init) (§2.3).
    pub fn finitialize(&mut self) -> Result<(), SimError> {
        self.plan = KernelPlan::new(&self.mechs);
        self.plan.bind_finite_check(&self.cable, &self.mechs);
        // The kernels' addresses are worked out again on the first call of each mechanism.
        for set in &mut self.mechs {
            set.abi.data = None;
        }
        self.t = 0.0;
        self.events.queue.clear();
        if !self.plays.is_empty() {
            // Vector.play: the first events, those due at t ≤ 0 delivered before v_init and
            // INITIAL (NEURON's nrn_play_init and the delivery after it)
            self.play_init();
            self.deliver(0.0)?;
        }
        for r in &mut self.events.spike_records {
            r.times.clear();
        }
        self.recorder.clear();
        let mut recorder = std::mem::take(&mut self.recorder);
        // SAFETY: the addresses are slots of the simulation's arrays, which stay where they are
        // (see `Simulation::slot_address`) until the simulation is dropped, and with it the
        // recorder; the next finitialize binds them again.
        unsafe { recorder.bind(|r| self.slot_address(r).map(|p| p.as_ptr().cast_const())) };
        self.recorder = recorder;
        if self.tstop.is_finite() && self.tstop > 0.0 && self.dt > 0.0 {
            self.recorder
                .reserve_for((self.tstop / self.dt).round() as u64);
        }
        self.counters.steps = 0;
        self.cable.v.fill(self.v_init);
        for ion in &mut self.ions {
            ion.initialize(self.celsius);
        }
        for (args, nc) in self.netcon_args.iter_mut().zip(&self.events.netcons) {
            args.copy_from_slice(&nc.initial_args);
        }
        self.all(KernelKind::BeforeInitial, 0.0)?;
        // Mechanisms with membrane first (they are ordered with concentration writers first), then
        // artificial cells, as NEURON does.
        for artificial in [false, true] {
            for m in 0..self.mechs.len() {
                if (self.mechs[m].kind() == MechanismKind::ArtificialCell) == artificial {
                    self.timed_kernel(m, Call::looping(KernelKind::Init, 0.0, self.dt))?;
                }
            }
        }
        for nc in 0..self.events.netcons.len() {
            if let Some(target) = self.events.netcons[nc].target {
                let call = Call {
                    kind: KernelKind::NetReceiveInit,
                    t: 0.0,
                    dt: self.dt,
                    instance: target.instance as u64,
                    flag: 0.0,
                    netcon: Some(nc as u32),
                };
                self.timed_kernel(target.mech as usize, call)?;
            }
        }
        self.all(KernelKind::AfterInitial, 0.0)?;
        for d in &mut self.events.detectors {
            d.above = self.cable.v[d.node as usize] > d.threshold;
        }
        self.deliver(0.0)?;
        self.setup_tree_matrix(0.0)?;
        self.all(KernelKind::BeforeStep, 0.0)?;
        self.check_finite()?;
        self.initialized = true;
        self.sample();
        Ok(())
    }

    /// Delivers every queued event due at or before `until`, each with t set to its own time.
    /// The whole delivery loop is timed as NetReceive kernel time (one clock read before and one
    /// after, none when nothing is due).
    #[inline(always)]
    fn deliver(&mut self, until: f64) -> Result<(), SimError> {
        if !self.events.queue.has_due(until) {
            return Ok(());
        }
        self.deliver_due(until)
    }

    #[inline(never)]
    fn deliver_due(&mut self, until: f64) -> Result<(), SimError> {
        let start = self.counters.start();
        let mut result = Ok(());
        while let Some(e) = self.events.queue.pop_due(until) {
            self.counters.events_delivered += 1;
            if e.target.mech == super::play::PLAY_MECH {
                self.play_deliver(e.target.instance, e.t);
                continue;
            }
            let call = Call {
                kind: KernelKind::NetReceive,
                t: e.t,
                dt: self.dt,
                instance: e.target.instance as u64,
                flag: e.flag,
                netcon: e.netcon,
            };
            result = self.kernel(e.target.mech as usize, call);
            if self.for_netcons.used() && result.is_ok() {
                result = self.run_for_netcons(e.target, e.t, e.flag);
            }
            if result.is_err() {
                break;
            }
        }
        self.counters.add_kernel_time(KernelKind::NetReceive, start);
        result
    }

    /// rhs and d from the mechanisms' currents at `t`, then capacitance and axial terms (§2.2 step 3).
    fn setup_tree_matrix(&mut self, t: f64) -> Result<(), SimError> {
        self.currents(t)?;
        self.cable.add_capacitance_and_axial(self.cj());
        Ok(())
    }

    /// The matrix's factor of the capacitance.
    fn cj(&self) -> f64 {
        if self.secondorder > 0 {
            2.0 / self.dt
        } else {
            1.0 / self.dt
        }
    }

    /// rhs and d from the mechanisms' currents at `t` (the first half of `setup_tree_matrix`).
    fn currents(&mut self, t: f64) -> Result<(), SimError> {
        ions::zero_pair(&mut self.cable.rhs, &mut self.cable.d);
        for ion in &mut self.ions {
            ion.before_currents(self.celsius);
        }
        self.all(KernelKind::BeforeBreakpoint, t)?;
        self.all(KernelKind::Current, t)
    }

    /// One fadvance (§2.2).
    pub fn step(&mut self) -> Result<(), SimError> {
        if !self.initialized {
            self.finitialize()?;
        }
        let dt = self.dt;
        // NEURON checks thresholds and WATCH conditions at the start of a step, on the voltages
        // and states the previous one left (deliver_net_events), so a crossing in the last step of
        // a run is not seen, as with NEURON's psolve and continuerun.
        self.detect(self.t)?;
        self.deliver(self.t + 0.5 * dt)?;
        self.t += 0.5 * dt;
        let t_mid = self.t;
        self.play_continuous(t_mid);
        // setup_tree_matrix, then the solve (the cable makes the capacitance and axial terms and
        // the elimination in fewer passes).
        self.currents(t_mid)?;
        // Without any membrane current (mechanisms that only host abstract units, like the closed
        // loop's Morris-Lecar neurons) a cable at rest stays at rest: skip its matrix.
        if self.plan.without_currents() && self.secondorder != 2 && self.cable.at_rest() {
            self.counters.resting_steps += 1;
        } else {
            self.solve_and_update_v();
        }
        self.t += 0.5 * dt;
        self.play_continuous(self.t);
        self.all(KernelKind::State, self.t)?;
        // after runge's moves of t (`run_all`)
        let t = self.t;
        if self.diffusion.used() {
            self.longitudinal_diffusion(t)?;
        }
        self.all(KernelKind::AfterSolve, t)?;
        self.all(KernelKind::BeforeStep, t)?;
        self.counters.steps += 1;
        self.check_finite()?;
        if self.recorder.due(self.counters.steps) {
            self.sample();
        }
        self.deliver(t + 0.5 * dt)?;
        Ok(())
    }

    /// The matrix (capacitance, axial terms, elimination), the second-order ion currents and
    /// v += Δv (once more under second order).
    fn solve_and_update_v(&mut self) {
        self.cable.assemble_and_solve(self.cj());
        if self.secondorder == 2 {
            for ion in &mut self.ions {
                let [_, _, _, i, didv] = &mut ion.fields;
                for (k, &node) in ion.node.iter().enumerate() {
                    i[k] += didv[k] * self.cable.rhs[node as usize];
                }
            }
        }
        let factor = if self.secondorder > 0 { 2.0 } else { 1.0 };
        for (v, dv) in self.cable.v.iter_mut().zip(&self.cable.rhs) {
            *v += factor * dv;
        }
    }

    /// Threshold detection and armed WATCH conditions, at the start of a step.
    fn detect(&mut self, t: f64) -> Result<(), SimError> {
        for k in 0..self.events.detectors.len() {
            let v = self.cable.v[self.events.detectors[k].node as usize];
            if self.events.detectors[k].check(v) {
                // NEURON dates a threshold crossing 1e-10 ms after the step's t (its `teps`), so the
                // spike is ordered after everything delivered at t (tests/data/neuron/two_cells.out).
                self.events.detector_spike(k, t + THRESHOLD_EPS);
            }
        }
        self.all(KernelKind::Watch, t)
    }

    fn sample(&mut self) {
        let t = self.t;
        if self.recorder.is_bound() {
            self.recorder.sample_bound(t);
            return;
        }
        let (cable, mechs, ions) = (&self.cable, &self.mechs, &self.ions);
        self.recorder
            .sample(t, |r| super::read_var(t, cable, mechs, ions, r));
    }

    /// NaN or Inf in a voltage or a state stops the run, naming the mechanism, variable, place and
    /// time.
    fn check_finite(&self) -> Result<(), SimError> {
        // The common case, everything finite, is one branch-free pass per array, all summed into
        // one test; the search for what went wrong runs only when something did.
        let total = if self.plan.finite_check.is_empty() {
            let mut total = nonfinite_sum(&self.cable.v);
            for &(m, c) in &self.plan.state_columns {
                total += nonfinite_sum(&self.mechs[m as usize].columns[c as usize]);
            }
            total
        } else {
            #[allow(clippy::eq_op)] // x − x: see `nonfinite_sum`
            self.plan.finite_check.iter().fold(0.0, |total, &p| {
                // SAFETY: `bind_finite_check` took these addresses from arrays that stay in place.
                let x = unsafe { *p };
                total + (x - x)
            })
        };
        if total == 0.0 {
            return Ok(());
        }
        self.nonfinite_error()
    }

    /// The error for the first NaN or Inf in a voltage or a STATE (`check_finite` found one).
    #[cold]
    #[inline(never)]
    fn nonfinite_error(&self) -> Result<(), SimError> {
        if let Some(n) = self.cable.v.iter().position(|v| !v.is_finite()) {
            let sec = &self.cable.sections[self.cable.section_of[n] as usize];
            let suspects = self.nonfinite_at_node(n as u32);
            let why = if suspects.is_empty() {
                String::new()
            } else {
                format!("; not finite there: {}", suspects.join(", "))
            };
            return Err(SimError {
                t: self.t,
                message: format!(
                    "membrane potential became {} in section `{}` (node {n}){why}",
                    self.cable.v[n], sec.name
                ),
            });
        }
        for set in &self.mechs {
            for (c, col) in set.exe.ir().columns.iter().enumerate() {
                if col.class != VarClass::State {
                    continue;
                }
                if let Some(i) = set.columns[c].iter().position(|x| !x.is_finite()) {
                    return Err(SimError {
                        t: self.t,
                        message: format!(
                            "state `{}` of mechanism `{}` at {} became {}",
                            col.name,
                            set.name(),
                            set.labels[i],
                            set.columns[c][i]
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// The mechanism variables of the instances in node `n`'s section that are NaN or Inf
    /// (`hh.ina = NaN`), at most a few, for the error of a voltage that went so: one of them is
    /// most likely where it started (the section's first node, its 0 end, gets its v from the
    /// segments' through the axial terms).
    fn nonfinite_at_node(&self, n: u32) -> Vec<String> {
        let section = self.cable.section_of[n as usize];
        let mut found = Vec::new();
        for set in &self.mechs {
            let here = |m: &u32| self.cable.section_of.get(*m as usize) == Some(&section);
            for (i, _) in set.node_index.iter().enumerate().filter(|(_, m)| here(m)) {
                for (c, col) in set.exe.ir().columns.iter().enumerate() {
                    let value = set.columns[c].get(i).copied().unwrap_or(0.0);
                    if col.class != VarClass::Internal && !value.is_finite() {
                        found.push(format!(
                            "{}.{} = {value} at {}",
                            set.name(),
                            col.name,
                            set.labels[i]
                        ));
                    }
                }
            }
        }
        found.truncate(5);
        found
    }

    /// Total number of spikes recorded by the `[[spikes]]` entries.
    pub fn spike_count(&self) -> usize {
        self.events
            .spike_records
            .iter()
            .map(|r| r.times.len())
            .sum()
    }
}

/// +0.0 when every value is finite, NaN otherwise: x − x is +0.0 for a finite x and NaN for NaN or
/// ±Inf, so the sum over all values is +0.0 exactly when all are finite (and sums of such sums
/// are too). Long arrays get four running sums and no early exit, so that the loop runs at the
/// speed of memory (this runs every step over every voltage and STATE); short ones, as in small
/// models, one sum without the set-up.
#[allow(clippy::eq_op)] // x − x is the point: it is not 0 for NaN and ±Inf
#[inline]
fn nonfinite_sum(xs: &[f64]) -> f64 {
    if xs.len() < 16 {
        return xs.iter().fold(0.0, |total, x| total + (x - x));
    }
    let mut sums = [0.0f64; 4];
    let chunks = xs.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            sums[k] += c[k] - c[k];
        }
    }
    let mut total = sums[0] + sums[1] + sums[2] + sums[3];
    for x in rest {
        total += x - x;
    }
    total
}

#[cfg(test)]
fn all_finite(xs: &[f64]) -> bool {
    nonfinite_sum(xs) == 0.0
}

/// Detector bookkeeping used by `build`.
pub(crate) fn add_detector(events: &mut EventState, node: u32, threshold: f64) -> u32 {
    if let Some(k) = events
        .detectors
        .iter()
        .position(|d| d.node == node && d.threshold == threshold)
    {
        return k as u32;
    }
    events.detectors.push(Detector {
        node,
        threshold,
        above: false,
    });
    events.netcons_of_detector.push(Vec::new());
    events.records_of_detector.push(Vec::new());
    (events.detectors.len() - 1) as u32
}

pub(crate) fn source_detector(events: &mut EventState, source: Source) -> Option<u32> {
    match source {
        Source::Voltage { node, threshold } => Some(add_detector(events, node, threshold)),
        Source::Cell(_) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::all_finite;
    use crate::sim::Simulation;
    use std::path::Path;

    /// Steps `model` 10 times, puts `bad` into `var` (or node 0's v) and steps until the run
    /// stops; with `one_loop` false the finiteness check goes array by array.
    fn stop_after_bad_value(var: Option<&str>, bad: f64, one_loop: bool) -> (u64, String) {
        let path = Path::new("models/bench/hh_single/model.toml");
        let mut sim = Simulation::from_model_file(path).expect("model builds");
        sim.finitialize().expect("initialises");
        assert!(
            !sim.plan.finite_check.is_empty(),
            "a small model gets the one loop"
        );
        if !one_loop {
            sim.plan.finite_check.clear();
        }
        for _ in 0..10 {
            sim.step().expect("finite");
        }
        match var {
            Some(name) => {
                let r = sim.resolve(name).expect("variable exists");
                sim.set(r, bad);
            }
            None => sim.cable.v[0] = bad,
        }
        for _ in 0..5 {
            if let Err(e) = sim.step() {
                return (sim.counters.steps, e.to_string());
            }
        }
        panic!("{bad} in {var:?} did not stop the run");
    }

    #[test]
    fn a_nan_or_inf_stops_the_step_that_made_it_with_either_check() {
        for var in [None, Some("soma(0.5).hh.m"), Some("soma(0.5).hh.n")] {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let (steps, message) = stop_after_bad_value(var, bad, true);
                assert_eq!(steps, 11, "{var:?} {bad}: {message}");
                assert_eq!(
                    (steps, message.clone()),
                    stop_after_bad_value(var, bad, false),
                    "{var:?} {bad}"
                );
                assert!(message.contains("became"), "{message}");
            }
        }
    }

    /// A voltage that went NaN because a mechanism's parameter is infinite: the error names the
    /// mechanism variables of that section that are not finite.
    #[test]
    fn a_nan_voltage_names_the_mechanism_values_that_are_not_finite() {
        let (_, message) = stop_after_bad_value(Some("soma(0.5).hh.gnabar"), f64::INFINITY, true);
        assert!(
            message.contains("membrane potential became NaN")
                && message.contains("hh.gnabar = inf at soma(0.5)"),
            "{message}"
        );
    }

    #[test]
    fn all_finite_finds_nan_and_infinities_anywhere() {
        assert!(all_finite(&[]));
        // Short arrays take the one-sum loop, long ones the four sums.
        for len in [7, 37] {
            let mut xs: Vec<f64> = [1.5, -2.0, 0.0, -0.0, 1e308, -1e-308, 3.0]
                .into_iter()
                .cycle()
                .take(len)
                .collect();
            assert!(all_finite(&xs));
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for k in 0..xs.len() {
                    let keep = xs[k];
                    xs[k] = bad;
                    assert!(!all_finite(&xs), "{bad} at {k} of {len}");
                    xs[k] = keep;
                }
            }
        }
    }
}
