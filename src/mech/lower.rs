//! AST → kernel IR.
//!
//! One pass collects the NEURON block and the declarations into a symbol table (NEURON's variable
//! classes: RANGE/GLOBAL parameters and assigned, STATEs, ion variables, POINTERs, the special
//! variables), then every block is lowered into the kernels of [`KernelKind`]:
//!
//! - `Init`: v is loaded, every STATE is set to `<state>0`, then INITIAL (a `SOLVE … STEADYSTATE`
//!   inside it runs the solver with dt = 1e9).
//! - `Current` (only when the mechanism writes a current): the statements of BREAKPOINT other than
//!   SOLVE, evaluated at v + 0.001 and at v with the old states; the conductance and every written
//!   ion's di/dv by NEURON's finite difference; node rhs/d and ion i/didv accumulated as nocmodl does
//!   (point processes scale by `1e2/area`). Options: CONDUCTANCE hints, or one evaluation at v and
//!   the symbolic derivative ([`Conductance::Symbolic`]).
//! - `State`: the SOLVE'd blocks with the new v (and, without currents, the rest of BREAKPOINT after
//!   them, in source order).
//! - `NetReceive`/`NetReceiveInit`, BEFORE/AFTER blocks.
//!
//! Solvers live in [`crate::mech::solve`], TABLEs in [`crate::mech::table`]. Name resolution is done
//! here with a small resolver of our own (the checker was not available when this was written); it
//! follows NEURON's rules for which names are columns and which are globals.
//!
//! Anything that cannot be compiled (VERBATIM, DISCRETE, …) is refused with an error naming the
//! construct and its line; the rest of the file is still lowered so all problems are reported.
//! (What the checker already refuses, such as a FUNCTION_TABLE without arguments, never gets here
//! through `compile`; the few such refusals kept here are defensive.)

use crate::mech::ir::{self, *};
use crate::mech::solve::{self, add, bin, c, cnexp, div, load, mul, neg, newton, sub};
use crate::mech::table::{TableSpec, table_function};
use crate::nmodl::ast::{self, ExprKind, ItemKind, NeuronStmtKind, StmtKind};
use crate::nmodl::diag::Diagnostic;
use crate::nmodl::source::{SourceMap, Span};
use crate::nmodl::units::UnitEnv;
use std::collections::{HashMap, HashSet};

/// Choices that change the generated code (all off by default: NEURON's behaviour).
#[derive(Clone, Debug, Default)]
pub struct LowerOptions {
    /// Use BREAKPOINT's `CONDUCTANCE g [USEION ion]` hints for the conductance instead of NEURON's
    /// finite difference (one evaluation at v). Only when every written current has a hint (same
    /// ion, or no ion for NONSPECIFIC/ELECTRODE currents); otherwise a warning and the default.
    pub conductance_hints: bool,
    /// How di/dv is computed when there are no (usable) CONDUCTANCE hints.
    pub conductance: Conductance,
    /// Lower for a simulation with secondorder = 2: follow each SOLVE that NEURON's `nrn_state`
    /// extrapolates under secondorder (derivimplicit, KINETIC, euler, runge; a STEADYSTATE in
    /// INITIAL) with `state += dt · Dstate`, as nocmodl's generated code does when `secondorder` is
    /// set (see [`Lowerer::extrapolate`]). The simulator compiles with this on exactly when the
    /// model's secondorder is 2.
    pub second_order: bool,
}

/// How the Current kernel gets the conductance di/dv of the currents.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Conductance {
    /// NEURON's: BREAKPOINT evaluated at v + 0.001 and at v, g = Δi / 0.001.
    #[default]
    Difference,
    /// One evaluation at v and the exact derivative of the current expressions with respect to v.
    /// Where a current depends on v in a way that cannot be differentiated (through a FUNCTION or
    /// PROCEDURE call, an array element, a linear solve), a warning naming the mechanism and the
    /// finite difference.
    Symbolic,
}

/// Points one LAG history of an instance holds (enough for tau up to about this many steps; the
/// Current kernel's two calls per step overwrite one point). Each point is a (t, x) pair of f64,
/// so every LAG costs 64 KiB per instance (640 MB for 10 000 instances): tau is a PARAMETER that
/// may change after compiling, so the ring cannot be sized from tau / dt here. A run that needs
/// more stops with `FailCode::LagHistoryFull`.
pub const LAG_CAPACITY: u32 = 4096;

/// Where one `LAG x BY tau` keeps its result and its per-instance history: a ring of (t, x) points
/// from the oldest still needed (`oldest`, an index into the ring) to the newest (`count` points; 0
/// = not started), the last interpolated value, and the tau the history was recorded for.
#[derive(Clone, Debug)]
struct LagHistory {
    result: Place,
    times: ColumnId,
    values: ColumnId,
    oldest: ColumnId,
    count: ColumnId,
    interpolated: ColumnId,
    lag: ColumnId,
}

/// NEURON's secondorder extrapolation after a solve (nocmodl's `if (secondorder)` loop after
/// derivimplicit, sparse, euler and runge, and after a STEADYSTATE in INITIAL): each state moves on
/// by `dt · Dstate`, dt being the kernel's (halved in nrn_state under secondorder; the full dt in
/// INITIAL, where a STEADYSTATE's Dstate belongs to its own long step and is tiny).
fn extrapolate(dstate: &[(Place, Expr)], dt: &Expr, out: &mut Vec<ir::Stmt>) {
    for (x, d) in dstate {
        out.push(ir::Stmt::Assign(
            x.clone(),
            add(load(x), mul(dt.clone(), d.clone())),
        ));
    }
}

/// Iterations after which a `while` loop fails with `FailCode::LoopLimit`.
pub const LOOP_LIMIT: f64 = 1e8;
/// NEURON's voltage step for the finite-difference conductance.
const DV: f64 = 0.001;
/// dt used for STEADYSTATE (a backward-Euler step this long lands on the steady state).
const STEADY_DT: f64 = 1e9;

/// Lowers a parsed module. `default_name` is the mechanism's name if the file has no SUFFIX (NEURON
/// uses the file name). Errors (and warnings) come back as diagnostics; `Err` when any is an error.
pub fn lower(
    module: &ast::Module,
    default_name: &str,
    options: &LowerOptions,
) -> Result<(Mechanism, Vec<Diagnostic>), Vec<Diagnostic>> {
    lower_with_sources(module, default_name, options, None)
}

/// [`lower`] with the module's source text, which the AST alone does not give: whether an
/// expression was written in parentheses. It decides how `net_send`'s delivery time is summed (see
/// [`net_send_time`]); without the sources every expression counts as unparenthesized.
pub fn lower_with_sources<'m>(
    module: &'m ast::Module,
    default_name: &str,
    options: &LowerOptions,
    sources: Option<&'m SourceMap>,
) -> Result<(Mechanism, Vec<Diagnostic>), Vec<Diagnostic>> {
    let mut l = Lowerer::new(default_name);
    l.sources = sources;
    l.conductance_hints = options.conductance_hints;
    l.conductance = options.conductance;
    l.second_order = options.second_order;
    l.mech.second_order_extrapolation = options.second_order;
    l.collect(module);
    l.lower_all();
    // a block lowered twice (BREAKPOINT at v and at v + 0.001 for the conductance) reports its
    // problems twice: once each is enough
    let mut seen: Vec<Diagnostic> = Vec::new();
    l.diags.retain(|d| {
        let new = !seen.contains(d);
        if new {
            seen.push(d.clone());
        }
        new
    });
    if l.diags.iter().any(|d| d.is_error()) {
        Err(l.diags)
    } else {
        Ok((l.mech, l.diags))
    }
}

/// The IR's operator for a source operator.
fn ir_op(op: ast::BinaryOp) -> BinaryOp {
    use ast::BinaryOp as A;
    match op {
        A::Or => BinaryOp::Or,
        A::And => BinaryOp::And,
        A::Lt => BinaryOp::Lt,
        A::Le => BinaryOp::Le,
        A::Gt => BinaryOp::Gt,
        A::Ge => BinaryOp::Ge,
        A::Eq => BinaryOp::Eq,
        A::Ne => BinaryOp::Ne,
        A::Add => BinaryOp::Add,
        A::Sub => BinaryOp::Sub,
        A::Mul => BinaryOp::Mul,
        A::Div => BinaryOp::Div,
        A::Pow => BinaryOp::Pow,
    }
}

#[derive(Clone, Debug)]
enum Sym {
    Column {
        id: ColumnId,
        len: u32,
    },
    Global {
        id: GlobalId,
        len: u32,
    },
    Const(f64),
    Fixed(Place),
    /// The membrane potential: where it lives depends on the kernel.
    V,
}

struct FuncInfo<'m> {
    id: FunctionId,
    is_function: bool,
    ast: &'m ast::Function,
}

#[derive(Clone, Copy)]
enum BlockKind {
    Derivative,
    Kinetic,
    Linear,
    NonLinear,
}

/// Where `x' = f` statements go while a block is lowered.
enum DerivSink {
    None,
    /// cnexp: update the state in place.
    Cnexp,
    /// Capture `f` into locals at the equation's position (derivimplicit builds its Jacobian
    /// from the whole block afterwards, `solve::derivimplicit`).
    Capture {
        states: Vec<Place>,
        f: Vec<Option<LocalId>>,
        /// derivimplicit: FUNCTION calls of the states written out (`solve::inline`), so that the
        /// residual and the symbolic Jacobian share their values.
        inline: bool,
    },
    Kinetic(Kinetic),
    /// NONLINEAR/LINEAR: `~ lhs = rhs` equations become residual rows.
    Equations {
        unknowns: Vec<Place>,
        rows: Vec<(LocalId, Vec<Option<LocalId>>)>,
    },
}

/// A CONSERVE statement: (coefficient per state index, local holding the total, replaced row).
type Conservation = (Vec<(usize, f64)>, LocalId, usize);

struct Kinetic {
    states: Vec<Place>,
    rhs: Vec<LocalId>,
    jac: Vec<Option<LocalId>>,
    volume: Vec<Option<LocalId>>,
    conserve: Vec<Conservation>,
    f_flux: Option<LocalId>,
    b_flux: Option<LocalId>,
}

struct Ctx {
    locals: Vec<String>,
    scopes: Vec<Vec<(String, LocalId)>>,
    v: Option<Place>,
    result: Option<(String, LocalId)>,
    net_args: Vec<String>,
    in_net_receive: bool,
    deriv: DerivSink,
    /// Statements that replace the current kernel body's INITIAL-in-NET_RECEIVE.
    net_init: Option<Vec<ir::Stmt>>,
    dt: Expr,
    /// Compile-time values of the variables of FROM loops unrolled inside solved blocks (so `ca[i]`
    /// names one STATE element and gets its own equation and Jacobian entries).
    unrolled: Vec<(String, f64)>,
    /// LOCAL arrays: (name, first global, length). They live in mechanism globals (scratch that
    /// each kernel or function call overwrites before use; kernels run one instance at a time).
    local_arrays: Vec<(String, GlobalId, u32)>,
}

impl Ctx {
    fn new(v: Option<Place>) -> Ctx {
        Ctx {
            locals: vec![],
            scopes: vec![vec![]],
            v,
            result: None,
            net_args: vec![],
            in_net_receive: false,
            deriv: DerivSink::None,
            net_init: None,
            dt: Expr::Load(Place::Dt),
            unrolled: vec![],
            local_arrays: vec![],
        }
    }

    fn local(&mut self, name: &str) -> LocalId {
        self.locals.push(name.to_string());
        (self.locals.len() - 1) as LocalId
    }

    fn declare(&mut self, name: &str) -> LocalId {
        let id = self.local(name);
        self.scopes.last_mut().unwrap().push((name.to_string(), id));
        id
    }

    fn lookup(&self, name: &str) -> Option<LocalId> {
        self.scopes
            .iter()
            .rev()
            .flat_map(|s| s.iter().rev())
            .find(|(n, _)| n == name)
            .map(|(_, id)| *id)
    }
}

struct Lowerer<'m> {
    mech: Mechanism,
    diags: Vec<Diagnostic>,
    syms: HashMap<String, Sym>,
    funcs: HashMap<String, FuncInfo<'m>>,
    blocks: HashMap<String, (BlockKind, &'m ast::NamedBlock)>,
    ghk: Option<FunctionId>,
    /// The IR functions of random_uniform / random_normal with arguments that have an effect,
    /// by (RandomOp code, RANDOM variable) (`Lowerer::random_function`).
    random_fns: Vec<((u32, usize), FunctionId)>,
    initial: Option<&'m ast::Block>,
    breakpoint: Option<&'m ast::Block>,
    net_receive: Option<&'m ast::NetReceive>,
    befores: Vec<(KernelKind, &'m ast::Block)>,
    /// Currents in nocmodl's summation order: written ion currents (USEION order), NONSPECIFIC,
    /// ELECTRODE. Each with the ion slot whose i/didv it feeds.
    currents: Vec<(String, Option<u32>)>,
    /// Column of `v` when some FUNCTION/PROCEDURE reads it (NEURON's per-instance `v`); otherwise each
    /// kernel keeps v in a local.
    v_column: Option<ColumnId>,
    states: Vec<String>,
    /// STATEs that are ion variables (`cai` of a calcium pool): NEURON keeps them in the mechanism's
    /// own column, loaded from the ion at the start of each kernel and, when the mechanism WRITEs
    /// them, stored back at the end. (column, ion place, written)
    ion_states: Vec<(ColumnId, Place, bool)>,
    usetable: Option<GlobalId>,
    watch_count: u32,
    /// RANDOM variables (NEURON 9): every one draws from the instance's stream (see `random_call`).
    randoms: Vec<String>,
    /// FUNCTION_TABLEs: name → (IR function, number of arguments).
    ftables: HashMap<String, (FunctionId, usize)>,
    /// LAG histories by result name (`lag_<x>_<tau>`), declared by `declare_lags`.
    lags: HashMap<String, LagHistory>,
    /// `LowerOptions::conductance_hints`.
    conductance_hints: bool,
    /// `LowerOptions::conductance`.
    conductance: Conductance,
    /// `LowerOptions::second_order`.
    second_order: bool,
    /// NET_RECEIVE's body, for FOR_NETCONS's check of the statements after it.
    net_receive_body: Option<&'m ast::Block>,
    /// The source text, when given ([`lower_with_sources`]): where parentheses were written.
    sources: Option<&'m SourceMap>,
}

impl<'m> Lowerer<'m> {
    fn new(default_name: &str) -> Lowerer<'m> {
        Lowerer {
            mech: Mechanism {
                name: default_name.to_string(),
                kind: MechanismKind::Density,
                columns: vec![],
                globals: vec![],
                ions: vec![],
                pointers: vec![],
                functions: vec![],
                kernels: vec![],
                net_receive_args: 0,
                electrode_current: false,
                halve_dt_for_second_order: false,
                second_order_extrapolated_by: None,
                second_order_extrapolation: false,
                randoms: vec![],
            },
            diags: vec![],
            syms: HashMap::new(),
            funcs: HashMap::new(),
            blocks: HashMap::new(),
            ghk: None,
            random_fns: vec![],
            initial: None,
            breakpoint: None,
            net_receive: None,
            befores: vec![],
            currents: vec![],
            v_column: None,
            states: vec![],
            ion_states: vec![],
            usetable: None,
            watch_count: 0,
            randoms: vec![],
            ftables: HashMap::new(),
            lags: HashMap::new(),
            conductance_hints: false,
            sources: None,
            conductance: Conductance::Difference,
            second_order: false,
            net_receive_body: None,
        }
    }

    fn error(&mut self, span: Span, code: &'static str, msg: impl Into<String>, label: &str) {
        self.diags
            .push(Diagnostic::error(code, msg).with_label(span, label));
    }

    fn refuse(&mut self, span: Span, construct: &str, why: &str) {
        self.diags.push(
            Diagnostic::error("unsupported", format!("{construct} is not supported"))
                .with_label(span, why),
        );
    }

    fn add_column(
        &mut self,
        name: &str,
        class: VarClass,
        range: bool,
        default: f64,
        unit: Option<String>,
        len: u32,
    ) -> ColumnId {
        let id = self.mech.columns.len() as ColumnId;
        for k in 0..len.max(1) {
            self.mech.columns.push(Column {
                name: element_name(name, k),
                class,
                range,
                default,
                unit: unit.clone(),
                array_len: if k == 0 { len } else { 0 },
            });
        }
        id
    }

    /// The unit of the mechanism's currents (USEION WRITE i<ion>, NONSPECIFIC_CURRENT,
    /// ELECTRODE_CURRENT), NEURON's, whatever the .mod file declares: mA/cm2 for a density
    /// mechanism, nA for a point process. Their columns carry it as their `unit`.
    fn current_unit(&self) -> Option<String> {
        match self.mech.kind {
            MechanismKind::Density => Some("mA/cm2".into()),
            MechanismKind::PointProcess => Some("nA".into()),
            MechanismKind::ArtificialCell => None,
        }
    }

    fn add_global(
        &mut self,
        name: &str,
        class: VarClass,
        value: f64,
        unit: Option<String>,
        len: u32,
    ) -> GlobalId {
        let id = self.mech.globals.len() as GlobalId;
        for k in 0..len.max(1) {
            self.mech.globals.push(Global {
                name: element_name(name, k),
                class,
                value,
                unit: unit.clone(),
                array_len: if k == 0 { len } else { 0 },
            });
        }
        id
    }

    // ---------------------------------------------------------------- collection

    fn collect(&mut self, module: &'m ast::Module) {
        let items = module.flat_items();
        let mut range = HashSet::new();
        let mut global = HashSet::new();
        let mut nonspecific = vec![];
        let mut electrode = vec![];
        let mut pointers = vec![];
        let mut useions: Vec<&ast::UseIon> = vec![];
        let mut named = false;
        for item in &items {
            if let ItemKind::Neuron(stmts) = &item.kind {
                for s in stmts {
                    match &s.kind {
                        // The first name counts, as in the checker (which refuses a second).
                        NeuronStmtKind::Mechanism { kind, name } if !named => {
                            named = true;
                            self.mech.kind = match kind {
                                ast::MechanismKind::Suffix => MechanismKind::Density,
                                ast::MechanismKind::PointProcess => MechanismKind::PointProcess,
                                ast::MechanismKind::ArtificialCell => MechanismKind::ArtificialCell,
                            };
                            if name.name != "nothing" {
                                self.mech.name = name.name.clone();
                            }
                        }
                        NeuronStmtKind::UseIon(u) => useions.push(u),
                        NeuronStmtKind::Range(ids) => {
                            range.extend(ids.iter().map(|i| i.name.clone()))
                        }
                        NeuronStmtKind::Global(ids) => {
                            global.extend(ids.iter().map(|i| i.name.clone()))
                        }
                        NeuronStmtKind::NonspecificCurrent(ids) => {
                            nonspecific.extend(ids.iter().cloned())
                        }
                        NeuronStmtKind::ElectrodeCurrent(ids) => {
                            electrode.extend(ids.iter().cloned())
                        }
                        NeuronStmtKind::Pointer(ids) => pointers.extend(ids.iter().cloned()),
                        NeuronStmtKind::BbcorePointer(ids) => {
                            for i in ids {
                                self.refuse(
                                    i.span,
                                    "BBCOREPOINTER",
                                    "an opaque C pointer needs VERBATIM code to use",
                                );
                            }
                        }
                        NeuronStmtKind::Random(ids) => {
                            self.randoms.extend(ids.iter().map(|i| i.name.clone()));
                            self.mech.randoms = self.randoms.clone();
                        }
                        NeuronStmtKind::External(ids) => {
                            for i in ids {
                                self.refuse(
                                    i.span,
                                    "EXTERNAL",
                                    "variables of other mechanisms cannot be linked by name",
                                );
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
        self.mech.electrode_current = !electrode.is_empty();

        // Special variables are always available.
        for (name, sym) in [
            ("t", Sym::Fixed(Place::Time)),
            ("dt", Sym::Fixed(Place::Dt)),
            ("celsius", Sym::Fixed(Place::Celsius)),
            ("area", Sym::Fixed(Place::Node(NodeField::Area))),
            ("diam", Sym::Fixed(Place::Node(NodeField::Diam))),
            ("v", Sym::V),
            ("PI", Sym::Const(std::f64::consts::PI)),
            ("FARADAY", Sym::Const(96485.33212331001)),
            ("R", Sym::Const(8.31446261815324)),
        ] {
            self.syms.insert(name.to_string(), sym);
        }

        // Ions.
        let mut written_currents = HashSet::new();
        for u in useions {
            let ion = u.ion.name.clone();
            let slot = self.mech.ions.len() as u32;
            let valence = match (&u.valence, ion.as_str()) {
                (Some(n), _) => n.value,
                (None, "na" | "k") => 1.0,
                (None, "ca") => 2.0,
                (None, _) => {
                    self.diags.push(
                        Diagnostic::warning(
                            "ion-valence",
                            format!("ion `{ion}` has no VALENCE; assuming 1"),
                        )
                        .with_label(u.ion.span, "add VALENCE z to this USEION"),
                    );
                    1.0
                }
            };
            let field_of = |name: &str| -> Option<IonField> {
                if name == format!("e{ion}") {
                    Some(IonField::E)
                } else if name == format!("{ion}i") {
                    Some(IonField::Ci)
                } else if name == format!("{ion}o") {
                    Some(IonField::Co)
                } else if name == format!("i{ion}") {
                    Some(IonField::I)
                } else {
                    None
                }
            };
            let mut use_ = IonUse {
                ion: ion.clone(),
                valence,
                reads: vec![],
                writes: vec![],
            };
            for (list, write) in [(&u.read, false), (&u.write, true)] {
                for id in list {
                    let Some(field) = field_of(&id.name) else {
                        self.error(
                            id.span,
                            "ion-variable",
                            format!("`{}` is not a variable of ion `{ion}`", id.name),
                            &format!("expected e{ion}, {ion}i, {ion}o or i{ion}"),
                        );
                        continue;
                    };
                    if write {
                        use_.writes.push(field);
                        if field == IonField::I {
                            written_currents.insert(id.name.clone());
                            self.currents.push((id.name.clone(), Some(slot)));
                            continue;
                        }
                    } else {
                        use_.reads.push(field);
                    }
                    if !written_currents.contains(&id.name) {
                        self.syms
                            .insert(id.name.clone(), Sym::Fixed(Place::Ion { slot, field }));
                    }
                }
            }
            self.mech.ions.push(use_);
        }
        for id in nonspecific.iter().chain(&electrode) {
            self.currents.push((id.name.clone(), None));
        }
        for (k, id) in pointers.iter().enumerate() {
            self.mech.pointers.push(PointerSlot {
                name: id.name.clone(),
            });
            self.syms
                .insert(id.name.clone(), Sym::Fixed(Place::Pointer(k as u32)));
        }

        // Declarations.
        let unit = |u: &Option<ast::Unit>| u.as_ref().map(|u| u.text.clone());
        let is_taken = |syms: &HashMap<String, Sym>, name: &str| {
            matches!(syms.get(name), Some(Sym::Fixed(_) | Sym::V)) || name == "t" || name == "dt"
        };
        let current_names: HashSet<String> = self.currents.iter().map(|(n, _)| n.clone()).collect();
        let mut units = UnitEnv::new();
        for item in &items {
            match &item.kind {
                ItemKind::Units(defs) => {
                    for d in defs {
                        match d {
                            ast::UnitDef::Alias {
                                name, definition, ..
                            } => {
                                let _ = units.define(&name.text, &definition.text);
                            }
                            ast::UnitDef::Constant {
                                name,
                                value,
                                unit,
                                span,
                            } => match units.constant(&value.text, &unit.text) {
                                Ok((v, _)) => {
                                    self.syms.insert(name.name.clone(), Sym::Const(v));
                                }
                                Err(_) => self.error(
                                    *span,
                                    "unit-constant",
                                    format!("cannot evaluate the unit constant `{}`", name.name),
                                    "unknown unit",
                                ),
                            },
                        }
                    }
                }
                ItemKind::Constant(decls) => {
                    for d in decls {
                        self.syms
                            .insert(d.name.name.clone(), Sym::Const(d.value.value));
                    }
                }
                ItemKind::Parameter(decls) | ItemKind::Assigned(decls) => {
                    let is_param = matches!(item.kind, ItemKind::Parameter(_));
                    for d in decls {
                        let name = d.name.name.as_str();
                        if is_taken(&self.syms, name) {
                            continue;
                        }
                        let len = d.array.as_ref().map(|n| n.value as u32).unwrap_or(0);
                        let mut value = d.value.as_ref().map(|n| n.value).unwrap_or(0.0);
                        if is_param {
                            value = nocmodl_parameter_default(value);
                        }
                        let class = if is_param {
                            VarClass::Parameter
                        } else {
                            VarClass::Assigned
                        };
                        let per_instance = if is_param {
                            range.contains(name) && !global.contains(name)
                        } else {
                            !global.contains(name)
                        };
                        let sym = if current_names.contains(name)
                            && !written_currents.contains(name)
                        {
                            let id =
                                self.add_column(name, class, true, value, self.current_unit(), len);
                            Sym::Column { id, len }
                        } else if written_currents.contains(name) {
                            let id = self.add_column(
                                name,
                                VarClass::IonCurrent,
                                true,
                                0.0,
                                self.current_unit(),
                                len,
                            );
                            Sym::Column { id, len }
                        } else if per_instance {
                            let id = self.add_column(
                                name,
                                class,
                                range.contains(name),
                                value,
                                unit(&d.unit),
                                len,
                            );
                            Sym::Column { id, len }
                        } else {
                            let id = self.add_global(name, class, value, unit(&d.unit), len);
                            Sym::Global { id, len }
                        };
                        self.syms.insert(name.to_string(), sym);
                    }
                }
                ItemKind::State(decls) => {
                    for d in decls {
                        let len = d.array.as_ref().map(|n| n.value as u32).unwrap_or(0);
                        let ion_place = match self.syms.get(&d.name.name) {
                            Some(Sym::Fixed(p @ Place::Ion { .. })) => Some(p.clone()),
                            _ => None,
                        };
                        let id = self.add_column(
                            &d.name.name,
                            VarClass::State,
                            true,
                            0.0,
                            unit(&d.unit),
                            len,
                        );
                        if let Some(place) = ion_place {
                            let Place::Ion { slot, field } = place else {
                                unreachable!()
                            };
                            let written = self.mech.ions[slot as usize].writes.contains(&field);
                            self.ion_states.push((id, place, written));
                        }
                        self.syms
                            .insert(d.name.name.clone(), Sym::Column { id, len });
                        self.states.push(d.name.name.clone());
                    }
                }
                ItemKind::Local(decls) => {
                    for d in decls {
                        let len = d.array.as_ref().map(|n| n.value as u32).unwrap_or(0);
                        let id = self.add_global(&d.name.name, VarClass::Internal, 0.0, None, len);
                        self.syms
                            .insert(d.name.name.clone(), Sym::Global { id, len });
                    }
                }
                _ => {}
            }
        }
        // A written current that was not declared in ASSIGNED still needs its column.
        for (name, _) in self.currents.clone() {
            if !matches!(self.syms.get(&name), Some(Sym::Column { .. })) {
                let class = if written_currents.contains(&name) {
                    VarClass::IonCurrent
                } else {
                    VarClass::Assigned
                };
                let id = self.add_column(&name, class, true, 0.0, self.current_unit(), 0);
                self.syms.insert(name, Sym::Column { id, len: 0 });
            }
        }
        // `<state>0`: a declared variable, else a global of its own (NEURON's `m0_hh`).
        for s in self.states.clone() {
            let name = format!("{s}0");
            if !self.syms.contains_key(&name) {
                let id = self.add_global(&name, VarClass::Parameter, 0.0, None, 0);
                self.syms.insert(name, Sym::Global { id, len: 0 });
            }
        }

        self.declare_lags(&items);

        // Blocks and functions.
        let mut needs_v_column = false;
        for item in &items {
            match &item.kind {
                ItemKind::Function(f) | ItemKind::Procedure(f) => {
                    let is_function = matches!(item.kind, ItemKind::Function(_));
                    if self.funcs.contains_key(&f.name.name) {
                        self.error(
                            f.name.span,
                            "duplicate",
                            format!("`{}` is defined twice", f.name.name),
                            "second definition",
                        );
                        continue;
                    }
                    let id = self.mech.functions.len() as FunctionId;
                    self.mech.functions.push(Function {
                        name: f.name.name.clone(),
                        params: 0,
                        locals: vec![],
                        result: None,
                        body: vec![],
                    });
                    self.funcs.insert(
                        f.name.name.clone(),
                        FuncInfo {
                            id,
                            is_function,
                            ast: f,
                        },
                    );
                    if !f.params.iter().any(|p| p.name.name == "v") && block_mentions(&f.body, "v")
                    {
                        needs_v_column = true;
                    }
                }
                ItemKind::Derivative(b) => {
                    self.blocks
                        .insert(b.name.name.clone(), (BlockKind::Derivative, b));
                }
                ItemKind::Kinetic(b) => {
                    self.blocks
                        .insert(b.name.name.clone(), (BlockKind::Kinetic, b));
                }
                ItemKind::Linear(b) => {
                    self.blocks
                        .insert(b.name.name.clone(), (BlockKind::Linear, b));
                }
                ItemKind::NonLinear(b) => {
                    self.blocks
                        .insert(b.name.name.clone(), (BlockKind::NonLinear, b));
                }
                ItemKind::Discrete(b) => self.refuse(
                    b.name.span,
                    "DISCRETE",
                    "DISCRETE blocks are not supported by NEURON's fixed-step integrator either",
                ),
                ItemKind::FunctionTable(f) => self.function_table(f),
                ItemKind::Verbatim(_) => self.refuse(
                    item.span,
                    "VERBATIM",
                    "raw C code cannot be compiled by sinew",
                ),
                ItemKind::Constructor(_) => self.refuse(
                    item.span,
                    "CONSTRUCTOR",
                    "constructors are C-level hooks (usually VERBATIM)",
                ),
                ItemKind::Destructor(_) => self.refuse(
                    item.span,
                    "DESTRUCTOR",
                    "destructors are C-level hooks (usually VERBATIM)",
                ),
                ItemKind::Initial(b) => self.initial = Some(b),
                ItemKind::Breakpoint { body, .. } => self.breakpoint = Some(body),
                ItemKind::NetReceive(n) => self.net_receive = Some(n),
                ItemKind::Before { when, body } => match when.name.as_str() {
                    "INITIAL" => self.befores.push((KernelKind::BeforeInitial, body)),
                    "BREAKPOINT" => self.befores.push((KernelKind::BeforeBreakpoint, body)),
                    "STEP" => self.befores.push((KernelKind::BeforeStep, body)),
                    other => self.error(
                        when.span,
                        "before-after",
                        format!("BEFORE {other} is not a hook"),
                        "expected INITIAL, BREAKPOINT or STEP",
                    ),
                },
                ItemKind::After { when, body } => match when.name.as_str() {
                    "INITIAL" => self.befores.push((KernelKind::AfterInitial, body)),
                    "SOLVE" => self.befores.push((KernelKind::AfterSolve, body)),
                    other => self.error(
                        when.span,
                        "before-after",
                        format!("AFTER {other} is not a hook"),
                        "expected INITIAL or SOLVE",
                    ),
                },
                _ => {}
            }
        }
        if needs_v_column && self.mech.kind != MechanismKind::ArtificialCell {
            if let Some(Sym::Column { id, .. }) = self.syms.get("v") {
                self.v_column = Some(*id);
            } else {
                self.v_column = Some(self.add_column(
                    "v",
                    VarClass::Internal,
                    false,
                    0.0,
                    Some("mV".into()),
                    0,
                ));
            }
        }
    }

    /// FUNCTION_TABLE name(x) or name(x1, x2): globals the model file fills and an interpolating IR
    /// function (layout in `crate::mech::ftable`).
    fn function_table(&mut self, f: &ast::FunctionTable) {
        use crate::mech::ftable::{Axis, CAP_1D, CAP_2D, table_1d, table_2d};
        let name = f.name.name.clone();
        if self.funcs.contains_key(&name) || self.ftables.contains_key(&name) {
            self.error(
                f.name.span,
                "duplicate",
                format!("`{name}` is defined twice"),
                "second definition",
            );
            return;
        }
        let axis = |l: &mut Self, suffix: &str, cap: u32| Axis {
            n: l.add_global(
                &format!("_ft_{name}_n{suffix}"),
                VarClass::Internal,
                0.0,
                None,
                0,
            ),
            x: l.add_global(
                &format!("_ft_{name}_x{suffix}"),
                VarClass::Internal,
                0.0,
                None,
                cap,
            ),
            cap,
        };
        let function = match f.params.len() {
            1 => {
                let a = axis(self, "", CAP_1D);
                let y = self.add_global(
                    &format!("_ft_{name}_y"),
                    VarClass::Internal,
                    0.0,
                    None,
                    CAP_1D,
                );
                table_1d(&name, &a, y)
            }
            2 => {
                let a1 = axis(self, "1", CAP_2D);
                let a2 = axis(self, "2", CAP_2D);
                let y = self.add_global(
                    &format!("_ft_{name}_y"),
                    VarClass::Internal,
                    0.0,
                    None,
                    CAP_2D * CAP_2D,
                );
                table_2d(&name, &a1, &a2, y)
            }
            0 => {
                // Not reached through `compile`: the checker refuses it first. Kept as a
                // defensive refusal for callers that lower an unchecked module.
                // nocmodl 9.0.2 stops with "FUNCTION_TABLE declaration must have one or more
                // arguments", so no NEURON model has one; the constant function NEURON offers is a
                // one-argument table filled with a single value.
                self.refuse(
                    f.name.span,
                    "a FUNCTION_TABLE without arguments",
                    "NEURON refuses it too (nocmodl: \"FUNCTION_TABLE declaration must have one or \
                     more arguments\"); for a constant, declare one argument and give the table \
                     `value = …` in the model file",
                );
                return;
            }
            k => {
                self.refuse(
                    f.name.span,
                    &format!("a FUNCTION_TABLE of {k} arguments"),
                    "one or two arguments are implemented",
                );
                return;
            }
        };
        let id = self.mech.functions.len() as FunctionId;
        self.mech.functions.push(function);
        self.ftables.insert(name, (id, f.params.len()));
    }

    // ---------------------------------------------------------------- kernels

    fn lower_all(&mut self) {
        let mut names: Vec<(String, FunctionId)> =
            self.funcs.iter().map(|(n, f)| (n.clone(), f.id)).collect();
        names.sort_by_key(|(_, id)| *id);
        for (name, _) in names {
            self.lower_function(&name);
        }
        self.lower_init();
        self.lower_breakpoint();
        self.lower_diffusion();
        self.lower_net_receive();
        for (kind, body) in self.befores.clone() {
            let mut ctx = self.kernel_ctx();
            let mut out = self.kernel_prologue(&mut ctx, 0.0);
            self.block(&mut ctx, body, &mut out);
            self.push_kernel(kind, ctx, out);
        }
    }

    fn push_kernel(&mut self, kind: KernelKind, ctx: Ctx, mut body: Vec<ir::Stmt>) {
        if matches!(
            kind,
            KernelKind::Init | KernelKind::State | KernelKind::Current | KernelKind::NetReceive
        ) {
            for (col, ion, written) in &self.ion_states {
                if *written {
                    body.push(ir::Stmt::Assign(
                        ion.clone(),
                        Expr::Load(Place::Column(*col)),
                    ));
                }
            }
        }
        let name = format!("{kind:?}").to_lowercase();
        self.mech.kernels.push((
            kind,
            Kernel {
                name,
                locals: ctx.locals,
                body,
            },
        ));
    }

    fn kernel_ctx(&mut self) -> Ctx {
        Ctx::new(None)
    }

    /// Loads v for the instance (plus `dv`, for the Current kernel's first evaluation).
    fn kernel_prologue(&mut self, ctx: &mut Ctx, dv: f64) -> Vec<ir::Stmt> {
        if self.mech.kind == MechanismKind::ArtificialCell {
            return vec![];
        }
        let node_v = Expr::Load(Place::Node(NodeField::V));
        let value = if dv != 0.0 {
            bin(BinaryOp::Add, node_v, c(dv))
        } else {
            node_v
        };
        let place = match self.v_column {
            Some(col) => Place::Column(col),
            None => Place::Local(ctx.local("v")),
        };
        ctx.v = Some(place.clone());
        let mut out = vec![ir::Stmt::Assign(place, value)];
        for (col, ion, _) in &self.ion_states {
            out.push(ir::Stmt::Assign(
                Place::Column(*col),
                Expr::Load(ion.clone()),
            ));
        }
        out
    }

    fn lower_init(&mut self) {
        let mut ctx = self.kernel_ctx();
        let mut out = self.kernel_prologue(&mut ctx, 0.0);
        self.reset_lags(&mut out);
        for s in self.states.clone() {
            let Some(Sym::Column { id, len }) = self.syms.get(&s).cloned() else {
                continue;
            };
            if self.ion_states.iter().any(|(col, _, _)| *col == id) {
                // An ion STATE starts from the ion's value (cai0_ca_ion), not from `cai0`.
                continue;
            }
            let start = self
                .resolve_name_place(&format!("{s}0"))
                .unwrap_or(Expr::Const(0.0));
            for k in 0..len.max(1) {
                out.push(ir::Stmt::Assign(Place::Column(id + k), start.clone()));
            }
        }
        if let Some(b) = self.initial {
            self.block(&mut ctx, b, &mut out);
        }
        self.push_kernel(KernelKind::Init, ctx, out);
    }

    fn lower_breakpoint(&mut self) {
        let Some(bp) = self.breakpoint else { return };
        let has_currents = !self.currents.is_empty();
        let (solves, others): (Vec<&ast::Stmt>, Vec<&ast::Stmt>) = bp
            .stmts
            .iter()
            .partition(|s| matches!(s.kind, StmtKind::Solve { .. }));

        // State.
        let mut ctx = self.kernel_ctx();
        let mut out = self.kernel_prologue(&mut ctx, 0.0);
        for s in &solves {
            self.stmt(&mut ctx, s, &mut out);
        }
        if !has_currents {
            for s in &others {
                self.stmt(&mut ctx, s, &mut out);
            }
        }
        if !solves.is_empty() || !has_currents {
            self.push_kernel(KernelKind::State, ctx, out);
        }
        if !has_currents {
            return;
        }

        if self.conductance_hints
            && let Some(hints) = self.hints_for_currents(bp)
        {
            self.current_from_hints(&others, &hints);
            return;
        }
        if self.conductance == Conductance::Symbolic {
            // Diagnostics of the attempt are dropped when it fails: the finite difference below
            // lowers the same statements again and reports them itself.
            let reported = self.diags.len();
            match self.current_symbolic(&others) {
                Ok(()) => return,
                Err(why) => {
                    self.diags.truncate(reported);
                    self.diags.push(
                        Diagnostic::warning(
                            "conductance",
                            format!(
                                "mechanism `{}`: the conductance cannot be differentiated \
                                 symbolically ({why}); using NEURON's finite difference",
                                self.mech.name
                            ),
                        )
                        .with_label(bp.span, "the currents of this BREAKPOINT"),
                    );
                }
            }
        }

        // Current: evaluate at v + dv, then at v.
        let mut ctx = self.kernel_ctx();
        let mut out = self.kernel_prologue(&mut ctx, DV);
        let vplace = ctx.v.clone();
        let currents = self.currents.clone();
        let current_place = |l: &Self, name: &str| match l.syms.get(name) {
            Some(Sym::Column { id, .. }) => Place::Column(*id),
            _ => unreachable!("every current has a column"),
        };
        for s in &others {
            self.stmt(&mut ctx, s, &mut out);
        }
        let total = |l: &Self| {
            currents.iter().fold(c(0.0), |acc, (n, _)| {
                bin(BinaryOp::Add, acc, load(&current_place(l, n)))
            })
        };
        let i_hi = ctx.local("_i_dv");
        out.push(ir::Stmt::Assign(Place::Local(i_hi), total(self)));
        let mut saved = vec![];
        for (n, slot) in &currents {
            if let Some(slot) = slot {
                let local = ctx.local(&format!("_d{n}"));
                out.push(ir::Stmt::Assign(
                    Place::Local(local),
                    load(&current_place(self, n)),
                ));
                saved.push((n.clone(), *slot, local));
            }
        }
        if let Some(vp) = &vplace {
            out.push(ir::Stmt::Assign(
                vp.clone(),
                Expr::Load(Place::Node(NodeField::V)),
            ));
        }
        for s in &others {
            self.stmt(&mut ctx, s, &mut out);
        }
        let i_v = ctx.local("_i");
        out.push(ir::Stmt::Assign(Place::Local(i_v), total(self)));
        let point = self.mech.kind == MechanismKind::PointProcess;
        let scale = || {
            bin(
                BinaryOp::Div,
                c(1e2),
                Expr::Load(Place::Node(NodeField::Area)),
            )
        };
        for (n, slot, local) in &saved {
            let didv = Place::Ion {
                slot: *slot,
                field: IonField::Didv,
            };
            let mut d = bin(
                BinaryOp::Div,
                bin(
                    BinaryOp::Sub,
                    load(&Place::Local(*local)),
                    load(&current_place(self, n)),
                ),
                c(DV),
            );
            if point {
                d = bin(BinaryOp::Mul, d, scale());
            }
            out.push(ir::Stmt::Assign(
                didv.clone(),
                bin(BinaryOp::Add, load(&didv), d),
            ));
        }
        let g = ctx.local("_g");
        out.push(ir::Stmt::Assign(
            Place::Local(g),
            bin(
                BinaryOp::Div,
                bin(
                    BinaryOp::Sub,
                    load(&Place::Local(i_hi)),
                    load(&Place::Local(i_v)),
                ),
                c(DV),
            ),
        ));
        if point {
            out.push(ir::Stmt::Assign(
                Place::Local(g),
                bin(BinaryOp::Mul, load(&Place::Local(g)), scale()),
            ));
            out.push(ir::Stmt::Assign(
                Place::Local(i_v),
                bin(BinaryOp::Mul, load(&Place::Local(i_v)), scale()),
            ));
        }
        for (n, slot, _) in &saved {
            let ion_i = Place::Ion {
                slot: *slot,
                field: IonField::I,
            };
            let mut i = load(&current_place(self, n));
            if point {
                i = bin(BinaryOp::Mul, i, scale());
            }
            out.push(ir::Stmt::Assign(
                ion_i.clone(),
                bin(BinaryOp::Add, load(&ion_i), i),
            ));
        }
        let rhs = Place::Node(NodeField::Rhs);
        let d = Place::Node(NodeField::D);
        let (rhs_op, d_op) = if self.mech.electrode_current {
            (BinaryOp::Add, BinaryOp::Sub)
        } else {
            (BinaryOp::Sub, BinaryOp::Add)
        };
        out.push(ir::Stmt::Assign(
            rhs.clone(),
            bin(rhs_op, load(&rhs), load(&Place::Local(i_v))),
        ));
        out.push(ir::Stmt::Assign(
            d.clone(),
            bin(d_op, load(&d), load(&Place::Local(g))),
        ));
        self.push_kernel(KernelKind::Current, ctx, out);
    }

    /// The LongitudinalDiffusion kernel (see `KernelKind::LongitudinalDiffusion`): the coefficient
    /// and COMPARTMENT volume of every element of each STATE named by a LONGITUDINAL_DIFFUSION
    /// statement of a KINETIC block, into `_ldiff_<x>` / `_ldvol_<x>` columns.
    fn lower_diffusion(&mut self) {
        let mut blocks: Vec<&'m ast::NamedBlock> = self
            .blocks
            .values()
            .filter(|(k, _)| matches!(k, BlockKind::Kinetic))
            .map(|(_, b)| *b)
            .collect();
        blocks.sort_by_key(|b| b.name.span.start);
        let mut ctx = self.kernel_ctx();
        let mut out = self.kernel_prologue(&mut ctx, 0.0);
        let mut any = false;
        for nb in blocks {
            let mut diffusions = vec![];
            let mut compartments = vec![];
            for s in &nb.body.stmts {
                match &s.kind {
                    StmtKind::LongitudinalDiffusion {
                        index,
                        flux,
                        states,
                    } => diffusions.push((index.as_ref(), flux, states)),
                    StmtKind::Compartment {
                        index,
                        volume,
                        states,
                    } => compartments.push((index.as_ref(), volume, states)),
                    _ => {}
                }
            }
            for (index, flux, states) in diffusions {
                for st in states {
                    let Some(Sym::Column { len, .. }) = self.syms.get(&st.name).cloned() else {
                        self.error(
                            st.span,
                            "undefined-name",
                            format!("`{}` is not a STATE", st.name),
                            "LONGITUDINAL_DIFFUSION needs STATEs",
                        );
                        continue;
                    };
                    if !self.states.contains(&st.name) {
                        self.error(
                            st.span,
                            "undefined-name",
                            format!("`{}` is not a STATE", st.name),
                            "LONGITUDINAL_DIFFUSION needs STATEs",
                        );
                        continue;
                    }
                    any = true;
                    let coef = self.add_column(
                        &format!("_ldiff_{}", st.name),
                        VarClass::Internal,
                        false,
                        0.0,
                        None,
                        len,
                    );
                    let vol = self.add_column(
                        &format!("_ldvol_{}", st.name),
                        VarClass::Internal,
                        false,
                        1.0,
                        None,
                        len,
                    );
                    let compartment = compartments
                        .iter()
                        .find(|(_, _, names)| names.iter().any(|n| n.name == st.name))
                        .map(|(i, v, _)| (*i, *v));
                    for k in 0..len.max(1) {
                        let f = self.indexed_value(&mut ctx, index, k, flux, &mut out);
                        out.push(ir::Stmt::Assign(Place::Column(coef + k), f));
                        if let Some((vi, ve)) = compartment {
                            let v = self.indexed_value(&mut ctx, vi, k, ve, &mut out);
                            out.push(ir::Stmt::Assign(Place::Column(vol + k), v));
                        }
                    }
                }
            }
        }
        if any {
            self.push_kernel(KernelKind::LongitudinalDiffusion, ctx, out);
        }
    }

    /// `e` with the statement's index variable (if any) bound to `k` at compile time.
    fn indexed_value(
        &mut self,
        ctx: &mut Ctx,
        index: Option<&ast::Ident>,
        k: u32,
        e: &ast::Expr,
        out: &mut Vec<ir::Stmt>,
    ) -> Expr {
        let Some(var) = index else {
            return self.expr(ctx, e);
        };
        let local = match ctx.lookup(&var.name) {
            Some(l) => l,
            None => ctx.declare(&var.name),
        };
        out.push(ir::Stmt::Assign(Place::Local(local), c(k as f64)));
        ctx.unrolled.push((var.name.clone(), k as f64));
        let value = self.expr(ctx, e);
        ctx.unrolled.pop();
        value
    }

    /// FOR_NETCONS(a1, a2, …) { body } in NET_RECEIVE: the body becomes the `ForNetcons` kernel
    /// (see `KernelKind::ForNetcons`), which the simulator runs once per NetCon targeting the instance
    /// with that NetCon's weight vector as the NET_RECEIVE arguments, right after NET_RECEIVE returns;
    /// NET_RECEIVE itself only sets the instance's `_fornetcons_pending` column. Running the body
    /// after the rest of NET_RECEIVE is only equivalent when no later statement of NET_RECEIVE
    /// assigns what the body reads or reads what the body assigns; otherwise the loop is refused.
    fn for_netcons(
        &mut self,
        ctx: &mut Ctx,
        span: Span,
        params: &[ast::Param],
        body: &ast::Block,
        out: &mut Vec<ir::Stmt>,
    ) {
        if !ctx.in_net_receive {
            self.error(
                span,
                "misplaced",
                "FOR_NETCONS outside NET_RECEIVE",
                "FOR_NETCONS belongs in NET_RECEIVE",
            );
            return;
        }
        if self.mech.kernel(KernelKind::ForNetcons).is_some() {
            self.refuse(
                span,
                "a second FOR_NETCONS in one NET_RECEIVE",
                "one FOR_NETCONS loop per mechanism is implemented",
            );
            return;
        }
        if params.len() > self.mech.net_receive_args as usize {
            self.error(
                span,
                "arity",
                format!(
                    "FOR_NETCONS names {} arguments, NET_RECEIVE has {}",
                    params.len(),
                    self.mech.net_receive_args
                ),
                "too many",
            );
            return;
        }
        let names: Vec<String> = params.iter().map(|p| p.name.name.clone()).collect();
        let mut later = vec![];
        if let Some(nr) = self.net_receive_body {
            collect_assigns(nr, &mut later);
        }
        let mut inside = vec![];
        collect_assigns(body, &mut inside);
        let mut body_locals = vec![];
        visit_derivatives(body, &mut |_, _| {}, &mut |d| {
            body_locals.push(d.to_string())
        });
        for (_, name) in later.iter().filter(|(at, _)| *at > span.end) {
            if !names.contains(name) && block_mentions(body, name) {
                self.refuse(span, "FOR_NETCONS whose body reads a variable assigned after the loop", &format!("`{name}` is assigned later in NET_RECEIVE; sinew runs the loop after NET_RECEIVE"));
                return;
            }
        }
        let rest_mentions = |name: &str| -> bool {
            let Some(nr) = self.net_receive_body else {
                return false;
            };
            nr.stmts
                .iter()
                .any(|st| st.span.start > span.end && stmt_mentions(st, name))
                || nr.stmts.iter().any(|st| {
                    st.span.start <= span.start
                        && st.span.end >= span.end
                        && stmt_mentions_after(st, name, span.end)
                })
        };
        for (_, name) in &inside {
            if !names.contains(name) && !body_locals.contains(name) && rest_mentions(name) {
                self.refuse(span, "FOR_NETCONS whose body assigns a variable used after the loop", &format!("`{name}` is used later in NET_RECEIVE; sinew runs the loop after NET_RECEIVE"));
                return;
            }
        }
        let pending = self.add_column(
            "_fornetcons_pending",
            VarClass::Internal,
            false,
            0.0,
            None,
            0,
        );
        out.push(ir::Stmt::Assign(Place::Column(pending), c(1.0)));
        let mut kctx = self.kernel_ctx();
        kctx.net_args = names;
        kctx.in_net_receive = true;
        let mut kout = self.kernel_prologue(&mut kctx, 0.0);
        let mut then = vec![];
        self.block(&mut kctx, body, &mut then);
        kout.push(ir::Stmt::If {
            cond: load(&Place::Column(pending)),
            then,
            otherwise: vec![],
        });
        self.push_kernel(KernelKind::ForNetcons, kctx, kout);
    }

    /// For each current (in `self.currents` order) the place of its CONDUCTANCE hint, when every
    /// current has one; otherwise None (with a warning if there were hints at all).
    fn hints_for_currents(&mut self, bp: &ast::Block) -> Option<Vec<Place>> {
        let mut hints: Vec<(&ast::Ident, Option<String>)> = vec![];
        for s in &bp.stmts {
            if let StmtKind::Conductance { name, ion } = &s.kind {
                hints.push((name, ion.as_ref().map(|i| i.name.clone())));
            }
        }
        if hints.is_empty() {
            return None;
        }
        let mut out = vec![];
        for (_, slot) in self.currents.clone() {
            let ion = slot.map(|k| self.mech.ions[k as usize].ion.clone());
            let hint = hints.iter().find(|(_, i)| *i == ion);
            let place = hint.and_then(|(name, _)| match self.syms.get(&name.name) {
                Some(Sym::Column { id, len: 0 }) => Some(Place::Column(*id)),
                Some(Sym::Global { id, len: 0 }) => Some(Place::Global(*id)),
                _ => None,
            });
            match place {
                Some(p) => out.push(p),
                None => {
                    self.diags.push(
                        Diagnostic::warning(
                            "conductance",
                            "CONDUCTANCE hints do not cover every current; using the finite difference",
                        )
                        .with_label(hints[0].0.span, "hint ignored"),
                    );
                    return None;
                }
            }
        }
        Some(out)
    }

    /// The Current kernel with conductances from CONDUCTANCE hints: BREAKPOINT once at v, then
    /// g = Σ hints, each written ion's di/dv += its hint.
    fn current_from_hints(&mut self, others: &[&ast::Stmt], hints: &[Place]) {
        let mut ctx = self.kernel_ctx();
        let mut out = self.kernel_prologue(&mut ctx, 0.0);
        for s in others {
            self.stmt(&mut ctx, s, &mut out);
        }
        self.add_currents(&mut |k, _| load(&hints[k]), &mut out);
        self.push_kernel(KernelKind::Current, ctx, out);
    }

    /// The Current kernel with di/dv by symbolic differentiation (`Conductance::Symbolic`): one
    /// evaluation of BREAKPOINT at v, each v-dependent assignment followed by its derivative
    /// (`VDerivative`), g = Σ dI/dv and each written ion's di/dv += its current's derivative. Fails
    /// (nothing is added) with the reason when a current cannot be differentiated that way.
    fn current_symbolic(&mut self, others: &[&ast::Stmt]) -> Result<(), String> {
        let mut ctx = self.kernel_ctx();
        let mut out = self.kernel_prologue(&mut ctx, 0.0);
        let Some(v) = ctx.v.clone() else {
            return Err("the mechanism has no membrane potential".into());
        };
        let mut primal = vec![];
        for s in others {
            self.stmt(&mut ctx, s, &mut primal);
        }
        let mut dv = VDerivative {
            v,
            d: vec![],
            inits: vec![],
            calls_may_read_v: self.v_column.is_some(),
        };
        let body = dv.stmts(&mut ctx, primal)?;
        out.append(&mut dv.inits);
        out.extend(body);
        self.add_currents(&mut |_, place| dv.of(place), &mut out);
        self.push_kernel(KernelKind::Current, ctx, out);
        Ok(())
    }

    /// The end of a Current kernel: the mechanism's currents (in `self.currents` order) added to
    /// the node's rhs and their conductances to its d, and each written ion's i and di/dv, given
    /// `conductance(k, place)`, the dI/dv of the k-th current whose value is in `place`. A point
    /// process's currents (nA) are scaled by 1e2/area to the node's mA/cm2; an ELECTRODE_CURRENT
    /// (positive depolarises) adds to rhs and subtracts from d.
    fn add_currents(
        &self,
        conductance: &mut dyn FnMut(usize, &Place) -> Expr,
        out: &mut Vec<ir::Stmt>,
    ) {
        let point = self.mech.kind == MechanismKind::PointProcess;
        let scaled = |e: Expr| {
            if point {
                mul(e, div(c(1e2), load(&Place::Node(NodeField::Area))))
            } else {
                e
            }
        };
        let mut total_i = c(0.0);
        let mut total_g = c(0.0);
        for (k, (name, slot)) in self.currents.iter().enumerate() {
            let place = match self.syms.get(name) {
                Some(Sym::Column { id, .. }) => Place::Column(*id),
                _ => unreachable!("every current has a column"),
            };
            let i = load(&place);
            let g = conductance(k, &place);
            total_i = add(total_i, i.clone());
            total_g = add(total_g, g.clone());
            if let Some(slot) = slot {
                for (field, value) in [(IonField::I, i), (IonField::Didv, g)] {
                    let p = Place::Ion { slot: *slot, field };
                    out.push(ir::Stmt::Assign(p.clone(), add(load(&p), scaled(value))));
                }
            }
        }
        let (rhs, d) = (Place::Node(NodeField::Rhs), Place::Node(NodeField::D));
        let (rhs_op, d_op) = if self.mech.electrode_current {
            (BinaryOp::Add, BinaryOp::Sub)
        } else {
            (BinaryOp::Sub, BinaryOp::Add)
        };
        out.push(ir::Stmt::Assign(
            rhs.clone(),
            bin(rhs_op, load(&rhs), scaled(total_i)),
        ));
        out.push(ir::Stmt::Assign(
            d.clone(),
            bin(d_op, load(&d), scaled(total_g)),
        ));
    }

    fn lower_net_receive(&mut self) {
        let Some(nr) = self.net_receive else { return };
        self.mech.net_receive_args = nr.params.len() as u32;
        let mut ctx = self.kernel_ctx();
        ctx.net_args = nr.params.iter().map(|p| p.name.name.clone()).collect();
        ctx.in_net_receive = true;
        let mut out = self.kernel_prologue(&mut ctx, 0.0);
        self.net_receive_body = Some(&nr.body);
        for s in &nr.body.stmts {
            if let StmtKind::Initial(b) = &s.kind {
                let mut ictx = self.kernel_ctx();
                ictx.net_args = ctx.net_args.clone();
                ictx.in_net_receive = true;
                let mut iout = vec![];
                self.block(&mut ictx, b, &mut iout);
                ctx.net_init = Some(vec![]);
                self.push_kernel(KernelKind::NetReceiveInit, ictx, iout);
                continue;
            }
            self.stmt(&mut ctx, s, &mut out);
        }
        // NEURON's NET_RECEIVE ends with `NODEV(node) = v`: an assignment to v (an integrate-and-
        // fire reset `v = c`) moves the membrane potential of the node the point process sits on.
        if block_mentions(&nr.body, "v")
            && let Some(v) = ctx.v.clone()
        {
            out.push(ir::Stmt::Assign(Place::Node(NodeField::V), load(&v)));
        }
        self.push_kernel(KernelKind::NetReceive, ctx, out);
    }

    // ---------------------------------------------------------------- functions

    fn lower_function(&mut self, name: &str) {
        let info = &self.funcs[name];
        let (id, is_function, f) = (info.id, info.is_function, info.ast);
        let mut ctx = Ctx::new(Some(match self.v_column {
            Some(col) => Place::Column(col),
            None => Place::Node(NodeField::V),
        }));
        for p in &f.params {
            ctx.declare(&p.name.name);
        }
        if is_function {
            let r = ctx.local(name);
            ctx.result = Some((name.to_string(), r));
        }
        let table = f.body.stmts.iter().find_map(|s| match &s.kind {
            StmtKind::Table {
                vars,
                depend,
                from,
                to,
                with,
            } => Some((s.span, vars, depend, from, to, with)),
            _ => None,
        });
        let mut body = vec![];
        for s in &f.body.stmts {
            if !matches!(s.kind, StmtKind::Table { .. }) {
                self.stmt(&mut ctx, s, &mut body);
            }
        }
        let lowered = Function {
            name: name.to_string(),
            params: f.params.len() as u32,
            locals: ctx.locals.clone(),
            result: ctx.result.as_ref().map(|r| r.1),
            body,
        };
        let Some((span, vars, depend, from, to, with)) = table else {
            self.mech.functions[id as usize] = lowered;
            return;
        };
        if f.params.len() != 1 {
            self.error(
                span,
                "table",
                format!("TABLE in `{name}` needs exactly one argument"),
                "the table is indexed by the one argument",
            );
            return;
        }
        // The original body moves to `_f_<name>`; `name` becomes the table.
        let inner = self.mech.functions.len() as FunctionId;
        self.mech.functions.push(Function {
            name: format!("_f_{name}"),
            ..lowered
        });
        let mut tctx = Ctx::new(None);
        let lo = self.expr(&mut tctx, from);
        let hi = self.expr(&mut tctx, to);
        let n = match &with.kind {
            ExprKind::Number { value, .. } if value.value >= 1.0 => value.value as u32,
            _ => {
                self.error(
                    with.span,
                    "table",
                    "TABLE … WITH needs a positive integer",
                    "number of intervals",
                );
                return;
            }
        };
        let usetable = match self.usetable {
            Some(g) => g,
            None => {
                let g = self.add_global(
                    &format!("usetable_{}", self.mech.name),
                    VarClass::Parameter,
                    1.0,
                    None,
                    0,
                );
                self.usetable = Some(g);
                g
            }
        };
        let mut outputs = vec![];
        let mut tables = vec![];
        if is_function {
            tables.push(self.add_global(
                &format!("_t_{name}"),
                VarClass::Internal,
                0.0,
                None,
                n + 1,
            ));
        } else {
            for v in vars {
                match self.resolve_name_place(&v.name) {
                    Some(Expr::Load(p)) => {
                        outputs.push(p);
                        tables.push(self.add_global(
                            &format!("_t_{}", v.name),
                            VarClass::Internal,
                            0.0,
                            None,
                            n + 1,
                        ));
                    }
                    _ => self.error(
                        v.span,
                        "table",
                        format!(
                            "TABLE variable `{}` is not a variable of this mechanism",
                            v.name
                        ),
                        "not found",
                    ),
                }
            }
        }
        let mut deps = vec![];
        for d in depend {
            match self.resolve_name_place(&d.name) {
                Some(Expr::Load(p)) => {
                    let saved = self.add_global(
                        &format!("_sav_{}_{name}", d.name),
                        VarClass::Internal,
                        0.0,
                        None,
                        0,
                    );
                    deps.push((p, saved));
                }
                _ => self.error(
                    d.span,
                    "table",
                    format!(
                        "DEPEND variable `{}` is not a variable of this mechanism",
                        d.name
                    ),
                    "not found",
                ),
            }
        }
        let spec = TableSpec {
            name: name.to_string(),
            is_function,
            outputs,
            tables,
            n,
            lo,
            hi,
            depend: deps,
            tmin: self.add_global(&format!("_tmin_{name}"), VarClass::Internal, 0.0, None, 0),
            mfac: self.add_global(&format!("_mfac_{name}"), VarClass::Internal, 0.0, None, 0),
            maktable: self.add_global(
                &format!("_maktable_{name}"),
                VarClass::Internal,
                1.0,
                None,
                0,
            ),
            usetable,
            inner,
            param_name: f.params[0].name.name.clone(),
        };
        self.mech.functions[id as usize] = table_function(&spec);
    }

    // ---------------------------------------------------------------- statements

    fn block(&mut self, ctx: &mut Ctx, b: &ast::Block, out: &mut Vec<ir::Stmt>) {
        ctx.scopes.push(vec![]);
        for s in &b.stmts {
            self.stmt(ctx, s, out);
        }
        ctx.scopes.pop();
    }

    fn stmt(&mut self, ctx: &mut Ctx, s: &ast::Stmt, out: &mut Vec<ir::Stmt>) {
        match &s.kind {
            StmtKind::Local(decls) => {
                for d in decls {
                    if let Some(n) = &d.array {
                        let len = n.value as u32;
                        if len == 0 {
                            self.error(
                                d.name.span,
                                "array",
                                format!("LOCAL array `{}` has size 0", d.name.name),
                                "needs a positive size",
                            );
                            continue;
                        }
                        let k = self.mech.globals.len();
                        let g = self.add_global(
                            &format!("_local{k}_{}", d.name.name),
                            VarClass::Internal,
                            0.0,
                            None,
                            len,
                        );
                        ctx.local_arrays.push((d.name.name.clone(), g, len));
                        continue;
                    }
                    ctx.declare(&d.name.name);
                }
            }
            StmtKind::Assign { target, value } => {
                let value = self.expr(ctx, value);
                if let Some(place) = self.target(ctx, target) {
                    out.push(ir::Stmt::Assign(place, value));
                }
            }
            StmtKind::Derivative {
                state,
                order,
                value,
            } => self.derivative(ctx, s.span, state, *order, value, out),
            StmtKind::Expr(e) => {
                if let ExprKind::Call { name, .. } = &e.kind
                    && name.name == "printf"
                {
                    return;
                }
                // state_discontinuity(x, value): with NEURON's fixed step it is `x = value`.
                if let ExprKind::Call { name, args } = &e.kind
                    && name.name == "state_discontinuity"
                    && args.len() == 2
                {
                    let target = match &args[0].kind {
                        ExprKind::Name(id) => Some(ast::Target {
                            name: id.clone(),
                            index: None,
                        }),
                        ExprKind::Index { name, index } => Some(ast::Target {
                            name: name.clone(),
                            index: Some((**index).clone()),
                        }),
                        _ => None,
                    };
                    let Some(target) = target else {
                        self.error(
                            args[0].span,
                            "state-discontinuity",
                            "the first argument of state_discontinuity must be a variable",
                            "expected a STATE or variable",
                        );
                        return;
                    };
                    let value = self.expr(ctx, &args[1]);
                    if let Some(place) = self.target(ctx, &target) {
                        out.push(ir::Stmt::Assign(place, value));
                    }
                    return;
                }
                let e = self.expr(ctx, e);
                out.push(ir::Stmt::Eval(e));
            }
            StmtKind::Solve {
                block,
                kind,
                if_error,
            } => {
                let Some(handler) = if_error else {
                    self.solve(ctx, block, kind.as_ref(), s.span, out);
                    return;
                };
                // IFERROR: a Newton failure sets a flag instead of stopping the simulation, and the
                // handler runs when it is set. (A singular matrix is still reported by SolveDense.)
                let mut solved = vec![];
                self.solve(ctx, block, kind.as_ref(), s.span, &mut solved);
                let flag = ctx.local("_solve_error");
                for st in &mut solved {
                    catch_no_convergence(st, flag);
                }
                out.push(ir::Stmt::Assign(Place::Local(flag), c(0.0)));
                out.extend(solved);
                let mut then = vec![];
                self.block(ctx, handler, &mut then);
                out.push(ir::Stmt::If {
                    cond: load(&Place::Local(flag)),
                    then,
                    otherwise: vec![],
                });
            }
            StmtKind::If {
                cond,
                then,
                otherwise,
            } => {
                let cond = self.expr(ctx, cond);
                let mut t = vec![];
                self.block(ctx, then, &mut t);
                let mut o = vec![];
                if let Some(b) = otherwise {
                    self.block(ctx, b, &mut o);
                }
                out.push(ir::Stmt::If {
                    cond,
                    then: t,
                    otherwise: o,
                });
            }
            StmtKind::While { cond, body } => {
                let counter = ctx.local("_loop");
                let cond = self.expr(ctx, cond);
                let mut b = vec![];
                self.block(ctx, body, &mut b);
                b.push(ir::Stmt::Assign(
                    Place::Local(counter),
                    bin(BinaryOp::Add, load(&Place::Local(counter)), c(1.0)),
                ));
                out.push(ir::Stmt::Assign(Place::Local(counter), c(0.0)));
                out.push(ir::Stmt::While {
                    cond: bin(
                        BinaryOp::And,
                        bin(BinaryOp::Lt, load(&Place::Local(counter)), c(LOOP_LIMIT)),
                        cond,
                    ),
                    body: b,
                });
                out.push(loop_limit_check(counter));
            }
            StmtKind::From {
                var,
                lo,
                hi,
                by,
                body,
            } => {
                // nocmodl declares an undeclared loop variable itself (an integer local).
                let i = match ctx.lookup(&var.name) {
                    Some(i) => i,
                    None => ctx.declare(&var.name),
                };
                if !matches!(ctx.deriv, DerivSink::None)
                    && self.unroll(ctx, var, i, lo, hi, by.as_ref(), body, out)
                {
                    return;
                }
                let lo = self.expr(ctx, lo);
                let hi_e = self.expr(ctx, hi);
                let step = match by {
                    Some(b) => self.expr(ctx, b),
                    None => c(1.0),
                };
                let hi = ctx.local("_hi");
                let stepl = ctx.local("_step");
                out.push(ir::Stmt::Assign(Place::Local(i), lo));
                out.push(ir::Stmt::Assign(Place::Local(hi), hi_e));
                out.push(ir::Stmt::Assign(Place::Local(stepl), step));
                let mut b = vec![];
                self.block(ctx, body, &mut b);
                b.push(ir::Stmt::Assign(
                    Place::Local(i),
                    bin(
                        BinaryOp::Add,
                        load(&Place::Local(i)),
                        load(&Place::Local(stepl)),
                    ),
                ));
                // FROM i = a TO b BY s runs while i <= b (s > 0) or i >= b (s < 0).
                let up = bin(
                    BinaryOp::And,
                    bin(BinaryOp::Gt, load(&Place::Local(stepl)), c(0.0)),
                    bin(
                        BinaryOp::Le,
                        load(&Place::Local(i)),
                        load(&Place::Local(hi)),
                    ),
                );
                let down = bin(
                    BinaryOp::And,
                    bin(BinaryOp::Lt, load(&Place::Local(stepl)), c(0.0)),
                    bin(
                        BinaryOp::Ge,
                        load(&Place::Local(i)),
                        load(&Place::Local(hi)),
                    ),
                );
                out.push(ir::Stmt::While {
                    cond: bin(BinaryOp::Or, up, down),
                    body: b,
                });
            }
            StmtKind::Block(b) => self.block(ctx, b, out),
            StmtKind::Reaction {
                lhs,
                op,
                rhs,
                rates,
            } => self.reaction(ctx, s.span, lhs, op, rhs, rates, out),
            StmtKind::Conserve { lhs, rhs } => self.conserve(ctx, s.span, lhs, rhs, out),
            StmtKind::Compartment {
                index,
                volume,
                states,
            } => self.compartment(ctx, s.span, index.as_ref(), volume, states, out),
            StmtKind::Equation { lhs, rhs } => {
                let g = sub(self.expr(ctx, lhs), self.expr(ctx, rhs));
                let DerivSink::Equations { unknowns, .. } = &ctx.deriv else {
                    self.error(
                        s.span,
                        "misplaced",
                        "`~ lhs = rhs` outside a LINEAR or NONLINEAR block",
                        "algebraic equations belong in LINEAR/NONLINEAR blocks",
                    );
                    return;
                };
                let unknowns = unknowns.clone();
                let gl = ctx.local("_eq");
                out.push(ir::Stmt::Assign(Place::Local(gl), g.clone()));
                let mut row = vec![];
                for x in &unknowns {
                    match solve::diff(&g, x) {
                        Ok(d) if solve::is_zero(&d) => row.push(None),
                        Ok(d) => {
                            let jl = ctx.local("_jac");
                            out.push(ir::Stmt::Assign(Place::Local(jl), d));
                            row.push(Some(jl));
                        }
                        Err(why) => {
                            self.error(
                                s.span,
                                "jacobian",
                                format!("cannot differentiate this equation: {why}"),
                                "here",
                            );
                            row.push(None);
                        }
                    }
                }
                if let DerivSink::Equations { rows, .. } = &mut ctx.deriv {
                    rows.push((gl, row));
                }
            }
            StmtKind::Table { .. } => self.error(
                s.span,
                "table",
                "TABLE outside a FUNCTION or PROCEDURE",
                "move it into the FUNCTION/PROCEDURE it tabulates",
            ),
            StmtKind::Watch(watches) => self.watch(ctx, s.span, watches, out),
            StmtKind::ForNetcons { params, body } => {
                self.for_netcons(ctx, s.span, params, body, out)
            }
            StmtKind::Initial(_) => self.error(
                s.span,
                "misplaced",
                "INITIAL inside a block other than NET_RECEIVE",
                "only NET_RECEIVE may contain INITIAL",
            ),
            StmtKind::Protect(inner) => self.stmt(ctx, inner, out),
            StmtKind::MutexLock | StmtKind::MutexUnlock | StmtKind::Comment(_) => {}
            StmtKind::Conductance { .. } => {}
            StmtKind::Lag { var, by } => self.lag(ctx, s.span, var, by, out),
            // The coefficients go to the LongitudinalDiffusion kernel (`lower_diffusion`); the
            // within-segment solve does not see them.
            StmtKind::LongitudinalDiffusion { .. } => {
                if !matches!(ctx.deriv, DerivSink::Kinetic(_)) {
                    self.error(
                        s.span,
                        "misplaced",
                        "LONGITUDINAL_DIFFUSION outside a KINETIC block",
                        "it belongs in the KINETIC block of the diffusing STATEs",
                    );
                }
            }
            StmtKind::Verbatim(_) => {
                self.refuse(s.span, "VERBATIM", "raw C code cannot be compiled by sinew")
            }
        }
    }

    /// Unrolls `FROM var = lo TO hi BY step` inside a solved block when the bounds are known at
    /// compile time, so that each `ca[i]` of the body names one STATE element (its own equation and
    /// Jacobian entries). The loop variable is still assigned for the body's other uses. Returns false
    /// (nothing emitted) when the loop must stay a runtime loop.
    #[allow(clippy::too_many_arguments)]
    fn unroll(
        &mut self,
        ctx: &mut Ctx,
        var: &ast::Ident,
        local: LocalId,
        lo: &ast::Expr,
        hi: &ast::Expr,
        by: Option<&ast::Expr>,
        body: &ast::Block,
        out: &mut Vec<ir::Stmt>,
    ) -> bool {
        const MAX_UNROLL: f64 = 10_000.0;
        let bounds = (
            self.const_eval(&ctx.unrolled, lo),
            self.const_eval(&ctx.unrolled, hi),
            match by {
                Some(b) => self.const_eval(&ctx.unrolled, b),
                None => Some(1.0),
            },
        );
        let (Some(lo), Some(hi), Some(step)) = bounds else {
            return false;
        };
        if step == 0.0 || !lo.is_finite() || !hi.is_finite() {
            return false;
        }
        let count = ((hi - lo) / step).floor() + 1.0;
        if count > MAX_UNROLL {
            return false;
        }
        for k in 0..count.max(0.0) as u32 {
            let value = lo + k as f64 * step;
            out.push(ir::Stmt::Assign(Place::Local(local), c(value)));
            ctx.unrolled.push((var.name.clone(), value));
            self.block(ctx, body, out);
            ctx.unrolled.pop();
        }
        true
    }

    /// `COMPARTMENT [i,] volume { states }`: the volume multiplies the d/dt side of each listed
    /// STATE's equation. With an index, the volume is evaluated per array element (`i` = 0..len).
    /// Names that are not unknowns of this block (fixed concentrations like `cao`, STATEs without
    /// reactions here) are ignored, as nocmodl does.
    fn compartment(
        &mut self,
        ctx: &mut Ctx,
        span: Span,
        index: Option<&ast::Ident>,
        volume: &ast::Expr,
        states: &[ast::Ident],
        out: &mut Vec<ir::Stmt>,
    ) {
        let DerivSink::Kinetic(k) = &ctx.deriv else {
            self.error(
                span,
                "misplaced",
                "COMPARTMENT outside a KINETIC block",
                "only KINETIC blocks have compartments",
            );
            return;
        };
        let block_states = k.states.clone();
        let index_local = index.map(|i| match ctx.lookup(&i.name) {
            Some(l) => l,
            None => ctx.declare(&i.name),
        });
        let mut assigned: Vec<(usize, LocalId)> = vec![];
        let mut scalar_volume: Option<LocalId> = None;
        for st in states {
            let (base, len) = match self.syms.get(&st.name) {
                Some(Sym::Column { id, len }) => (*id, *len),
                Some(_) => continue,
                None => {
                    self.error(
                        st.span,
                        "undefined-name",
                        format!("`{}` is not declared", st.name),
                        "expected a STATE",
                    );
                    continue;
                }
            };
            match (index, index_local) {
                (Some(var), Some(il)) if len > 0 => {
                    for e in 0..len {
                        let Some(row) = block_states
                            .iter()
                            .position(|p| *p == Place::Column(base + e))
                        else {
                            continue;
                        };
                        out.push(ir::Stmt::Assign(Place::Local(il), c(e as f64)));
                        ctx.unrolled.push((var.name.clone(), e as f64));
                        let vol = self.expr(ctx, volume);
                        ctx.unrolled.pop();
                        let local = ctx.local("_vol");
                        out.push(ir::Stmt::Assign(Place::Local(local), vol));
                        assigned.push((row, local));
                    }
                }
                _ => {
                    let Some(row) = block_states.iter().position(|p| *p == Place::Column(base))
                    else {
                        continue;
                    };
                    let local = match scalar_volume {
                        Some(l) => l,
                        None => {
                            let vol = self.expr(ctx, volume);
                            let l = ctx.local("_vol");
                            out.push(ir::Stmt::Assign(Place::Local(l), vol));
                            scalar_volume = Some(l);
                            l
                        }
                    };
                    assigned.push((row, local));
                }
            }
        }
        if let DerivSink::Kinetic(k) = &mut ctx.deriv {
            for (row, local) in assigned {
                k.volume[row] = Some(local);
            }
        }
    }

    fn state_place(&self, name: &str) -> Option<Place> {
        match self.syms.get(name) {
            Some(Sym::Column { id, len: 0 }) if self.states.iter().any(|s| s == name) => {
                Some(Place::Column(*id))
            }
            _ => None,
        }
    }

    /// The value of an index or loop bound known at compile time: numbers, constants and the
    /// variables of unrolled FROM loops, combined with + - * / and unary minus.
    fn const_eval(&self, unrolled: &[(String, f64)], e: &ast::Expr) -> Option<f64> {
        match &e.kind {
            ExprKind::Number { value, .. } => Some(value.value),
            ExprKind::Name(id) => {
                if let Some((_, v)) = unrolled.iter().rev().find(|(n, _)| *n == id.name) {
                    return Some(*v);
                }
                match self.syms.get(&id.name) {
                    Some(Sym::Const(v)) => Some(*v),
                    _ => None,
                }
            }
            ExprKind::Unary {
                op: ast::UnaryOp::Neg,
                operand,
            } => self.const_eval(unrolled, operand).map(|x| -x),
            ExprKind::Binary { op, lhs, rhs } => {
                let (a, b) = (
                    self.const_eval(unrolled, lhs)?,
                    self.const_eval(unrolled, rhs)?,
                );
                use ast::BinaryOp as A;
                match op {
                    A::Add => Some(a + b),
                    A::Sub => Some(a - b),
                    A::Mul => Some(a * b),
                    A::Div => Some(a / b),
                    _ => None,
                }
            }
            _ => None,
        }
    }

    /// Every STATE element a reaction term or `x'` may name, for collecting a block's unknowns before
    /// it is lowered: one element for a scalar or a constant index, the whole array for an index that
    /// depends on a loop variable. Names that are not STATEs give nothing (a reaction may use an
    /// ASSIGNED or PARAMETER as a fixed concentration, as nocmodl allows).
    fn state_elements(&self, name: &ast::Ident, index: Option<&ast::Expr>) -> Vec<Place> {
        if !self.states.contains(&name.name) {
            return vec![];
        }
        let Some(Sym::Column { id, len }) = self.syms.get(&name.name).cloned() else {
            return vec![];
        };
        match index {
            None if len == 0 => vec![Place::Column(id)],
            None => vec![],
            Some(e) => match self.const_eval(&[], e) {
                Some(k) if k >= 0.0 && (k as u32) < len => vec![Place::Column(id + k as u32)],
                Some(_) => vec![],
                None => (0..len).map(|k| Place::Column(id + k)).collect(),
            },
        }
    }

    /// The state a `ReactTerm`/`x'` names: a scalar STATE, or an element whose index is known at
    /// compile time (a constant, or the variable of an unrolled FROM loop).
    fn state_of(
        &mut self,
        unrolled: &[(String, f64)],
        name: &ast::Ident,
        index: Option<&ast::Expr>,
    ) -> Option<Place> {
        if !self.states.contains(&name.name) {
            self.error(
                name.span,
                "undefined-name",
                format!("`{}` is not a STATE", name.name),
                "expected a STATE variable",
            );
            return None;
        }
        let Some(Sym::Column { id, len }) = self.syms.get(&name.name).cloned() else {
            return None;
        };
        match index {
            None if len == 0 => Some(Place::Column(id)),
            Some(e) => match self.const_eval(unrolled, e) {
                Some(k) if k >= 0.0 && (k as u32) < len => Some(Place::Column(id + k as u32)),
                Some(k) => {
                    self.error(
                        e.span,
                        "index-out-of-range",
                        format!("index {k} of `{}` is outside 0..{len}", name.name),
                        "out of range",
                    );
                    None
                }
                None => {
                    self.refuse(
                        e.span,
                        "an array STATE index not known at compile time in a solved block",
                        "use a constant or the variable of a FROM loop with constant bounds",
                    );
                    None
                }
            },
            None => {
                self.error(
                    name.span,
                    "array",
                    format!("`{}` is an array; give an index", name.name),
                    "needs [i]",
                );
                None
            }
        }
    }

    fn derivative(
        &mut self,
        ctx: &mut Ctx,
        span: Span,
        state: &ast::Target,
        order: u8,
        value: &ast::Expr,
        out: &mut Vec<ir::Stmt>,
    ) {
        if order != 1 {
            self.refuse(
                span,
                "a second-order derivative",
                "write it as two first-order equations",
            );
            return;
        }
        let f = self.expr(ctx, value);
        match &mut ctx.deriv {
            DerivSink::None => self.error(
                span,
                "misplaced",
                "a derivative equation outside a DERIVATIVE block",
                "only DERIVATIVE blocks integrate equations",
            ),
            DerivSink::Cnexp => {
                let unrolled = std::mem::take(&mut ctx.unrolled);
                let x = self.state_of(&unrolled, &state.name, state.index.as_ref());
                ctx.unrolled = unrolled;
                let Some(x) = x else {
                    return;
                };
                let dt = ctx.dt.clone();
                match cnexp::update(&f, &x, dt) {
                    Some(u) => out.push(ir::Stmt::Assign(x, u)),
                    None => self.error(
                        span,
                        "cnexp",
                        "cnexp needs an equation linear in its own state",
                        "not of the form x' = A + B·x",
                    ),
                }
            }
            DerivSink::Capture { .. } => {
                let unrolled = std::mem::take(&mut ctx.unrolled);
                let x = self.state_of(&unrolled, &state.name, state.index.as_ref());
                ctx.unrolled = unrolled;
                let Some(x) = x else {
                    return;
                };
                let DerivSink::Capture { states, inline, .. } = &ctx.deriv else {
                    unreachable!()
                };
                let Some(i) = states.iter().position(|p| *p == x) else {
                    return;
                };
                let f = if *inline {
                    solve::inline::inline_calls(&f, &self.mech.functions, states)
                } else {
                    f
                };
                let local = ctx.locals.len() as LocalId;
                ctx.locals.push(format!("_f{i}"));
                out.push(ir::Stmt::Assign(Place::Local(local), f));
                if let DerivSink::Capture { f: fl2, .. } = &mut ctx.deriv {
                    fl2[i] = Some(local);
                }
            }
            DerivSink::Kinetic(_) | DerivSink::Equations { .. } => self.error(
                span,
                "misplaced",
                "a derivative equation in a KINETIC/LINEAR/NONLINEAR block",
                "use reactions (~) here",
            ),
        }
    }

    // ---------------------------------------------------------------- SOLVE

    fn solve(
        &mut self,
        ctx: &mut Ctx,
        block: &ast::Ident,
        kind: Option<&ast::SolveKind>,
        span: Span,
        out: &mut Vec<ir::Stmt>,
    ) {
        let (method, steady) = match kind {
            Some(ast::SolveKind::Method(m)) => (Some(m.name.as_str()), false),
            Some(ast::SolveKind::SteadyState(m)) => (Some(m.name.as_str()), true),
            None => (None, false),
        };
        if let Some(f) = self.funcs.get(&block.name) {
            // SOLVE of a PROCEDURE: just call it.
            let id = f.id;
            out.push(ir::Stmt::Eval(Expr::Call(id, vec![])));
            return;
        }
        let Some((bk, nb)) = self.blocks.get(&block.name).cloned() else {
            self.error(
                block.name_span(),
                "undefined-name",
                format!(
                    "no DERIVATIVE, KINETIC, LINEAR or NONLINEAR block named `{}`",
                    block.name
                ),
                "SOLVE needs a block",
            );
            return;
        };
        let saved_dt = ctx.dt.clone();
        if steady {
            ctx.dt = c(STEADY_DT);
        }
        // the methods NEURON's nrn_state extrapolates under secondorder (see the field)
        let linear = matches!(bk, BlockKind::Derivative)
            && method == Some("cnexp")
            && !steady
            && self.cnexp_ok(ctx, nb);
        let extrapolated = match (bk, method) {
            (BlockKind::Derivative, Some("cnexp")) if linear => None,
            (BlockKind::Derivative | BlockKind::Kinetic, m) => Some(m.unwrap_or("derivimplicit")),
            _ => None,
        };
        if let Some(m) = extrapolated {
            if !steady {
                self.mech.halve_dt_for_second_order = true;
            }
            if self.mech.second_order_extrapolated_by.is_none() {
                let how = if steady { "STEADYSTATE" } else { "METHOD" };
                self.mech.second_order_extrapolated_by =
                    Some(format!("SOLVE {} {how} {m}", block.name));
            }
        }
        // Each solve that NEURON extrapolates gives its Dstate: (state, expression).
        let dstate = match (bk, method) {
            (BlockKind::Derivative, Some("cnexp")) if !steady => {
                if linear {
                    // nocmodl's cnexp nrn_state keeps the full dt under secondorder (checked in its
                    // generated C++; hh_soma secondorder=2 matches NEURON only so).
                    self.with_sink(ctx, DerivSink::Cnexp, nb, out);
                    vec![]
                } else {
                    self.diags.push(
                        Diagnostic::warning(
                            "cnexp",
                            format!(
                                "could not translate `{}` using cnexp; using derivimplicit",
                                block.name
                            ),
                        )
                        .with_label(span, "an equation is not linear in its own state"),
                    );
                    self.implicit(ctx, nb, out)
                }
            }
            (BlockKind::Derivative, Some("derivimplicit") | None | Some("cnexp")) => {
                let d = self.implicit(ctx, nb, out);
                if steady {
                    self.implicit(ctx, nb, out)
                } else {
                    d
                }
            }
            (BlockKind::Derivative, Some("euler")) => self.explicit(ctx, nb, false, out),
            (BlockKind::Derivative, Some("runge")) => self.explicit(ctx, nb, true, out),
            (BlockKind::Kinetic, Some("sparse" | "_advance" | "derivimplicit") | None) => {
                if steady {
                    self.kinetic_steady_state(ctx, nb, out)
                } else {
                    self.kinetic(ctx, nb, None, None, out)
                }
            }
            (BlockKind::Linear, Some("simeq") | None)
            | (BlockKind::NonLinear, Some("newton") | None) => {
                self.algebraic(ctx, nb, out);
                vec![]
            }
            (_, Some(m)) => {
                self.refuse(
                    span,
                    &format!("SOLVE {} METHOD {m}", block.name),
                    "this method does not apply to this kind of block (or is not implemented)",
                );
                vec![]
            }
        };
        if self.second_order {
            extrapolate(&dstate, &saved_dt, out);
        }
        if matches!((bk, method), (BlockKind::Derivative, Some("runge"))) {
            // NEURON runs the block once more at the final states (nocmodl's `s()` after runge),
            // so what the block assigns belongs to them; t is runge's restored t by then.
            let n = dstate.len();
            let states = dstate.into_iter().map(|(x, _)| x).collect();
            self.with_sink(
                ctx,
                DerivSink::Capture {
                    states,
                    f: vec![None; n],
                    inline: false,
                },
                nb,
                out,
            );
        }
        ctx.dt = saved_dt;
    }

    fn with_sink(
        &mut self,
        ctx: &mut Ctx,
        sink: DerivSink,
        nb: &ast::NamedBlock,
        out: &mut Vec<ir::Stmt>,
    ) -> DerivSink {
        let old = std::mem::replace(&mut ctx.deriv, sink);
        self.block(ctx, &nb.body, out);
        std::mem::replace(&mut ctx.deriv, old)
    }

    /// Whether every `x' = f` of the block is linear in x (nocmodl's test for cnexp).
    fn cnexp_ok(&mut self, ctx: &mut Ctx, nb: &ast::NamedBlock) -> bool {
        let saved_diags = self.diags.len();
        let saved_locals = ctx.locals.len();
        let mut ok = true;
        let old = std::mem::replace(&mut ctx.deriv, DerivSink::None);
        ctx.scopes.push(vec![]);
        let mut eqs = vec![];
        let mut decls = vec![];
        visit_derivatives(
            &nb.body,
            &mut |state, value| eqs.push((state.clone(), value.clone())),
            &mut |d| decls.push(d.to_string()),
        );
        for d in decls {
            ctx.declare(&d);
        }
        for (state, value) in eqs {
            // An element chosen by a loop variable: cnexp's in-place update inside a runtime loop
            // would need the linear form per element; derivimplicit unrolls the loop instead.
            if state
                .index
                .as_ref()
                .is_some_and(|e| self.const_eval(&[], e).is_none())
            {
                ok = false;
                continue;
            }
            if let Some(x) = self.state_of(&[], &state.name, state.index.as_ref()) {
                let f = self.expr(ctx, &value);
                if cnexp::linear_form(&f, &x).is_none() {
                    ok = false;
                }
            }
        }
        ctx.scopes.pop();
        ctx.deriv = old;
        ctx.locals.truncate(saved_locals);
        self.diags.truncate(saved_diags);
        ok
    }

    fn block_states(&mut self, nb: &ast::NamedBlock) -> Vec<Place> {
        let mut states = vec![];
        let mut targets = vec![];
        visit_derivatives(
            &nb.body,
            &mut |state, _| targets.push(state.clone()),
            &mut |_| {},
        );
        for t in targets {
            for p in self.state_elements(&t.name, t.index.as_ref()) {
                if !states.contains(&p) {
                    states.push(p);
                }
            }
        }
        states
    }

    /// derivimplicit: backward Euler by Newton on NEURON's residual `G = f(x) - (x - x_old)/dt`
    /// (nocmodl's generated `dynamics`), with a symbolic Jacobian `df/dx - I/dt` and NEURON's stopping
    /// rule and chord iteration (`newton::neuron_newton_loop`). Gives each state with its Dstate
    /// after the solve (f at the final states, from the last run of the block).
    fn implicit(
        &mut self,
        ctx: &mut Ctx,
        nb: &ast::NamedBlock,
        out: &mut Vec<ir::Stmt>,
    ) -> Vec<(Place, Expr)> {
        let states = self.block_states(nb);
        let n = states.len();
        if n == 0 {
            self.error(
                nb.name.span,
                "derivative",
                "No derivative equations in DERIVATIVE block",
                "nocmodl rejects this too",
            );
            return vec![];
        }
        let old: Vec<LocalId> = (0..n).map(|i| ctx.local(&format!("_old{i}"))).collect();
        for (x, o) in states.iter().zip(&old) {
            out.push(ir::Stmt::Assign(Place::Local(*o), load(x)));
        }
        let mut body = vec![];
        let sink = self.with_sink(
            ctx,
            DerivSink::Capture {
                states: states.clone(),
                f: vec![None; n],
                inline: true,
            },
            nb,
            &mut body,
        );
        let DerivSink::Capture { f, .. } = sink else {
            unreachable!()
        };
        let dt = ctx.dt.clone();
        // 1/dt once, before the loop (the Jacobian's diagonal is df_ii/dx_i - 1/dt).
        let inv_dt = ctx.local("_inv_dt");
        out.push(ir::Stmt::Assign(
            Place::Local(inv_dt),
            div(c(1.0), dt.clone()),
        ));
        let residual: Vec<Expr> = (0..n)
            .map(|i| {
                let fi = f[i].map(|l| load(&Place::Local(l))).unwrap_or(c(0.0));
                sub(
                    fi,
                    div(
                        sub(load(&states[i]), load(&Place::Local(old[i]))),
                        dt.clone(),
                    ),
                )
            })
            .collect();
        // Each f written out through the block's assignments (solve::derivimplicit), so that the
        // symbolic Jacobian sees what NEURON's central difference over the whole block sees.
        let f_locals: Vec<LocalId> = f.iter().flatten().copied().collect();
        let written =
            solve::derivimplicit::block_values(&body, &f_locals, &states, &self.mech.functions);
        let mut jacobian = vec![c(0.0); n * n];
        let mut jacobian_body = vec![];
        let mut fd_columns = vec![];
        for (j, xj) in states.iter().enumerate() {
            // Column j symbolically: ∂f_i/∂x_j for every i, or none (a central difference).
            let column: Option<Vec<Expr>> = written.as_ref().and_then(|w| {
                (0..n)
                    .map(|i| match f[i] {
                        None => Some(c(0.0)),
                        Some(l) => {
                            let k = f_locals.iter().position(|x| *x == l)?;
                            solve::diff(&w[k], xj).ok()
                        }
                    })
                    .collect()
            });
            let Some(column) = column else {
                fd_columns.push(j);
                continue;
            };
            for (i, d) in column.into_iter().enumerate() {
                let dfij = if solve::is_zero(&d) {
                    c(0.0)
                } else {
                    let jl = ctx.local(&format!("_j{i}_{j}"));
                    jacobian_body.push(ir::Stmt::Assign(Place::Local(jl), d));
                    load(&Place::Local(jl))
                };
                jacobian[i * n + j] = if i == j {
                    sub(dfij, load(&Place::Local(inv_dt)))
                } else {
                    dfij
                };
            }
        }
        // The columns that cannot be written out: NEURON's central difference of the residual,
        // after the symbolic entries (which read only what the block leaves as it found it).
        let fd_count = fd_columns.len();
        for j in fd_columns {
            let out: Vec<LocalId> = (0..n).map(|i| ctx.local(&format!("_j{i}_{j}"))).collect();
            jacobian_body.extend(solve::derivimplicit::fd_column(
                &body,
                &residual,
                &states[j],
                &out,
                &mut |name| ctx.local(name),
            ));
            for (i, l) in out.into_iter().enumerate() {
                jacobian[i * n + j] = load(&Place::Local(l));
            }
        }
        let dstate = (states.iter().zip(&f))
            .map(|(x, f)| {
                (
                    x.clone(),
                    f.map(|l| load(&Place::Local(l))).unwrap_or(c(0.0)),
                )
            })
            .collect();
        // A block that cannot be written out (one that draws random numbers, or counts its runs)
        // gets NEURON's central difference in every column and runs as often as NEURON runs it.
        let as_neuron_runs = fd_count == n;
        let sys = newton::System {
            unknowns: states,
            body,
            residual,
            jacobian,
        };
        out.extend(newton::neuron_newton_loop(
            sys,
            jacobian_body,
            as_neuron_runs,
            &mut |name| ctx.local(name),
        ));
        dstate
    }

    /// euler (forward) and runge (classic RK4, in the order of NEURON's `runge`, t moved as it moves
    /// it). Gives each state with its Dstate after the solve as NEURON leaves it: euler's slope at
    /// the old states, runge's slope of its last stage.
    fn explicit(
        &mut self,
        ctx: &mut Ctx,
        nb: &ast::NamedBlock,
        rk4: bool,
        out: &mut Vec<ir::Stmt>,
    ) -> Vec<(Place, Expr)> {
        let states = self.block_states(nb);
        let n = states.len();
        let dt = ctx.dt.clone();
        let eval = |l: &mut Self, ctx: &mut Ctx, out: &mut Vec<ir::Stmt>| -> Vec<Expr> {
            let sink = l.with_sink(
                ctx,
                DerivSink::Capture {
                    states: states.clone(),
                    f: vec![None; n],
                    inline: false,
                },
                nb,
                out,
            );
            let DerivSink::Capture { f, .. } = sink else {
                unreachable!()
            };
            f.iter()
                .map(|f| f.map(|l| load(&Place::Local(l))).unwrap_or(c(0.0)))
                .collect()
        };
        if !rk4 {
            let f = eval(self, ctx, out);
            for (x, fi) in states.iter().zip(&f) {
                out.push(ir::Stmt::Assign(
                    x.clone(),
                    add(load(x), mul(dt.clone(), fi.clone())),
                ));
            }
            return states.into_iter().zip(f).collect();
        }
        let x0: Vec<LocalId> = (0..n).map(|i| ctx.local(&format!("_x0_{i}"))).collect();
        // NEURON's running sum x0 + h/6·k0 + h/3·k1 + h/3·k2, accumulated as it does.
        let sum: Vec<LocalId> = (0..n).map(|i| ctx.local(&format!("_rk_{i}"))).collect();
        for (x, l) in states.iter().zip(&x0) {
            out.push(ir::Stmt::Assign(Place::Local(*l), load(x)));
        }
        let x0 = |i: usize| load(&Place::Local(x0[i]));
        let sum_of = |i: usize| load(&Place::Local(sum[i]));
        let mut last = vec![];
        // NEURON's runge moves the simulation's t itself: on by h/2 before the second and the
        // fourth stage and back by h at the end, so t may come back an ulp or so away from where it
        // was (`Place::Time`: the next instance, the rest of the step and later steps see that t).
        let half_step = || {
            ir::Stmt::Assign(
                Place::Time,
                add(load(&Place::Time), div(dt.clone(), c(2.0))),
            )
        };
        for stage in 0..4 {
            if stage == 1 || stage == 3 {
                out.push(half_step());
            }
            let f = eval(self, ctx, out);
            // Keep the stage's slopes in locals: the next stage's block overwrites the captures.
            let k: Vec<LocalId> = (0..n)
                .map(|i| ctx.local(&format!("_k{stage}_{i}")))
                .collect();
            for (kl, fi) in k.iter().zip(f) {
                out.push(ir::Stmt::Assign(Place::Local(*kl), fi));
            }
            let k: Vec<Expr> = k.iter().map(|l| load(&Place::Local(*l))).collect();
            for i in 0..n {
                // temp = h/2·k0, h·k1, h·k2, h·k3
                let temp = match stage {
                    0 => mul(div(dt.clone(), c(2.0)), k[i].clone()),
                    _ => mul(dt.clone(), k[i].clone()),
                };
                let (x, s) = match stage {
                    0 => (add(x0(i), temp.clone()), add(x0(i), div(temp, c(3.0)))),
                    1 => (
                        add(x0(i), div(temp.clone(), c(2.0))),
                        add(sum_of(i), div(temp, c(3.0))),
                    ),
                    2 => (add(x0(i), temp.clone()), add(sum_of(i), div(temp, c(3.0)))),
                    _ => {
                        let x = add(sum_of(i), mul(div(dt.clone(), c(6.0)), k[i].clone()));
                        out.push(ir::Stmt::Assign(states[i].clone(), x));
                        continue;
                    }
                };
                out.push(ir::Stmt::Assign(Place::Local(sum[i]), s));
                out.push(ir::Stmt::Assign(states[i].clone(), x));
            }
            last = k;
        }
        out.push(ir::Stmt::Assign(
            Place::Time,
            sub(load(&Place::Time), dt.clone()),
        ));
        states.into_iter().zip(last).collect()
    }

    // ---------------------------------------------------------------- KINETIC

    /// STEADYSTATE sparse as NEURON's `_ss_sparse_thread` does it, with dt = 1e9 (set by the
    /// caller): a scheme nocmodl calls linear gets the full nonlinear iteration once; any other gets
    /// up to 7 attempts of one update each, after which a state below -1e-6 is set to 0 and the
    /// attempt repeated, and the full iteration once every state is above that. After 7 failed
    /// attempts NEURON reports an error code that INITIAL ignores, so the states stay as they are.
    fn kinetic_steady_state(
        &mut self,
        ctx: &mut Ctx,
        nb: &ast::NamedBlock,
        out: &mut Vec<ir::Stmt>,
    ) -> Vec<(Place, Expr)> {
        if reactions_linear(&nb.body) {
            return self.kinetic(ctx, nb, Some(false), None, out);
        }
        let attempt = ctx.local("_ss_attempt");
        let done = ctx.local("_ss_done");
        let states_ok = ctx.local("_ss_states_ok");
        let states = self.kinetic_states(nb);
        // Every attempt writes its Dstate into the same locals: the last one's is what NEURON
        // extrapolates with.
        let d: Vec<LocalId> = (0..states.len())
            .map(|i| ctx.local(&format!("_dstate{i}")))
            .collect();
        let mut body = vec![];
        let dstate = self.kinetic(ctx, nb, Some(true), Some(&d), &mut body);
        body.push(ir::Stmt::Assign(Place::Local(states_ok), c(1.0)));
        for x in &states {
            body.push(ir::Stmt::If {
                cond: bin(BinaryOp::Lt, load(x), c(-1e-6)),
                then: vec![
                    ir::Stmt::Assign(x.clone(), c(0.0)),
                    ir::Stmt::Assign(Place::Local(states_ok), c(0.0)),
                ],
                otherwise: vec![],
            });
        }
        body.push(ir::Stmt::Assign(
            Place::Local(attempt),
            add(load(&Place::Local(attempt)), c(1.0)),
        ));
        let mut full = vec![];
        self.kinetic(ctx, nb, Some(false), Some(&d), &mut full);
        full.push(ir::Stmt::Assign(Place::Local(done), c(1.0)));
        body.push(ir::Stmt::If {
            cond: bin(BinaryOp::Ne, load(&Place::Local(states_ok)), c(0.0)),
            then: full,
            otherwise: vec![ir::Stmt::If {
                cond: bin(BinaryOp::Ge, load(&Place::Local(attempt)), c(7.0)),
                then: vec![ir::Stmt::Assign(Place::Local(done), c(1.0))],
                otherwise: vec![],
            }],
        });
        out.push(ir::Stmt::Assign(Place::Local(attempt), c(0.0)));
        out.push(ir::Stmt::Assign(Place::Local(done), c(0.0)));
        out.push(ir::Stmt::While {
            cond: bin(BinaryOp::Eq, load(&Place::Local(done)), c(0.0)),
            body,
        });
        dstate
    }

    /// The states of a KINETIC block's reactions, in order of first appearance.
    fn kinetic_states(&mut self, nb: &ast::NamedBlock) -> Vec<Place> {
        let mut states = vec![];
        let mut terms = vec![];
        visit_reactions(&nb.body, &mut |t| terms.push(t.clone()));
        for t in terms {
            for p in self.state_elements(&t.name, t.index.as_ref()) {
                if !states.contains(&p) {
                    states.push(p);
                }
            }
        }
        states
    }

    /// One call of NEURON's `sparse_thread` on the block: `linear` is its `linflag` (one update
    /// and no clamping), by default nocmodl's `_linmat` of the block. Under
    /// `LowerOptions::second_order` it ends, as sparse_thread does, with Dstate = (new − old) / dt
    /// in locals (`dstate`'s, or new ones), and gives each state with it; otherwise nothing.
    fn kinetic(
        &mut self,
        ctx: &mut Ctx,
        nb: &ast::NamedBlock,
        linear: Option<bool>,
        dstate: Option<&[LocalId]>,
        out: &mut Vec<ir::Stmt>,
    ) -> Vec<(Place, Expr)> {
        let states = self.kinetic_states(nb);
        let n = states.len();
        if n == 0 {
            self.error(
                nb.name.span,
                "kinetic",
                "no reactions in KINETIC block",
                "nothing to solve",
            );
            return vec![];
        }
        let old: Vec<LocalId> = (0..n).map(|i| ctx.local(&format!("_old{i}"))).collect();
        for (x, o) in states.iter().zip(&old) {
            out.push(ir::Stmt::Assign(Place::Local(*o), load(x)));
        }
        let rhs: Vec<LocalId> = (0..n).map(|i| ctx.local(&format!("_r{i}"))).collect();
        let k = Kinetic {
            states: states.clone(),
            rhs: rhs.clone(),
            jac: vec![None; n * n],
            volume: vec![None; n],
            conserve: vec![],
            f_flux: None,
            b_flux: None,
        };
        let mut body = vec![];
        let DerivSink::Kinetic(k) = self.with_sink(ctx, DerivSink::Kinetic(k), nb, &mut body)
        else {
            unreachable!()
        };
        let mut reset: Vec<ir::Stmt> = rhs
            .iter()
            .map(|r| ir::Stmt::Assign(Place::Local(*r), c(0.0)))
            .collect();
        for j in k.jac.iter().flatten() {
            reset.push(ir::Stmt::Assign(Place::Local(*j), c(0.0)));
        }
        reset.extend(body);
        let dt = ctx.dt.clone();
        let mut residual = vec![];
        let mut jacobian = vec![];
        let mut replaced: HashMap<usize, usize> = HashMap::new();
        for (ci, (_, _, row)) in k.conserve.iter().enumerate() {
            replaced.insert(*row, ci);
        }
        for i in 0..n {
            if let Some(&ci) = replaced.get(&i) {
                let (coefs, total, _) = &k.conserve[ci];
                let mut g = c(0.0);
                let mut row = vec![c(0.0); n];
                // nocmodl weights each term by its state's COMPARTMENT volume: with
                // `COMPARTMENT A*v {pump pumpca}`, `CONSERVE pump + pumpca = T*A*v` means
                // pump + pumpca = T.
                for &(j, a) in coefs {
                    let coef = match k.volume[j] {
                        Some(vol) => mul(c(a), load(&Place::Local(vol))),
                        None => c(a),
                    };
                    g = add(g, mul(coef.clone(), load(&states[j])));
                    row[j] = add(row[j].clone(), coef);
                }
                residual.push(sub(g, load(&Place::Local(*total))));
                jacobian.extend(row);
                continue;
            }
            let vol = k.volume[i]
                .map(|l| load(&Place::Local(l)))
                .unwrap_or(c(1.0));
            residual.push(sub(
                mul(
                    vol.clone(),
                    sub(load(&states[i]), load(&Place::Local(old[i]))),
                ),
                mul(dt.clone(), load(&Place::Local(rhs[i]))),
            ));
            for j in 0..n {
                let eye = if i == j { vol.clone() } else { c(0.0) };
                let dr = k.jac[i * n + j]
                    .map(|l| load(&Place::Local(l)))
                    .unwrap_or(c(0.0));
                jacobian.push(sub(eye, mul(dt.clone(), dr)));
            }
        }
        let sys = newton::System {
            unknowns: states.clone(),
            body: reset,
            residual,
            jacobian,
        };
        let linear = linear.unwrap_or_else(|| reactions_linear(&nb.body));
        out.extend(newton::sparse_loop(sys, linear, &mut |name| {
            ctx.local(name)
        }));
        if !self.second_order {
            return vec![];
        }
        let d: Vec<LocalId> = match dstate {
            Some(d) => d.to_vec(),
            None => (0..n).map(|i| ctx.local(&format!("_dstate{i}"))).collect(),
        };
        for ((x, o), d) in states.iter().zip(&old).zip(&d) {
            out.push(ir::Stmt::Assign(
                Place::Local(*d),
                div(sub(load(x), load(&Place::Local(*o))), dt.clone()),
            ));
        }
        states
            .into_iter()
            .zip(d)
            .map(|(x, d)| (x, load(&Place::Local(d))))
            .collect()
    }

    /// The places of a reaction's terms with their coefficients. A term that is not a STATE (an
    /// ASSIGNED or PARAMETER concentration, `cao` of a pump) takes part in the mass-action flux with
    /// its current value but gets no equation, as in nocmodl.
    fn term_places(
        &mut self,
        ctx: &mut Ctx,
        terms: &[ast::ReactTerm],
    ) -> Option<Vec<(Place, f64, bool)>> {
        let mut v = vec![];
        for t in terms {
            let coef = t.coefficient.as_ref().map(|c| c.value).unwrap_or(1.0);
            if self.states.contains(&t.name.name) {
                let unrolled = std::mem::take(&mut ctx.unrolled);
                let p = self.state_of(&unrolled, &t.name, t.index.as_ref());
                ctx.unrolled = unrolled;
                v.push((p?, coef, true));
            } else {
                let p = match &t.index {
                    Some(i) => self.indexed(ctx, &t.name, i),
                    None => self.name(ctx, &t.name),
                };
                v.push((p?, coef, false));
            }
        }
        Some(v)
    }

    #[allow(clippy::too_many_arguments)]
    fn reaction(
        &mut self,
        ctx: &mut Ctx,
        span: Span,
        lhs: &[ast::ReactTerm],
        op: &ast::ReactionOp,
        rhs: &[ast::ReactTerm],
        rates: &[ast::Expr],
        out: &mut Vec<ir::Stmt>,
    ) {
        if !matches!(ctx.deriv, DerivSink::Kinetic(_)) {
            self.error(
                span,
                "misplaced",
                "a reaction outside a KINETIC block",
                "reactions belong in KINETIC blocks",
            );
            return;
        }
        let Some(left) = self.term_places(ctx, lhs) else {
            return;
        };
        let Some(right) = self.term_places(ctx, rhs) else {
            return;
        };
        let rates: Vec<Expr> = rates.iter().map(|r| self.expr(ctx, r)).collect();
        let mass = |side: &[(Place, f64, bool)]| {
            side.iter().fold(c(1.0), |acc, (p, k, _)| {
                let x = if *k == 1.0 {
                    load(p)
                } else {
                    bin(BinaryOp::Pow, load(p), c(*k))
                };
                mul(acc, x)
            })
        };
        // Each reaction's forward/backward fluxes go into locals (f_flux/b_flux read them).
        let (ff, bf) = (ctx.local("_f_flux"), ctx.local("_b_flux"));
        let (fwd, bwd) = match op {
            ast::ReactionOp::Reversible => {
                if rates.len() != 2 {
                    self.error(span, "reaction", "`<->` needs two rates (kf, kb)", "here");
                    return;
                }
                (
                    mul(rates[0].clone(), mass(&left)),
                    mul(rates[1].clone(), mass(&right)),
                )
            }
            ast::ReactionOp::Forward => (mul(rates[0].clone(), mass(&left)), c(0.0)),
            ast::ReactionOp::Flux => (rates.first().cloned().unwrap_or(c(0.0)), c(0.0)),
        };
        out.push(ir::Stmt::Assign(Place::Local(ff), fwd.clone()));
        out.push(ir::Stmt::Assign(Place::Local(bf), bwd.clone()));
        let net = sub(fwd, bwd);
        let DerivSink::Kinetic(k) = &mut ctx.deriv else {
            unreachable!()
        };
        k.f_flux = Some(ff);
        k.b_flux = Some(bf);
        let states = k.states.clone();
        let n = states.len();
        // The flux's effect on each species: -coef on the left, +coef on the right (a `<<` flux adds to
        // its one species).
        let mut effects: Vec<(usize, f64)> = vec![];
        let sign = if matches!(op, ast::ReactionOp::Flux) {
            1.0
        } else {
            -1.0
        };
        // Only STATEs of this block have equations (fixed concentrations and STATEs the collection
        // did not see have none).
        for (p, a, _) in &left {
            if let Some(i) = states.iter().position(|s| s == p) {
                effects.push((i, sign * a));
            }
        }
        for (p, a, _) in &right {
            if let Some(i) = states.iter().position(|s| s == p) {
                effects.push((i, *a));
            }
        }
        let mut partials = vec![];
        for x in &states {
            match solve::diff(&net, x) {
                Ok(d) => partials.push(d),
                Err(why) => {
                    self.error(
                        span,
                        "jacobian",
                        format!("cannot differentiate this reaction's rates: {why}"),
                        "here",
                    );
                    return;
                }
            }
        }
        let netl = ctx.local("_flux");
        out.push(ir::Stmt::Assign(Place::Local(netl), net));
        for (i, a) in effects {
            let r = Place::Local(ctx_rhs(&ctx.deriv, i));
            out.push(ir::Stmt::Assign(
                r.clone(),
                add(load(&r), mul(c(a), load(&Place::Local(netl)))),
            ));
            for (j, d) in partials.iter().enumerate() {
                if solve::is_zero(d) {
                    continue;
                }
                let slot = match &ctx.deriv {
                    DerivSink::Kinetic(k) => k.jac[i * n + j],
                    _ => None,
                };
                let jl = match slot {
                    Some(l) => l,
                    None => {
                        let l = ctx.local(&format!("_j{i}_{j}"));
                        if let DerivSink::Kinetic(k) = &mut ctx.deriv {
                            k.jac[i * n + j] = Some(l);
                        }
                        l
                    }
                };
                let jp = Place::Local(jl);
                out.push(ir::Stmt::Assign(
                    jp.clone(),
                    add(load(&jp), mul(c(a), d.clone())),
                ));
            }
        }
    }

    fn conserve(
        &mut self,
        ctx: &mut Ctx,
        span: Span,
        lhs: &[ast::ReactTerm],
        rhs: &ast::Expr,
        out: &mut Vec<ir::Stmt>,
    ) {
        if !matches!(ctx.deriv, DerivSink::Kinetic(_)) {
            self.error(
                span,
                "misplaced",
                "CONSERVE outside a KINETIC block",
                "CONSERVE belongs in KINETIC blocks",
            );
            return;
        }
        let Some(terms) = self.term_places(ctx, lhs) else {
            return;
        };
        let total = self.expr(ctx, rhs);
        let tl = ctx.local("_total");
        out.push(ir::Stmt::Assign(Place::Local(tl), total));
        let DerivSink::Kinetic(k) = &mut ctx.deriv else {
            unreachable!()
        };
        let coefs: Vec<(usize, f64)> = terms
            .iter()
            .filter_map(|(p, a, _)| k.states.iter().position(|s| s == p).map(|i| (i, *a)))
            .collect();
        if coefs.len() != terms.len() {
            self.error(
                span,
                "conserve",
                "CONSERVE names a STATE that no reaction of this block uses",
                "here",
            );
            return;
        }
        let row = coefs.last().map(|c| c.0).unwrap_or(0);
        k.conserve.push((coefs, tl, row));
    }

    /// LINEAR / NONLINEAR: Newton on the `~ lhs = rhs` equations for the SOLVEFOR (or all STATE)
    /// variables used.
    fn algebraic(&mut self, ctx: &mut Ctx, nb: &ast::NamedBlock, out: &mut Vec<ir::Stmt>) {
        let mut unknowns = vec![];
        if nb.solvefor.is_empty() {
            for s in self.states.clone() {
                if block_mentions(&nb.body, &s)
                    && let Some(p) = self.state_place(&s)
                {
                    unknowns.push(p);
                }
            }
        } else {
            for id in &nb.solvefor {
                match self.resolve_name_place(&id.name) {
                    Some(Expr::Load(p)) => unknowns.push(p),
                    _ => self.error(
                        id.span,
                        "undefined-name",
                        format!("SOLVEFOR `{}` is not a variable", id.name),
                        "here",
                    ),
                }
            }
        }
        let n = unknowns.len();
        let mut body = vec![];
        let sink = self.with_sink(
            ctx,
            DerivSink::Equations {
                unknowns: unknowns.clone(),
                rows: vec![],
            },
            nb,
            &mut body,
        );
        let DerivSink::Equations { rows, .. } = sink else {
            unreachable!()
        };
        if rows.len() != n {
            self.error(
                nb.name.span,
                "algebraic",
                format!("{} equations for {} unknowns", rows.len(), n),
                "the system must be square",
            );
            return;
        }
        let residual = rows.iter().map(|(g, _)| load(&Place::Local(*g))).collect();
        let jacobian = rows
            .iter()
            .flat_map(|(_, r)| {
                r.iter()
                    .map(|j| j.map(|l| load(&Place::Local(l))).unwrap_or(c(0.0)))
            })
            .collect();
        let sys = newton::System {
            unknowns,
            body,
            residual,
            jacobian,
        };
        out.extend(newton::newton_loop(sys, &mut |name| ctx.local(name)));
    }

    // ---------------------------------------------------------------- WATCH

    /// WATCH (cond) flag: arming writes internal columns (`_watchK` = 1, `_watchK_flag`); the Watch
    /// kernel sends the self-event when an armed condition goes from false to true.
    fn watch(
        &mut self,
        ctx: &mut Ctx,
        span: Span,
        watches: &[(ast::Expr, ast::Expr)],
        out: &mut Vec<ir::Stmt>,
    ) {
        if !ctx.in_net_receive && !matches!(ctx.deriv, DerivSink::None) {
            self.error(
                span,
                "misplaced",
                "WATCH inside a solved block",
                "WATCH belongs in NET_RECEIVE or INITIAL",
            );
            return;
        }
        for (cond, flag) in watches {
            let k = self.watch_count;
            self.watch_count += 1;
            let armed = self.add_column(
                &format!("_watch{k}"),
                VarClass::Internal,
                false,
                0.0,
                None,
                0,
            );
            let flag_col = self.add_column(
                &format!("_watch{k}_flag"),
                VarClass::Internal,
                false,
                0.0,
                None,
                0,
            );
            let prev = self.add_column(
                &format!("_watch{k}_prev"),
                VarClass::Internal,
                false,
                0.0,
                None,
                0,
            );
            let fv = self.expr(ctx, flag);
            let cv = self.expr(ctx, cond);
            out.push(ir::Stmt::Assign(Place::Column(armed), c(1.0)));
            out.push(ir::Stmt::Assign(Place::Column(flag_col), fv));
            out.push(ir::Stmt::Assign(Place::Column(prev), cv));
            // The Watch kernel's test for this WATCH.
            let mut wctx = self.kernel_ctx();
            let pro = self.kernel_prologue(&mut wctx, 0.0);
            let wc = self.expr(&mut wctx, cond);
            let now = wctx.local("_now");
            let mut test = pro;
            test.push(ir::Stmt::Assign(Place::Local(now), wc));
            test.push(ir::Stmt::If {
                cond: bin(
                    BinaryOp::And,
                    bin(
                        BinaryOp::And,
                        load(&Place::Column(armed)),
                        load(&Place::Local(now)),
                    ),
                    bin(BinaryOp::Eq, load(&Place::Column(prev)), c(0.0)),
                ),
                then: vec![ir::Stmt::Eval(Expr::Runtime(
                    RuntimeFn::NetSend,
                    vec![load(&Place::Time), load(&Place::Column(flag_col))],
                ))],
                otherwise: vec![],
            });
            test.push(ir::Stmt::Assign(
                Place::Column(prev),
                load(&Place::Local(now)),
            ));
            match self
                .mech
                .kernels
                .iter_mut()
                .find(|(k, _)| *k == KernelKind::Watch)
            {
                Some((_, kern)) => {
                    // Renumber this test's locals after the existing kernel's.
                    let offset = kern.locals.len() as LocalId;
                    kern.locals.extend(wctx.locals);
                    let mut test = test;
                    for s in &mut test {
                        shift_locals(s, offset);
                    }
                    kern.body.extend(test);
                }
                None => self.push_kernel(KernelKind::Watch, wctx, test),
            }
        }
    }

    // ---------------------------------------------------------------- LAG

    /// Declares, for every distinct `LAG x BY tau` of the file, the result column `lag_x_tau` (so
    /// any block can read it, wherever the LAG statement is) and the instance's history columns.
    fn declare_lags(&mut self, items: &[&'m ast::Item]) {
        for lag in ast::lag_stmts(items) {
            let (name, span) = (lag.result_name(), lag.span);
            // The checker refuses a second LAG of one name (as nocmodl does); were one to get
            // here, it would share the first one's history.
            if self.lags.contains_key(&name) {
                continue;
            }
            let result = match self.syms.get(&name) {
                Some(Sym::Column { id, len: 0 }) => Place::Column(*id),
                Some(Sym::Global { id, len: 0 }) => Place::Global(*id),
                Some(_) => {
                    self.error(
                        span,
                        "lag",
                        format!("`{name}` (the result of this LAG) is declared as something else"),
                        "LAG stores its result in a scalar of this name",
                    );
                    continue;
                }
                None => {
                    let id = self.add_column(&name, VarClass::Internal, false, 0.0, None, 0);
                    self.syms.insert(name.clone(), Sym::Column { id, len: 0 });
                    Place::Column(id)
                }
            };
            let mut column = |suffix: &str, len: u32| {
                self.add_column(
                    &format!("_{name}_{suffix}"),
                    VarClass::Internal,
                    false,
                    0.0,
                    None,
                    len,
                )
            };
            let history = LagHistory {
                result,
                times: column("t", LAG_CAPACITY),
                values: column("x", LAG_CAPACITY),
                oldest: column("oldest", 0),
                count: column("count", 0),
                interpolated: column("interp", 0),
                lag: column("by", 0),
            };
            self.lags.insert(name, history);
        }
    }

    /// `LAG x BY tau`: `lag_x_tau` = x as it was tau ago, by NEURON's `lag()` (scopmath lag.c), which
    /// keeps the (t, x) of every call and interpolates linearly at t − tau:
    ///
    /// - the first call (after INITIAL) starts the history and returns x itself; until tau has
    ///   passed, every call returns that first value;
    /// - a call at the same t as the newest point overwrites that point's value (the Current
    ///   kernel evaluates BREAKPOINT twice per step, at v + 0.001 and at v) and returns the oldest
    ///   kept value, or once tau has passed the last interpolated value;
    /// - a later call appends (t, x); once t − tau has reached the second-oldest point the points
    ///   before it are dropped, and the result is interpolated between the oldest kept point and
    ///   the next (the oldest point's value when t − tau falls on it);
    /// - a call with an earlier t than the newest point changes nothing and returns the oldest
    ///   kept value.
    ///
    /// The history of an instance is a ring of `LAG_CAPACITY` points; needing more (tau longer than
    /// about `LAG_CAPACITY` calls) records `FailCode::LagHistoryFull` with the capacity. Where NEURON
    /// starts a separate history for a new value of tau, this one restarts. tau ≤ 0 (on which
    /// NEURON's `lag()` crashes) gives x itself.
    fn lag(
        &mut self,
        ctx: &mut Ctx,
        span: Span,
        var: &ast::Ident,
        by: &ast::Ident,
        out: &mut Vec<ir::Stmt>,
    ) {
        let name = ast::lag_result_name(&var.name, &by.name);
        let Some(h) = self.lags.get(&name).cloned() else {
            return; // declare_lags reported why
        };
        if matches!(
            self.syms.get(&var.name),
            Some(Sym::Column { len: 1.., .. } | Sym::Global { len: 1.., .. })
        ) {
            self.refuse(
                span,
                "LAG of an array",
                "LAG of a scalar variable is implemented",
            );
            return;
        }
        let Some(x) = self.ident_value(ctx, var) else {
            return;
        };
        let Some(tau) = self.ident_value(ctx, by) else {
            return;
        };
        let local = |ctx: &mut Ctx, n: &str| Place::Local(ctx.local(n));
        let (xl, tl, taul) = (
            local(ctx, "_lag_x"),
            local(ctx, "_lag_t"),
            local(ctx, "_lag_tau"),
        );
        let (oldest, newest, next) = (
            local(ctx, "_lag_oldest"),
            local(ctx, "_lag_newest"),
            local(ctx, "_lag_next"),
        );
        let col = |id: ColumnId| Place::Column(id);
        let slot = |base: ColumnId, at: &Place| Place::ColumnIndexed {
            base,
            len: LAG_CAPACITY,
            index: Box::new(load(at)),
        };
        let time_at = |at: &Place| load(&slot(h.times, at));
        let value_at = |at: &Place| load(&slot(h.values, at));
        let set = |p: &Place, e: Expr| ir::Stmt::Assign(p.clone(), e);
        // Ring position k points after `from` (k < LAG_CAPACITY, from < LAG_CAPACITY).
        let ahead = |from: Expr, k: Expr| {
            let sum = add(from, k);
            Expr::Select(
                Box::new(bin(BinaryOp::Ge, sum.clone(), c(LAG_CAPACITY as f64))),
                Box::new(sub(sum.clone(), c(LAG_CAPACITY as f64))),
                Box::new(sum),
            )
        };
        let result = |e: Expr| set(&h.result, e);
        // Append (t, x) after the newest point; a full ring fails (the run stops).
        let append = || ir::Stmt::If {
            cond: bin(BinaryOp::Ge, load(&col(h.count)), c(LAG_CAPACITY as f64)),
            then: vec![ir::Stmt::Eval(Expr::Runtime(
                RuntimeFn::Fail,
                vec![
                    c(FailCode::LagHistoryFull as u32 as f64),
                    c(LAG_CAPACITY as f64),
                ],
            ))],
            otherwise: vec![
                set(&newest, ahead(load(&oldest), load(&col(h.count)))),
                set(&slot(h.times, &newest), load(&tl)),
                set(&slot(h.values, &newest), load(&xl)),
                set(&col(h.count), add(load(&col(h.count)), c(1.0))),
            ],
        };
        let start = vec![
            set(&col(h.oldest), c(0.0)),
            set(&col(h.count), c(1.0)),
            set(&col(h.lag), load(&taul)),
            set(&slot(h.times, &col(h.oldest)), load(&tl)),
            set(&slot(h.values, &col(h.oldest)), load(&xl)),
            set(&col(h.interpolated), load(&xl)),
            result(load(&xl)),
        ];
        let lag_passed = |since: Expr| bin(BinaryOp::Ge, sub(load(&tl), since), load(&taul));
        // NEURON's getinterpval: start + (target − t_start)/(t_end − t_start)·(end − start).
        let ratio = div(
            sub(sub(load(&tl), load(&taul)), time_at(&oldest)),
            sub(time_at(&next), time_at(&oldest)),
        );
        let interpolation = add(
            value_at(&oldest),
            mul(ratio, sub(value_at(&next), value_at(&oldest))),
        );
        let advance = vec![
            append(),
            set(&next, ahead(load(&oldest), c(1.0))),
            ir::Stmt::While {
                cond: bin(
                    BinaryOp::And,
                    bin(BinaryOp::Gt, load(&col(h.count)), c(1.0)),
                    lag_passed(time_at(&next)),
                ),
                body: vec![
                    set(&oldest, load(&next)),
                    set(&col(h.count), sub(load(&col(h.count)), c(1.0))),
                    set(&next, ahead(load(&oldest), c(1.0))),
                ],
            },
            set(&col(h.oldest), load(&oldest)),
            ir::Stmt::If {
                cond: bin(BinaryOp::Gt, sub(load(&tl), load(&taul)), time_at(&oldest)),
                then: vec![
                    set(&col(h.interpolated), interpolation),
                    result(load(&col(h.interpolated))),
                ],
                otherwise: vec![result(value_at(&oldest))],
            },
        ];
        let same_time = vec![
            set(&slot(h.values, &newest), load(&xl)),
            result(Expr::Select(
                Box::new(lag_passed(time_at(&oldest))),
                Box::new(load(&col(h.interpolated))),
                Box::new(value_at(&oldest)),
            )),
        ];
        let continuing = vec![
            set(&oldest, load(&col(h.oldest))),
            set(
                &newest,
                ahead(load(&oldest), sub(load(&col(h.count)), c(1.0))),
            ),
            ir::Stmt::If {
                cond: bin(BinaryOp::Eq, load(&tl), time_at(&newest)),
                then: same_time,
                otherwise: vec![ir::Stmt::If {
                    cond: lag_passed(time_at(&oldest)),
                    then: advance,
                    otherwise: vec![ir::Stmt::If {
                        cond: bin(BinaryOp::Gt, load(&tl), time_at(&newest)),
                        then: vec![append(), result(value_at(&oldest))],
                        otherwise: vec![result(value_at(&oldest))],
                    }],
                }],
            },
        ];
        out.push(set(&xl, x));
        out.push(set(&tl, Expr::Load(Place::Time)));
        out.push(set(&taul, tau));
        out.push(ir::Stmt::If {
            cond: bin(BinaryOp::Le, load(&taul), c(0.0)),
            then: vec![result(load(&xl))],
            otherwise: vec![ir::Stmt::If {
                cond: bin(
                    BinaryOp::Or,
                    bin(BinaryOp::Eq, load(&col(h.count)), c(0.0)),
                    bin(BinaryOp::Ne, load(&col(h.lag)), load(&taul)),
                ),
                then: start,
                otherwise: continuing,
            }],
        });
    }

    /// Empties every LAG history (INITIAL: NEURON's `lag()` starts afresh after each finitialize).
    fn reset_lags(&self, out: &mut Vec<ir::Stmt>) {
        let mut names: Vec<&String> = self.lags.keys().collect();
        names.sort();
        for name in names {
            out.push(ir::Stmt::Assign(
                Place::Column(self.lags[name].count),
                c(0.0),
            ));
        }
    }

    /// The value of a name used by LAG (a variable or a constant).
    fn ident_value(&mut self, ctx: &mut Ctx, id: &ast::Ident) -> Option<Expr> {
        if ctx.lookup(&id.name).is_none()
            && let Some(Sym::Const(v)) = self.syms.get(&id.name)
        {
            return Some(c(*v));
        }
        self.name(ctx, id).map(|p| load(&p))
    }

    // ---------------------------------------------------------------- names and expressions

    /// A module-level name as an expression (no locals).
    fn resolve_name_place(&self, name: &str) -> Option<Expr> {
        match self.syms.get(name)? {
            Sym::Column { id, .. } => Some(load(&Place::Column(*id))),
            Sym::Global { id, .. } => Some(load(&Place::Global(*id))),
            Sym::Const(v) => Some(c(*v)),
            Sym::Fixed(p) => Some(load(p)),
            Sym::V => self.v_column.map(|col| load(&Place::Column(col))),
        }
    }

    fn name(&mut self, ctx: &mut Ctx, id: &ast::Ident) -> Option<Place> {
        let name = id.name.as_str();
        if let Some(l) = ctx.lookup(name) {
            return Some(Place::Local(l));
        }
        if let Some((r, l)) = &ctx.result
            && r == name
        {
            return Some(Place::Local(*l));
        }
        if let Some(k) = ctx.net_args.iter().position(|a| a == name) {
            return Some(Place::NetArg(k as u32));
        }
        if name == "flag" && ctx.in_net_receive {
            return Some(Place::Flag);
        }
        if let DerivSink::Kinetic(k) = &ctx.deriv {
            match name {
                "f_flux" => return k.f_flux.map(Place::Local).or(Some(Place::Local(0))),
                "b_flux" => return k.b_flux.map(Place::Local).or(Some(Place::Local(0))),
                _ => {}
            }
        }
        match self.syms.get(name).cloned() {
            Some(Sym::Column { id: col, len: 0 }) => Some(Place::Column(col)),
            Some(Sym::Global { id: g, len: 0 }) => Some(Place::Global(g)),
            Some(Sym::Column { .. } | Sym::Global { .. }) => {
                self.error(
                    id.span,
                    "array",
                    format!("`{name}` is an array; give an index"),
                    "needs [i]",
                );
                None
            }
            Some(Sym::Fixed(p)) => Some(p),
            Some(Sym::V) => match &ctx.v {
                Some(p) => Some(p.clone()),
                None => {
                    self.error(
                        id.span,
                        "no-voltage",
                        "an ARTIFICIAL_CELL has no membrane potential `v`",
                        "v is not available here",
                    );
                    None
                }
            },
            Some(Sym::Const(_)) => None,
            None => {
                self.error(
                    id.span,
                    "undefined-name",
                    format!("`{name}` is not declared"),
                    "not a variable of this mechanism",
                );
                None
            }
        }
    }

    fn indexed(&mut self, ctx: &mut Ctx, id: &ast::Ident, index: &ast::Expr) -> Option<Place> {
        if let Some((_, base, len)) = ctx
            .local_arrays
            .iter()
            .rev()
            .find(|(n, _, _)| *n == id.name)
            .cloned()
        {
            if let Some(k) = self.const_eval(&ctx.unrolled, index)
                && k >= 0.0
                && (k as u32) < len
            {
                return Some(Place::Global(base + k as u32));
            }
            let idx = Box::new(self.expr(ctx, index));
            return Some(Place::GlobalIndexed {
                base,
                len,
                index: idx,
            });
        }
        // Inside an unrolled loop (or with a constant index) the element is known: name it directly,
        // so the solvers' derivatives see which STATE element an expression reads.
        if !ctx.unrolled.is_empty()
            && ctx.lookup(&id.name).is_none()
            && let Some(k) = self.const_eval(&ctx.unrolled, index)
            && k >= 0.0
        {
            let k = k as u32;
            match self.syms.get(&id.name).cloned() {
                Some(Sym::Column { id: base, len }) if k < len => {
                    return Some(Place::Column(base + k));
                }
                Some(Sym::Global { id: base, len }) if k < len => {
                    return Some(Place::Global(base + k));
                }
                _ => {}
            }
        }
        let idx = Box::new(self.expr(ctx, index));
        match self.syms.get(&id.name).cloned() {
            Some(Sym::Column { id: base, len }) if len > 0 => Some(Place::ColumnIndexed {
                base,
                len,
                index: idx,
            }),
            Some(Sym::Global { id: base, len }) if len > 0 => Some(Place::GlobalIndexed {
                base,
                len,
                index: idx,
            }),
            _ => {
                self.error(
                    id.span,
                    "array",
                    format!("`{}` is not an array", id.name),
                    "cannot be indexed",
                );
                None
            }
        }
    }

    fn target(&mut self, ctx: &mut Ctx, t: &ast::Target) -> Option<Place> {
        if let Some(Sym::Const(_)) = self.syms.get(&t.name.name)
            && ctx.lookup(&t.name.name).is_none()
        {
            self.error(
                t.name.span,
                "assign-constant",
                format!("`{}` is a constant", t.name.name),
                "cannot be assigned",
            );
            return None;
        }
        match &t.index {
            Some(i) => self.indexed(ctx, &t.name, i),
            None => self.name(ctx, &t.name),
        }
    }

    fn expr(&mut self, ctx: &mut Ctx, e: &ast::Expr) -> Expr {
        match &e.kind {
            ExprKind::Number { value, .. } => c(value.value),
            ExprKind::Name(id) => {
                if ctx.lookup(&id.name).is_none()
                    && let Some(Sym::Const(v)) = self.syms.get(&id.name)
                {
                    return c(*v);
                }
                self.name(ctx, id).map(Expr::Load).unwrap_or(c(0.0))
            }
            ExprKind::Index { name, index } => self
                .indexed(ctx, name, index)
                .map(Expr::Load)
                .unwrap_or(c(0.0)),
            ExprKind::Unary { op, operand } => {
                let a = self.expr(ctx, operand);
                match op {
                    ast::UnaryOp::Neg => Expr::Unary(UnaryOp::Neg, Box::new(a)),
                    ast::UnaryOp::Not => Expr::Unary(UnaryOp::Not, Box::new(a)),
                }
            }
            ExprKind::Binary { op, lhs, rhs } => {
                let (a, b) = (self.expr(ctx, lhs), self.expr(ctx, rhs));
                bin(ir_op(*op), a, b)
            }
            ExprKind::Call { name, args } => self.call(ctx, e.span, name, args),
            ExprKind::String(_) => {
                self.error(
                    e.span,
                    "string",
                    "a string is only allowed as a printf argument",
                    "here",
                );
                c(0.0)
            }
        }
    }

    fn call(&mut self, ctx: &mut Ctx, span: Span, name: &ast::Ident, args: &[ast::Expr]) -> Expr {
        let n = name.name.as_str();
        if let Some(f) = self.funcs.get(n) {
            let (id, arity) = (f.id, f.ast.params.len());
            if args.len() != arity {
                self.error(
                    span,
                    "arity",
                    format!("`{n}` takes {arity} argument(s), {} given", args.len()),
                    "here",
                );
                return c(0.0);
            }
            let a = args.iter().map(|a| self.expr(ctx, a)).collect();
            return Expr::Call(id, a);
        }
        if let Some(&(id, arity)) = self.ftables.get(n) {
            if args.len() != arity {
                self.error(
                    span,
                    "arity",
                    format!("`{n}` takes {arity} argument(s), {} given", args.len()),
                    "here",
                );
                return c(0.0);
            }
            let a = args.iter().map(|a| self.expr(ctx, a)).collect();
            return Expr::Call(id, a);
        }
        if n.starts_with("random_")
            && let Some(ExprKind::Name(r)) = args.first().map(|a| &a.kind)
            && self.randoms.contains(&r.name)
        {
            let var = self.randoms.iter().position(|v| *v == r.name).unwrap_or(0);
            return self.random_call(ctx, span, n, var, &args[1..]);
        }
        let math = match n {
            "exp" => Some((MathFn::Exp, 1)),
            "log" => Some((MathFn::Log, 1)),
            "log10" => Some((MathFn::Log10, 1)),
            "sqrt" => Some((MathFn::Sqrt, 1)),
            "fabs" => Some((MathFn::Fabs, 1)),
            "floor" => Some((MathFn::Floor, 1)),
            "ceil" => Some((MathFn::Ceil, 1)),
            "sin" => Some((MathFn::Sin, 1)),
            "cos" => Some((MathFn::Cos, 1)),
            "tan" => Some((MathFn::Tan, 1)),
            "asin" => Some((MathFn::Asin, 1)),
            "acos" => Some((MathFn::Acos, 1)),
            "atan" => Some((MathFn::Atan, 1)),
            "sinh" => Some((MathFn::Sinh, 1)),
            "cosh" => Some((MathFn::Cosh, 1)),
            "tanh" => Some((MathFn::Tanh, 1)),
            "erf" => Some((MathFn::Erf, 1)),
            "pow" => Some((MathFn::Pow, 2)),
            "atan2" => Some((MathFn::Atan2, 2)),
            "fmod" => Some((MathFn::Fmod, 2)),
            _ => None,
        };
        let rt = match n {
            "net_send" => Some((RuntimeFn::NetSend, 2)),
            "net_event" => Some((RuntimeFn::NetEvent, 1)),
            "net_move" => Some((RuntimeFn::NetMove, 1)),
            "scop_random" | "unirand" => Some((RuntimeFn::Uniform, 0)),
            "normrand" => Some((RuntimeFn::Normal, 2)),
            "exprand" => Some((RuntimeFn::Exponential, 1)),
            "poisrand" => Some((RuntimeFn::Poisson, 1)),
            "set_seed" | "setseed" => Some((RuntimeFn::SetSeed, 1)),
            "at_time" => Some((RuntimeFn::AtTime, 1)),
            _ => None,
        };
        let arity = math
            .map(|m| m.1)
            .or(rt.map(|r| r.1))
            .or((n == "nrn_ghk").then_some(4));
        let Some(arity) = arity else {
            self.error(
                span,
                "undefined-function",
                format!("`{n}` is not a FUNCTION, PROCEDURE or supported built-in"),
                "unknown function",
            );
            return c(0.0);
        };
        if args.len() != arity {
            self.error(
                span,
                "arity",
                format!("`{n}` takes {arity} argument(s), {} given", args.len()),
                "here",
            );
            return c(0.0);
        }
        if rt.map(|r| r.0) == Some(RuntimeFn::NetSend) {
            let when = self.net_send_time(ctx, &args[0]);
            let flag = self.expr(ctx, &args[1]);
            return Expr::Runtime(RuntimeFn::NetSend, vec![when, flag]);
        }
        let a: Vec<Expr> = args.iter().map(|a| self.expr(ctx, a)).collect();
        if let Some((f, _)) = math {
            return Expr::Math(f, a);
        }
        if let Some((f, _)) = rt {
            return Expr::Runtime(f, a);
        }
        let id = self.ghk_function();
        Expr::Call(id, a)
    }

    /// The absolute delivery time of `net_send(delay, flag)`. nocmodl writes it as the text
    /// `t + <delay as written>`, so C++ reads `net_send(a + b, 1)` as `(t + a) + b`, `a - b + c` as
    /// `((t + a) - b) + c` and `a > b` as `(t + a) > b`: `t` joins the leftmost operand of the
    /// delay's chain of operators that bind no tighter than `+`, unless that chain was written in
    /// parentheses (`(a + b)` stays `t + (a + b)`). The rounding then matches NEURON's.
    fn net_send_time(&mut self, ctx: &mut Ctx, delay: &ast::Expr) -> Expr {
        if let ast::ExprKind::Binary { op, lhs, rhs } = &delay.kind
            && op.precedence() <= ast::BinaryOp::Add.precedence()
            && !self.parenthesized(delay)
        {
            let left = self.net_send_time(ctx, lhs);
            let right = self.expr(ctx, rhs);
            return bin(ir_op(*op), left, right);
        }
        let e = self.expr(ctx, delay);
        bin(BinaryOp::Add, load(&Place::Time), e)
    }

    /// Whether `e` was written in parentheses, read from the sources (false without them). The
    /// span of `e` runs from its first operand to its last without any parentheses around those,
    /// so the groups its text leaves open (`a + (b + c` of `a + (b + c)`) close first after it;
    /// one more `)` then closes a group around `e` itself. Only asked of `net_send`'s delay and the
    /// left operands in it, where nothing else can be closed there (the flag follows the delay).
    fn parenthesized(&self, e: &ast::Expr) -> bool {
        let Some(file) = self
            .sources
            .and_then(|s| s.files().get(e.span.file.0 as usize))
        else {
            return false;
        };
        let (Some(inside), Some(after)) = (
            file.text.get(e.span.start as usize..e.span.end as usize),
            file.text.get(e.span.end as usize..),
        ) else {
            return false;
        };
        let mut open = 0usize;
        let mut comment = false;
        for ch in inside.chars() {
            match ch {
                '\n' => comment = false,
                _ if comment => {}
                ':' | '?' => comment = true,
                '(' => open += 1,
                ')' => open = open.saturating_sub(1),
                _ => {}
            }
        }
        let mut closing = 0usize;
        let mut comment = false;
        for ch in after.chars() {
            match ch {
                '\n' => comment = false,
                _ if comment => {}
                ':' | '?' => comment = true,
                ')' if closing < open => closing += 1,
                ')' => return true,
                c if c.is_whitespace() => {}
                _ => return false,
            }
        }
        false
    }

    /// NEURON 9's RANDOM functions, on the instance's Random123 stream of RANDOM variable `var`
    /// (`RuntimeFn::Random`, `crate::mech::random123`), with NEURON's arithmetic around the draw:
    /// `a + (b - a)·u`, `mean·negexp`, `mean + sd·normal`.
    ///
    /// nocmodl passes the arguments to `nrnran123_uniform(r, a, b)` / `nrnran123_normal(r, mean, sd)`,
    /// so each is evaluated once, before the draw, and (as g++ orders a call's arguments, which is
    /// how NEURON's mechanisms are compiled here) the last first. Written as one expression, `a`
    /// would be evaluated twice and before `b`; that gives the same number only when no argument
    /// has an effect (calls no FUNCTION and nothing of the runtime). Otherwise the call becomes a
    /// call of an IR function of the two arguments in NEURON's order ([`Self::random_function`]).
    fn random_call(
        &mut self,
        ctx: &mut Ctx,
        span: Span,
        n: &str,
        var: usize,
        args: &[ast::Expr],
    ) -> Expr {
        use super::random123::RandomOp;
        let a: Vec<Expr> = args.iter().map(|a| self.expr(ctx, a)).collect();
        let call = |op: RandomOp, extra: &[Expr]| random_draw(op, var, extra);
        let two = |l: &mut Self, op: RandomOp, a: &[Expr]| -> Expr {
            if a.iter().any(has_effect) {
                let f = l.random_function(op, var);
                Expr::Call(f, vec![a[1].clone(), a[0].clone()])
            } else {
                random_of_two(op, var, a[0].clone(), a[1].clone())
            }
        };
        match (n, a.len()) {
            ("random_setseq", 1) => call(RandomOp::SetSeq, &a),
            ("random_setids", 3) => call(RandomOp::SetIds, &a),
            ("random_uniform" | "random_dpick", 0) => call(RandomOp::Uniform, &[]),
            ("random_uniform", 2) => two(self, RandomOp::Uniform, &a),
            ("random_ipick", 0) => call(RandomOp::Ipick, &[]),
            ("random_negexp", 0) => call(RandomOp::Negexp, &[]),
            ("random_negexp", 1) => mul(a[0].clone(), call(RandomOp::Negexp, &[])),
            ("random_normal", 0) => call(RandomOp::Normal, &[]),
            ("random_normal", 2) => two(self, RandomOp::Normal, &a),
            _ => {
                self.refuse(
                    span,
                    &format!("`{n}` with {} argument(s) after the RANDOM variable", a.len()),
                    "implemented: random_setseq(r, x), random_setids(r, id1, id2, id3), random_uniform(r[, a, b]), random_dpick(r), random_ipick(r), random_negexp(r[, mean]), random_normal(r[, mean, sd])",
                );
                c(0.0)
            }
        }
    }

    /// The IR function `(b, a) -> value` of `random_uniform(r, a, b)` (`op` Uniform) or
    /// `random_normal(r, a, b)` (Normal) on RANDOM variable `var`: its parameters are the two
    /// arguments in the order NEURON evaluates them (the last first), each evaluated once by the
    /// call, and its body draws and computes NEURON's value from them. One per variable and op.
    fn random_function(&mut self, op: super::random123::RandomOp, var: usize) -> FunctionId {
        let key = (op as u32, var);
        if let Some((_, id)) = self.random_fns.iter().find(|(k, _)| *k == key) {
            return *id;
        }
        let l = |i: LocalId| load(&Place::Local(i));
        let value = random_of_two(op, var, l(1), l(0));
        let name = match op {
            super::random123::RandomOp::Normal => "normal",
            _ => "uniform",
        };
        let id = self.mech.functions.len() as FunctionId;
        self.mech.functions.push(Function {
            name: format!("random_{name}{var}"),
            params: 2,
            locals: vec!["b".into(), "a".into(), "value".into()],
            result: Some(2),
            body: vec![ir::Stmt::Assign(Place::Local(2), value)],
        });
        self.random_fns.push((key, id));
        id
    }

    /// `nrn_ghk(v, ci, co, z)`, NEURON's GHK helper, as an IR function of the mechanism:
    /// `0.001·z·F·(ci·efun(-z·v/ktf) - co·efun(z·v/ktf))`, `ktf = 1000·R·(celsius + 273.15)/F`,
    /// `efun(x) = x/(e^x - 1)` (`1 - x/2` for |x| < 1e-4).
    fn ghk_function(&mut self) -> FunctionId {
        if let Some(id) = self.ghk {
            return id;
        }
        const F: f64 = 96485.33212331001;
        const R: f64 = 8.31446261815324;
        let l = |i: LocalId| load(&Place::Local(i));
        let locals: Vec<String> = ["v", "ci", "co", "z", "_ghk", "_ktf", "_x", "_e1", "_e2"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let efun = |x: Expr, into: LocalId| ir::Stmt::If {
            cond: bin(
                BinaryOp::Lt,
                Expr::Math(MathFn::Fabs, vec![x.clone()]),
                c(1e-4),
            ),
            then: vec![ir::Stmt::Assign(
                Place::Local(into),
                sub(c(1.0), div(x.clone(), c(2.0))),
            )],
            otherwise: vec![ir::Stmt::Assign(
                Place::Local(into),
                div(x.clone(), sub(Expr::Math(MathFn::Exp, vec![x]), c(1.0))),
            )],
        };
        let body = vec![
            ir::Stmt::Assign(
                Place::Local(5),
                div(
                    mul(c(1000.0 * R), add(load(&Place::Celsius), c(273.15))),
                    c(F),
                ),
            ),
            ir::Stmt::Assign(Place::Local(6), div(mul(l(3), l(0)), l(5))),
            efun(neg(l(6)), 7),
            efun(l(6), 8),
            ir::Stmt::Assign(
                Place::Local(4),
                mul(
                    mul(mul(c(0.001), l(3)), c(F)),
                    sub(mul(l(1), l(7)), mul(l(2), l(8))),
                ),
            ),
        ];
        let id = self.mech.functions.len() as FunctionId;
        self.mech.functions.push(Function {
            name: "nrn_ghk".into(),
            params: 4,
            locals,
            result: Some(4),
            body,
        });
        self.ghk = Some(id);
        id
    }
}

/// `RuntimeFn::Random` of `op` on RANDOM variable `var`, with its arguments `extra`.
fn random_draw(op: super::random123::RandomOp, var: usize, extra: &[Expr]) -> Expr {
    let mut v = vec![c(op as u32 as f64), c(var as f64)];
    v.extend(extra.iter().cloned());
    v.resize(5, c(0.0));
    Expr::Runtime(RuntimeFn::Random, v)
}

/// NEURON's value of `random_uniform(r, a, b)` (`a + (b - a)·u`) or `random_normal(r, a, b)`
/// (`a + b·normal`) around one draw of `op` (Uniform or Normal) on RANDOM variable `var`.
fn random_of_two(op: super::random123::RandomOp, var: usize, a: Expr, b: Expr) -> Expr {
    use super::random123::RandomOp;
    let draw = random_draw(op, var, &[]);
    match op {
        RandomOp::Normal => add(a, mul(b, draw)),
        _ => add(a.clone(), mul(sub(b, a), draw)),
    }
}

/// Whether evaluating `e` may have an effect or see one of another argument: a call of a FUNCTION
/// or of the runtime anywhere in it (an array index included).
fn has_effect(e: &Expr) -> bool {
    match e {
        Expr::Const(_) => false,
        Expr::Load(Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. }) => {
            has_effect(index)
        }
        Expr::Load(_) => false,
        Expr::Unary(_, a) => has_effect(a),
        Expr::Binary(_, a, b) => has_effect(a) || has_effect(b),
        Expr::Math(_, args) => args.iter().any(has_effect),
        Expr::Select(a, b, d) => has_effect(a) || has_effect(b) || has_effect(d),
        Expr::Call(..) | Expr::Runtime(..) => true,
    }
}

fn ctx_rhs(sink: &DerivSink, i: usize) -> LocalId {
    match sink {
        DerivSink::Kinetic(k) => k.rhs[i],
        _ => unreachable!("only called inside KINETIC"),
    }
}

/// (span start, target name) of every assignment (and state_discontinuity) in a block, nested too.
fn collect_assigns(b: &ast::Block, out: &mut Vec<(u32, String)>) {
    for s in &b.stmts {
        collect_assigns_stmt(s, out);
    }
}

fn collect_assigns_stmt(s: &ast::Stmt, out: &mut Vec<(u32, String)>) {
    match &s.kind {
        StmtKind::Assign { target, .. } => out.push((s.span.start, target.name.name.clone())),
        StmtKind::Expr(e) => {
            if let ExprKind::Call { name, args } = &e.kind
                && name.name == "state_discontinuity"
                && let Some(first) = args.first()
            {
                match &first.kind {
                    ExprKind::Name(id) | ExprKind::Index { name: id, .. } => {
                        out.push((s.span.start, id.name.clone()))
                    }
                    _ => {}
                }
            }
        }
        StmtKind::If {
            then, otherwise, ..
        } => {
            collect_assigns(then, out);
            if let Some(o) = otherwise {
                collect_assigns(o, out);
            }
        }
        StmtKind::Block(b)
        | StmtKind::While { body: b, .. }
        | StmtKind::From { body: b, .. }
        | StmtKind::ForNetcons { body: b, .. } => collect_assigns(b, out),
        StmtKind::Protect(inner) => collect_assigns_stmt(inner, out),
        _ => {}
    }
}

/// Whether a statement that encloses position `pos` mentions `name` in a part starting after `pos`.
fn stmt_mentions_after(s: &ast::Stmt, name: &str, pos: u32) -> bool {
    let block_after = |b: &ast::Block| {
        b.stmts.iter().any(|x| {
            (x.span.start > pos && stmt_mentions(x, name))
                || (x.span.start <= pos && x.span.end >= pos && stmt_mentions_after(x, name, pos))
        })
    };
    match &s.kind {
        StmtKind::If {
            then, otherwise, ..
        } => block_after(then) || otherwise.as_ref().is_some_and(block_after),
        StmtKind::Block(b) | StmtKind::While { body: b, .. } | StmtKind::From { body: b, .. } => {
            block_after(b)
        }
        _ => false,
    }
}

/// Replaces each `fail(NoConvergence, …)` in `s` by `flag = 1` (for SOLVE … IFERROR).
fn catch_no_convergence(s: &mut ir::Stmt, flag: LocalId) {
    match s {
        ir::Stmt::Eval(Expr::Runtime(RuntimeFn::Fail, args)) if matches!(args.first(), Some(Expr::Const(code)) if *code == FailCode::NoConvergence as u32 as f64) =>
        {
            *s = ir::Stmt::Assign(Place::Local(flag), c(1.0));
        }
        ir::Stmt::If {
            then, otherwise, ..
        } => then
            .iter_mut()
            .chain(otherwise.iter_mut())
            .for_each(|x| catch_no_convergence(x, flag)),
        ir::Stmt::While { body, .. } => body.iter_mut().for_each(|x| catch_no_convergence(x, flag)),
        _ => {}
    }
}

fn loop_limit_check(counter: LocalId) -> ir::Stmt {
    ir::Stmt::If {
        cond: bin(BinaryOp::Ge, load(&Place::Local(counter)), c(LOOP_LIMIT)),
        then: vec![ir::Stmt::Eval(Expr::Runtime(
            RuntimeFn::Fail,
            vec![
                c(FailCode::LoopLimit as u32 as f64),
                load(&Place::Local(counter)),
            ],
        ))],
        otherwise: vec![],
    }
}

trait NameSpan {
    fn name_span(&self) -> Span;
}

impl NameSpan for ast::Ident {
    fn name_span(&self) -> Span {
        self.span
    }
}

/// Calls `f(state, rhs)` for every `x' = rhs` in a block (nested blocks too) and `decl` for LOCALs,
/// in order.
fn visit_derivatives(
    b: &ast::Block,
    f: &mut dyn FnMut(&ast::Target, &ast::Expr),
    decl: &mut dyn FnMut(&str),
) {
    for s in &b.stmts {
        match &s.kind {
            StmtKind::Derivative { state, value, .. } => f(state, value),
            StmtKind::Local(ds) => ds.iter().for_each(|d| decl(&d.name.name)),
            StmtKind::If {
                then, otherwise, ..
            } => {
                visit_derivatives(then, f, decl);
                if let Some(o) = otherwise {
                    visit_derivatives(o, f, decl);
                }
            }
            StmtKind::Block(b)
            | StmtKind::While { body: b, .. }
            | StmtKind::From { body: b, .. } => visit_derivatives(b, f, decl),
            _ => {}
        }
    }
}

/// Forward-mode differentiation with respect to v through the statements of one BREAKPOINT
/// evaluation: every assignment of a value that depends on v (directly, or through a place assigned
/// earlier from v) is preceded by the assignment of its derivative to a local of its own, evaluated
/// with the same operands (so `x = x·v` is handled). Branches and loops carry their derivatives with
/// them; conditions count as piecewise constant, as `solve::diff` treats relational values.
struct VDerivative {
    v: Place,
    /// d place / dv for every place assigned a v-dependent value so far.
    d: Vec<(Place, LocalId)>,
    /// `d = 0` for every derivative local: a place not (yet) assigned from v does not depend on it.
    inits: Vec<ir::Stmt>,
    /// FUNCTIONs read v from the instance (`Lowerer::v_column`), so no call can be trusted.
    calls_may_read_v: bool,
}

impl VDerivative {
    /// d place / dv as an expression (0 when the place was never assigned from v).
    fn of(&self, p: &Place) -> Expr {
        match self.d.iter().find(|(q, _)| q == p) {
            Some((_, l)) => load(&Place::Local(*l)),
            None => c(0.0),
        }
    }

    fn depends(&self, e: &Expr) -> bool {
        solve::depends_on(e, &self.v) || self.d.iter().any(|(p, _)| solve::depends_on(e, p))
    }

    /// Refuses what the chain rule here cannot see through: a FUNCTION/PROCEDURE or runtime call
    /// whose arguments depend on v, a FUNCTION call at all when FUNCTIONs could read v or a
    /// variable computed from it, and an array element read when an element of that array was
    /// computed from v.
    fn check(&self, e: &Expr) -> Result<(), String> {
        match e {
            Expr::Const(_) => Ok(()),
            Expr::Load(p) => {
                if let Place::ColumnIndexed { base, len, index } = p {
                    let inside = |q: &Place| matches!(q, Place::Column(k) if (*base..base + len).contains(k));
                    if self.d.iter().any(|(q, _)| inside(q)) {
                        return Err("an array element is computed from v".into());
                    }
                    self.check(index)?;
                }
                if let Place::GlobalIndexed { base, len, index } = p {
                    let inside = |q: &Place| matches!(q, Place::Global(k) if (*base..base + len).contains(k));
                    if self.d.iter().any(|(q, _)| inside(q)) {
                        return Err("an array element is computed from v".into());
                    }
                    self.check(index)?;
                }
                Ok(())
            }
            Expr::Unary(_, a) => self.check(a),
            Expr::Binary(_, a, b) => {
                self.check(a)?;
                self.check(b)
            }
            Expr::Select(a, b, d) => {
                self.check(a)?;
                self.check(b)?;
                self.check(d)
            }
            Expr::Math(_, args) => args.iter().try_for_each(|a| self.check(a)),
            Expr::Call(_, args) | Expr::Runtime(_, args) => {
                args.iter().try_for_each(|a| self.check(a))?;
                if args.iter().any(|a| self.depends(a)) {
                    return Err(
                        "a current depends on v through a FUNCTION or PROCEDURE call".into(),
                    );
                }
                let reads_dependent = self.calls_may_read_v
                    || self.d.iter().any(|(p, _)| !matches!(p, Place::Local(_)));
                if matches!(e, Expr::Call(..)) && reads_dependent {
                    return Err(
                        "a FUNCTION or PROCEDURE called there may read v or a variable computed \
                         from v"
                            .into(),
                    );
                }
                Ok(())
            }
        }
    }

    /// d e / dv by the chain rule over the places computed from v.
    fn derivative(&self, e: &Expr) -> Result<Expr, String> {
        let mut total = solve::diff(e, &self.v)?;
        for (p, l) in &self.d {
            if solve::depends_on(e, p) {
                total = add(total, mul(solve::diff(e, p)?, load(&Place::Local(*l))));
            }
        }
        Ok(total)
    }

    fn stmts(&mut self, ctx: &mut Ctx, stmts: Vec<ir::Stmt>) -> Result<Vec<ir::Stmt>, String> {
        let mut out = vec![];
        for s in stmts {
            match s {
                ir::Stmt::Assign(p, e) => {
                    self.check(&e)?;
                    if p == self.v {
                        return Err("BREAKPOINT assigns v".into());
                    }
                    if let Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } =
                        &p
                    {
                        self.check(index)?;
                        if self.depends(&e) {
                            return Err("an array element is computed from v".into());
                        }
                        out.push(ir::Stmt::Assign(p, e));
                        continue;
                    }
                    let de = if self.depends(&e) {
                        self.derivative(&e)?
                    } else {
                        c(0.0)
                    };
                    let known = self.d.iter().find(|(q, _)| *q == p).map(|(_, l)| *l);
                    if solve::is_zero(&de) && known.is_none() {
                        out.push(ir::Stmt::Assign(p, e));
                        continue;
                    }
                    let l = known.unwrap_or_else(|| {
                        let l = ctx.local("_didv");
                        self.inits.push(ir::Stmt::Assign(Place::Local(l), c(0.0)));
                        self.d.push((p.clone(), l));
                        l
                    });
                    // Before the assignment, so the derivative sees the operands' old values.
                    out.push(ir::Stmt::Assign(Place::Local(l), de));
                    out.push(ir::Stmt::Assign(p, e));
                }
                ir::Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    self.check(&cond)?;
                    let then = self.stmts(ctx, then)?;
                    let otherwise = self.stmts(ctx, otherwise)?;
                    out.push(ir::Stmt::If {
                        cond,
                        then,
                        otherwise,
                    });
                }
                ir::Stmt::While { cond, body } => {
                    self.check(&cond)?;
                    // A place computed from v late in the body is read early in the next round:
                    // go over the body until no new place turns up, then keep that last version.
                    let body = loop {
                        let known = self.d.len();
                        let lowered = self.stmts(ctx, body.clone())?;
                        if self.d.len() == known {
                            break lowered;
                        }
                    };
                    out.push(ir::Stmt::While { cond, body });
                }
                ir::Stmt::Eval(e) => {
                    self.check(&e)?;
                    out.push(ir::Stmt::Eval(e));
                }
                ir::Stmt::SolveDense { n, a, b, out: x } => {
                    for e in a.iter().chain(&b) {
                        self.check(e)?;
                        if self.depends(e) {
                            return Err("a current depends on v through a linear solve".into());
                        }
                    }
                    if x.iter()
                        .any(|l| self.d.iter().any(|(q, _)| *q == Place::Local(*l)))
                    {
                        return Err("a current depends on v through a linear solve".into());
                    }
                    out.push(ir::Stmt::SolveDense { n, a, b, out: x });
                }
                ir::Stmt::Return => out.push(ir::Stmt::Return),
            }
        }
        Ok(out)
    }
}

/// Calls `f` for every statement of a block, nested ones too, in order.
fn visit_reactions(b: &ast::Block, f: &mut dyn FnMut(&ast::ReactTerm)) {
    for s in &b.stmts {
        match &s.kind {
            StmtKind::Reaction { lhs, rhs, .. } => lhs.iter().chain(rhs).for_each(&mut *f),
            StmtKind::If {
                then, otherwise, ..
            } => {
                visit_reactions(then, f);
                if let Some(o) = otherwise {
                    visit_reactions(o, f);
                }
            }
            StmtKind::Block(b)
            | StmtKind::While { body: b, .. }
            | StmtKind::From { body: b, .. } => visit_reactions(b, f),
            _ => {}
        }
    }
}

/// A PARAMETER's default as NEURON has it: nocmodl prints defaults into the generated C with
/// `%g` (six significant digits), so `K = 15.87301587302` is 15.873 in NEURON (both RANGE and
/// GLOBAL parameters; CONSTANTs and literals in code keep every digit).
fn nocmodl_parameter_default(value: f64) -> f64 {
    if value == 0.0 || !value.is_finite() {
        return value;
    }
    // `{:.5e}` rounds to six significant digits like `%g` (which only changes the notation).
    format!("{value:.5e}").parse().unwrap_or(value)
}

/// nocmodl's `_linmat` of a KINETIC block: linear unless some side of a `<->` or `->` reaction
/// holds more than one molecule (`A + B`, `2 A`; any term counts, STATE or not). Rates or fluxes
/// that depend on states do not make it nonlinear (NEURON then makes one Newton update all the same).
fn reactions_linear(b: &ast::Block) -> bool {
    fn molecules(side: &[ast::ReactTerm]) -> f64 {
        side.iter()
            .map(|t| t.coefficient.as_ref().map(|c| c.value).unwrap_or(1.0))
            .sum()
    }
    b.stmts.iter().all(|s| match &s.kind {
        StmtKind::Reaction { lhs, op, rhs, .. } => {
            *op == ast::ReactionOp::Flux || (molecules(lhs) <= 1.0 && molecules(rhs) <= 1.0)
        }
        StmtKind::If {
            then, otherwise, ..
        } => reactions_linear(then) && otherwise.as_ref().is_none_or(reactions_linear),
        StmtKind::Block(b) | StmtKind::While { body: b, .. } | StmtKind::From { body: b, .. } => {
            reactions_linear(b)
        }
        _ => true,
    })
}

/// Whether a block uses the name `name` anywhere (as a variable, target or array).
fn block_mentions(b: &ast::Block, name: &str) -> bool {
    b.stmts.iter().any(|s| stmt_mentions(s, name))
}

fn stmt_mentions(s: &ast::Stmt, name: &str) -> bool {
    let e = |x: &ast::Expr| expr_mentions(x, name);
    let t = |x: &ast::Target| x.name.name == name || x.index.as_ref().is_some_and(e);
    match &s.kind {
        StmtKind::Assign { target, value } => t(target) || e(value),
        StmtKind::Derivative { state, value, .. } => t(state) || e(value),
        StmtKind::Expr(x) => e(x),
        StmtKind::If {
            cond,
            then,
            otherwise,
        } => {
            e(cond)
                || block_mentions(then, name)
                || otherwise.as_ref().is_some_and(|o| block_mentions(o, name))
        }
        StmtKind::While { cond, body } => e(cond) || block_mentions(body, name),
        StmtKind::From {
            lo, hi, by, body, ..
        } => e(lo) || e(hi) || by.as_ref().is_some_and(e) || block_mentions(body, name),
        StmtKind::Reaction {
            lhs, rhs, rates, ..
        } => lhs.iter().chain(rhs).any(|r| r.name.name == name) || rates.iter().any(e),
        StmtKind::Equation { lhs, rhs } => e(lhs) || e(rhs),
        StmtKind::Conserve { lhs, rhs } => lhs.iter().any(|r| r.name.name == name) || e(rhs),
        StmtKind::Compartment { volume, states, .. } => {
            e(volume) || states.iter().any(|s| s.name == name)
        }
        StmtKind::Watch(ws) => ws.iter().any(|(a, b)| e(a) || e(b)),
        StmtKind::Block(b) | StmtKind::Initial(b) => block_mentions(b, name),
        StmtKind::Protect(s) => stmt_mentions(s, name),
        _ => false,
    }
}

fn expr_mentions(e: &ast::Expr, name: &str) -> bool {
    match &e.kind {
        ExprKind::Name(id) => id.name == name,
        ExprKind::Index { name: n, index } => n.name == name || expr_mentions(index, name),
        ExprKind::Call { args, .. } => args.iter().any(|a| expr_mentions(a, name)),
        ExprKind::Unary { operand, .. } => expr_mentions(operand, name),
        ExprKind::Binary { lhs, rhs, .. } => expr_mentions(lhs, name) || expr_mentions(rhs, name),
        ExprKind::Number { .. } | ExprKind::String(_) => false,
    }
}

/// Renumbers `Place::Local`s by `offset` (when kernel fragments are merged).
fn shift_locals(s: &mut ir::Stmt, offset: LocalId) {
    fn place(p: &mut Place, o: LocalId) {
        match p {
            Place::Local(l) => *l += o,
            Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } => {
                expr(index, o)
            }
            _ => {}
        }
    }
    fn expr(e: &mut Expr, o: LocalId) {
        match e {
            Expr::Const(_) => {}
            Expr::Load(p) => place(p, o),
            Expr::Unary(_, a) => expr(a, o),
            Expr::Binary(_, a, b) => {
                expr(a, o);
                expr(b, o);
            }
            Expr::Math(_, a) | Expr::Call(_, a) | Expr::Runtime(_, a) => {
                a.iter_mut().for_each(|x| expr(x, o))
            }
            Expr::Select(a, b, d) => {
                expr(a, o);
                expr(b, o);
                expr(d, o);
            }
        }
    }
    match s {
        ir::Stmt::Assign(p, e) => {
            place(p, offset);
            expr(e, offset);
        }
        ir::Stmt::If {
            cond,
            then,
            otherwise,
        } => {
            expr(cond, offset);
            then.iter_mut()
                .chain(otherwise.iter_mut())
                .for_each(|s| shift_locals(s, offset));
        }
        ir::Stmt::While { cond, body } => {
            expr(cond, offset);
            body.iter_mut().for_each(|s| shift_locals(s, offset));
        }
        ir::Stmt::Eval(e) => expr(e, offset),
        ir::Stmt::SolveDense { a, b, out, .. } => {
            a.iter_mut()
                .chain(b.iter_mut())
                .for_each(|e| expr(e, offset));
            out.iter_mut().for_each(|l| *l += offset);
        }
        ir::Stmt::Return => {}
    }
}

/// Name of element `k` of an array variable laid out over consecutive columns or globals: the first
/// keeps the variable's name (it carries `array_len`), the others are `name[k]`.
fn element_name(name: &str, k: u32) -> String {
    if k == 0 {
        name.to_string()
    } else {
        format!("{name}[{k}]")
    }
}
