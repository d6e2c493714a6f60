//! The kernel IR: what a checked mechanism becomes, and what both the Cranelift back end and the
//! reference interpreter execute.
//!
//! A [`Mechanism`] is a set of kernels over structure-of-arrays instance data. Every kernel is a loop
//! over instances (`for i in 0..count { body }`), except `net_receive`, which runs for the one instance
//! an event is delivered to (`KernelData::instance`). Solvers (cnexp, derivimplicit, sparse, …), TABLEs,
//! the finite-difference conductance and the ion-current bookkeeping are all lowered into plain
//! statements here, so back ends only have to know a handful of constructs.
//!
//! Values are `f64` everywhere; comparisons and logical operators give 0.0 or 1.0 (NMODL lets
//! relational values be used as numbers); a condition is true when it is not 0.0.

use serde::Serialize;

/// Index of a [`Column`] in [`Mechanism::columns`].
pub type ColumnId = u32;
/// Index of a [`Global`] in [`Mechanism::globals`].
pub type GlobalId = u32;
/// Index of a local variable of the kernel or function being executed.
pub type LocalId = u32;
/// Index of a [`Function`] in [`Mechanism::functions`].
pub type FunctionId = u32;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum MechanismKind {
    /// SUFFIX: one instance per segment it is inserted in; currents in mA/cm², conductances S/cm².
    Density,
    /// POINT_PROCESS: placed at a node; currents in nA, conductances µS (scaled by 100/area).
    PointProcess,
    /// ARTIFICIAL_CELL: no voltage, no current; INITIAL and NET_RECEIVE only.
    ArtificialCell,
}

/// What a variable is, as NEURON classifies it (for the model file: what may be set, recorded).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum VarClass {
    Parameter,
    Assigned,
    State,
    /// A mechanism's own contribution to an ion current it WRITEs (`ina` of hh).
    IonCurrent,
    /// Storage the lowering introduced (table snapshots, saved values); never shown to users.
    Internal,
}

/// One per-instance column of `f64`. Array variables `x[n]` occupy `n` consecutive columns, the first
/// of which carries `array_len = n`; the others have `array_len = 0` and the name `x[k]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Column {
    pub name: String,
    pub class: VarClass,
    /// Declared RANGE (or a STATE): visible per instance from the model file and recordable.
    pub range: bool,
    /// Initial value in new instances (PARAMETER default; 0 otherwise).
    pub default: f64,
    pub unit: Option<String>,
    pub array_len: u32,
}

/// One per-mechanism `f64` (PARAMETERs not in RANGE, GLOBALs, tables and their snapshots,
/// `usetable_<suffix>`). Arrays occupy consecutive globals, like columns.
///
/// (Added by lowering, conventions the simulator relies on:) a FUNCTION_TABLE `f` has internal
/// globals the model file fills before INITIAL: `_ft_f_n`, `_ft_f_x[1000]`, `_ft_f_y[1000]` for one
/// argument; `_ft_f_n1`, `_ft_f_n2`, `_ft_f_x1[100]`, `_ft_f_x2[100]`, `_ft_f_y[10000]` (row-major)
/// for two (see `crate::mech::ftable`). LOCAL arrays of kernels and functions are internal globals
/// `_local<k>_<name>` used as scratch.
///
/// (Added after lowering, by [`crate::mech::recursion`]:) a mechanism whose FUNCTIONs/PROCEDUREs
/// call one another in a cycle has, per cycle, the internal global `_recursion_depth_<g>` (`g` the
/// cycle's first function: the calls of the cycle's functions under way) and, for each function
/// `f` on a cycle, `_recursion_at_f`, whose value is the depth limit and whose `unit` is where `f`
/// is defined (`file:line:col`), for the message.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Global {
    pub name: String,
    pub class: VarClass,
    pub value: f64,
    pub unit: Option<String>,
    pub array_len: u32,
}

/// The fields of an ion that a mechanism can see through a [`Place::Ion`], in this order in
/// `KernelData::ion_fields` (slot `s`, field `f` is at `s * ION_FIELDS + f`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[repr(u32)]
pub enum IonField {
    /// Reversal potential `e<ion>` (mV).
    E = 0,
    /// Inside concentration `<ion>i` (mM).
    Ci = 1,
    /// Outside concentration `<ion>o` (mM).
    Co = 2,
    /// Total ion current `i<ion>` (mA/cm²), summed over all writers.
    I = 3,
    /// Total d i<ion> / dv (S/cm²), summed over all writers.
    Didv = 4,
}

pub const ION_FIELDS: usize = 5;

/// A USEION statement: which ion, what is read and written.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IonUse {
    pub ion: String,
    pub valence: f64,
    pub reads: Vec<IonField>,
    pub writes: Vec<IonField>,
}

/// A POINTER variable: per instance, the address of a variable of some other mechanism or node,
/// bound by the model file.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PointerSlot {
    pub name: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum NodeField {
    /// Membrane potential (mV).
    V,
    /// Right-hand side of the node's row (the current balance), accumulated by `current`.
    Rhs,
    /// Diagonal of the node's row, accumulated by `current`.
    D,
    /// Segment area (µm²).
    Area,
    /// Segment diameter (µm).
    Diam,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Place {
    Local(LocalId),
    /// Column of the current instance.
    Column(ColumnId),
    /// Element `index` (0-based, checked against `len`) of the array starting at `base`.
    /// (Added by lowering, documenting what both back ends do:) the index value is truncated toward
    /// zero like C's `(int)`; NaN, < 0 or ≥ len records `FailCode::IndexOutOfRange` with the value,
    /// reads 0.0 and skips the write. Same for `GlobalIndexed`.
    ColumnIndexed {
        base: ColumnId,
        len: u32,
        index: Box<Expr>,
    },
    Global(GlobalId),
    GlobalIndexed {
        base: GlobalId,
        len: u32,
        index: Box<Expr>,
    },
    /// A field of the node the instance sits on (`KernelData::node_index`).
    Node(NodeField),
    /// A field of ion slot `slot` at the instance's location (`KernelData::ion_index`).
    Ion {
        slot: u32,
        field: IonField,
    },
    /// The variable a POINTER slot of the instance points to.
    Pointer(u32),
    /// Argument `k` of NET_RECEIVE: the delivering NetCon's weight vector (`KernelData::net_args`).
    NetArg(u32),
    /// Simulation time (ms): t_old + dt/2 in `current`, the new t in `state`, the event time in
    /// `net_receive`. A write (METHOD runge moves t, as NEURON's `runge` does) changes t for the
    /// rest of the call, the later instances included; the simulator takes the t a `state` kernel
    /// leaves as the simulation's t.
    Time,
    Dt,
    Celsius,
    /// The `flag` of the event being delivered (0 for NetCon events).
    Flag,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum UnaryOp {
    Neg,
    /// 1.0 if the operand is 0.0, else 0.0.
    Not,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    /// `pow(a, b)` (NMODL's `^`).
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    /// 1.0 if both are non-zero (both are evaluated).
    And,
    Or,
}

/// libm functions, called through imported symbols by the JIT and `f64` methods by the interpreter
/// (the same libm underneath, so results are bit-identical).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum MathFn {
    Exp,
    Log,
    Log10,
    Sqrt,
    Fabs,
    Floor,
    Ceil,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Erf,
    /// Two arguments.
    Pow,
    /// Two arguments.
    Atan2,
    /// Two arguments.
    Fmod,
}

/// Calls back into the simulator (through `KernelData::runtime`); each returns an `f64` (0 when the
/// NMODL function has no value).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum RuntimeFn {
    /// `net_send(delay, flag)`, lowered with the absolute delivery time: args `[t_deliver, flag]`.
    NetSend,
    /// `net_event(t)`: args `[t]`.
    NetEvent,
    /// `net_move(t)`: args `[t_deliver]`.
    NetMove,
    /// Uniform on [0, 1] (`scop_random`, `unirand`): this and the next four share one stream per
    /// simulation, NEURON 9.0.2's (`crate::mech::scoprand`).
    Uniform,
    /// `normrand(mean, sd)`.
    Normal,
    /// `exprand(mean)`.
    Exponential,
    /// `poisrand(mean)`.
    Poisson,
    /// `set_seed(seed)` / `setseed(seed)`.
    SetSeed,
    /// `at_time(t)`: 1.0 when the step passes t (and tells the simulator about the discontinuity).
    AtTime,
    /// NEURON 9's RANDOM functions on the instance's Random123 stream of one RANDOM variable:
    /// args `[op, var, a, b, c]`, op a `crate::mech::random123::RandomOp` code, var the index into
    /// [`Mechanism::randoms`], a–c the operation's arguments (0 when unused).
    Random,
    /// Record a failure (`code`, `value`) for this instance; the simulator stops with a message.
    /// args `[code, value]`, codes in [`FailCode`].
    Fail,
}

/// Why a kernel failed: reported by the simulator with the mechanism, instance and time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[repr(u32)]
pub enum FailCode {
    /// An array index (the value) outside the declared size.
    IndexOutOfRange = 1,
    /// Newton iteration of derivimplicit / sparse / NONLINEAR did not converge.
    NoConvergence = 2,
    /// A singular matrix in a linear solve.
    SingularMatrix = 3,
    /// A `while` loop ran more than the iteration limit.
    LoopLimit = 4,
    /// A LAG history needs more points than its ring holds (the value: the ring's capacity).
    LagHistoryFull = 5,
    /// A FUNCTION or PROCEDURE on a call cycle was called while more calls of such functions than
    /// the limit were under way (the value: its [`FunctionId`]); see [`crate::mech::recursion`].
    RecursionLimit = 6,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Expr {
    Const(f64),
    Load(Place),
    Unary(UnaryOp, Box<Expr>),
    Binary(BinaryOp, Box<Expr>, Box<Expr>),
    Math(MathFn, Vec<Expr>),
    /// A FUNCTION of this mechanism (its result), called for the current instance.
    Call(FunctionId, Vec<Expr>),
    /// `if cond != 0 { a } else { b }`, only the chosen branch evaluated.
    Select(Box<Expr>, Box<Expr>, Box<Expr>),
    Runtime(RuntimeFn, Vec<Expr>),
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Stmt {
    Assign(Place, Expr),
    If {
        cond: Expr,
        then: Vec<Stmt>,
        otherwise: Vec<Stmt>,
    },
    While {
        cond: Expr,
        body: Vec<Stmt>,
    },
    /// Evaluate for its effects (a PROCEDURE call, `net_send`, …).
    Eval(Expr),
    /// Solve the dense system `a · x = b` (row-major `n × n`), with partial pivoting, into locals
    /// `out` (Gaussian elimination in [`crate::mech::solve_dense`], shared by both back ends so the
    /// results are bit-identical). A singular matrix records `FailCode::SingularMatrix` and (added by
    /// lowering, so both back ends agree) sets every `out` local to NaN.
    SolveDense {
        n: u32,
        a: Vec<Expr>,
        b: Vec<Expr>,
        out: Vec<LocalId>,
    },
    /// Leave the current FUNCTION/PROCEDURE (its result is its result local).
    Return,
}

/// A FUNCTION or PROCEDURE that kernels call. Locals `0..params` are the arguments; a FUNCTION's
/// value is local `result` when it returns.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Function {
    pub name: String,
    pub params: u32,
    pub locals: Vec<String>,
    pub result: Option<LocalId>,
    pub body: Vec<Stmt>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Kernel {
    pub name: String,
    /// Names of the kernel's locals (for printing); all start at 0.0 for each instance.
    pub locals: Vec<String>,
    pub body: Vec<Stmt>,
}

/// Which kernel: the simulator calls them at the points of NEURON's fixed step
/// (docs/neuron-semantics.md §2.2–2.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum KernelKind {
    /// INITIAL, after states are set to their `<state>0` defaults.
    Init,
    /// The statements after SOLVE in BREAKPOINT, evaluated at v + 0.001 and v, with the conductance
    /// by finite difference; accumulates into node rhs/d (and ion i/didv).
    Current,
    /// The SOLVE'd blocks (and, for a BREAKPOINT without currents, the rest of BREAKPOINT).
    State,
    /// NET_RECEIVE, for `KernelData::instance`, with `net_args` and `flag`.
    NetReceive,
    /// INITIAL inside NET_RECEIVE: initialises the per-NetCon arguments (`net_args`).
    NetReceiveInit,
    BeforeInitial,
    AfterInitial,
    BeforeBreakpoint,
    AfterSolve,
    BeforeStep,
    /// Tests the armed WATCH conditions after each step (NEURON's watch check): arming in
    /// NET_RECEIVE/INITIAL is lowered to writes of internal columns, and this kernel sends the
    /// self-event (`RuntimeFn::NetSend` at the current t with the WATCH's flag) when an armed
    /// condition turns true.
    Watch,
    /// (Added for LONGITUDINAL_DIFFUSION, which the simulator applies between neighbouring segments.)
    /// Per instance, evaluates for every element `k` of each diffusing STATE `x` the statement's
    /// coefficient into the internal column `_ldiff_<x>` (element `k`, e.g. `_ldiff_ca[2]`) and the
    /// element's COMPARTMENT volume into `_ldvol_<x>` (1.0 without a COMPARTMENT), in the units of
    /// the .mod file (NEURON: flux = coefficient · Δconcentration / distance, divided by the volume).
    /// Run it before the simulator's diffusion step, after `State`. A mechanism without
    /// LONGITUDINAL_DIFFUSION has no such kernel.
    LongitudinalDiffusion,
    /// (Added for FOR_NETCONS.) The body of NET_RECEIVE's `FOR_NETCONS(args) { }` loop. NET_RECEIVE
    /// sets the internal column `_fornetcons_pending` of its instance to 1 instead of looping; right
    /// after that NET_RECEIVE call the simulator runs this kernel once per NetCon targeting the
    /// instance, with `net_args` pointing to that NetCon's weight vector (the loop's arguments are
    /// its first elements) and `t`/`flag` of the event, and then sets `_fornetcons_pending` back to 0. The kernel loops over all
    /// instances like `State` but only the pending one does anything. (Lowering refuses a loop whose
    /// deferral past the rest of NET_RECEIVE would change the result.)
    ForNetcons,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Mechanism {
    /// SUFFIX or point-process/artificial-cell name (`hh`, `ExpSyn`).
    pub name: String,
    pub kind: MechanismKind,
    pub columns: Vec<Column>,
    pub globals: Vec<Global>,
    pub ions: Vec<IonUse>,
    pub pointers: Vec<PointerSlot>,
    pub functions: Vec<Function>,
    pub kernels: Vec<(KernelKind, Kernel)>,
    /// Number of NET_RECEIVE arguments (the NetCon weight vector length); 0 without NET_RECEIVE.
    pub net_receive_args: u32,
    /// ELECTRODE_CURRENT: positive current depolarises (rhs += i, d -= g).
    pub electrode_current: bool,
    /// Whether the mechanism's `state` kernel must see dt halved when secondorder > 0: NEURON's
    /// `nrn_state` halves dt for a mechanism solved by derivimplicit, KINETIC, euler or runge (not
    /// for cnexp of linear equations).
    pub halve_dt_for_second_order: bool,
    /// The first SOLVE that NEURON's `nrn_state` (or INITIAL, after a STEADYSTATE) follows under
    /// secondorder with the extrapolation `state += dt · Dstate` (derivimplicit, KINETIC, euler,
    /// runge), named for messages; `None` when there is none (cnexp and the algebraic solves).
    pub second_order_extrapolated_by: Option<String>,
    /// Whether lowering emitted that extrapolation (`LowerOptions::second_order`): such a
    /// mechanism gives NEURON's numbers only in a simulation whose secondorder matches (2 with it,
    /// 0 without it).
    pub second_order_extrapolation: bool,
    /// The RANDOM variables (NEURON 9), in declaration order: each instance has one Random123
    /// stream per variable.
    pub randoms: Vec<String>,
}

impl Mechanism {
    /// Whether a kernel or function of the mechanism reads or writes `place` (an index place
    /// counts its index too).
    pub fn uses_place(&self, place: &Place) -> bool {
        let in_body = |body: &[Stmt]| stmts_use(body, place);
        self.kernels.iter().any(|(_, k)| in_body(&k.body))
            || self.functions.iter().any(|f| in_body(&f.body))
    }

    pub fn kernel(&self, kind: KernelKind) -> Option<&Kernel> {
        self.kernels
            .iter()
            .find(|(k, _)| *k == kind)
            .map(|(_, k)| k)
    }

    pub fn column(&self, name: &str) -> Option<ColumnId> {
        self.columns
            .iter()
            .position(|c| c.name == name)
            .map(|i| i as ColumnId)
    }

    pub fn global(&self, name: &str) -> Option<GlobalId> {
        self.globals
            .iter()
            .position(|g| g.name == name)
            .map(|i| i as GlobalId)
    }
}

/// Whether `stmts` read or write `place`.
fn stmts_use(stmts: &[Stmt], place: &Place) -> bool {
    let expr = |e: &Expr| crate::mech::solve::depends_on(e, place);
    stmts.iter().any(|s| match s {
        Stmt::Assign(p, e) => p == place || expr(e) || expr(&Expr::Load(p.clone())),
        Stmt::If {
            cond,
            then,
            otherwise,
        } => expr(cond) || stmts_use(then, place) || stmts_use(otherwise, place),
        Stmt::While { cond, body } => expr(cond) || stmts_use(body, place),
        Stmt::Eval(e) => expr(e),
        Stmt::SolveDense { a, b, .. } => a.iter().chain(b).any(expr),
        Stmt::Return => false,
    })
}
