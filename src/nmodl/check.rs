//! Semantic checks and the symbol table.
//!
//! [`check`] walks a parsed [`Module`] and returns a [`Checked`]: the [`SymbolTable`] (every module-level
//! name with NEURON's variable class, visibility, unit, default, ion and pointer attributes; the
//! mechanism's kind and name; ions; FUNCTIONs/PROCEDUREs with their TABLEs; solvable blocks and SOLVE
//! statements; unit constants with their values) and the diagnostics.
//!
//! The rules are calibrated against nocmodl 9.0.2: an *error* only where nocmodl (or the C++ compile of
//! what it generates) rejects the file, a *warning* where nocmodl warns or a file is merely suspicious, a
//! *note* for what sinew itself cannot do (VERBATIM). The list is in `docs/diagnostics.md`.

use super::ast::*;
use super::diag::Diagnostic;
use super::source::{SourceMap, Span};
use super::units::{self, UnitEnv, UnitValue};
use serde::Serialize;
use std::collections::{HashMap, HashSet};

mod body;
mod decl;

/// What to check beyond the rules nocmodl enforces.
#[derive(Clone, Debug, Default)]
pub struct CheckOptions {
    /// Check dimensional consistency of assignments and equations whose units are all known; reported as
    /// warnings (`sinew check --units`).
    pub units: bool,
    /// The mechanism name when the NEURON block names none (nocmodl uses the file stem). `None`: the stem
    /// of the file the module's first item comes from.
    pub default_name: Option<String>,
}

/// The result of [`check`]: the symbol table (complete even when there are errors, as far as the
/// declarations go) and every diagnostic, in source order per rule.
#[derive(Clone, Debug, Serialize)]
pub struct Checked {
    pub symbols: SymbolTable,
    pub diagnostics: Vec<Diagnostic>,
}

impl Checked {
    /// Whether any diagnostic is an error (the file would be rejected by nocmodl).
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(|d| d.is_error())
    }
}

/// Density mechanism, point process or artificial cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum MechKind {
    /// `SUFFIX name` (or no NEURON block): a distributed mechanism, currents in mA/cm², conductances S/cm².
    Density,
    /// `POINT_PROCESS name`: currents in nA, conductances µS.
    PointProcess,
    /// `ARTIFICIAL_CELL name`: a point process with no membrane current or voltage.
    ArtificialCell,
}

/// The mechanism a file defines.
#[derive(Clone, Debug, Serialize)]
pub struct Mechanism {
    pub kind: MechKind,
    /// The name: as written after SUFFIX/POINT_PROCESS/ARTIFICIAL_CELL, else the file stem. `SUFFIX
    /// nothing` gives `"nothing"`.
    pub name: String,
    /// What NEURON appends to hoc-visible names of a density mechanism (`gnabar` → `gnabar_hh`): `Some(name)`
    /// for SUFFIX, `None` for `SUFFIX nothing` and for point processes / artificial cells (their variables
    /// are fields of the object).
    pub suffix: Option<String>,
    /// Where the name is declared (`None` when it comes from the file stem).
    pub span: Option<Span>,
    /// `THREADSAFE` was given.
    pub threadsafe: bool,
    /// Some VERBATIM block is present (sinew cannot run C).
    pub has_verbatim: bool,
}

/// The declaration class of a module-level name, i.e. where it was declared. Attributes that cut across
/// classes (special variable, ion variable, POINTER, current) are separate fields of [`Symbol`]; a
/// compiler should look at those first: `v` declared in ASSIGNED is still the membrane potential, `ina`
/// declared in ASSIGNED and named in `USEION na WRITE ina` is the ion's current.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum VarClass {
    /// PARAMETER block.
    Parameter,
    /// ASSIGNED block.
    Assigned,
    /// STATE block.
    State,
    /// CONSTANT block (value in [`Symbol::value`]).
    Constant,
    /// `NAME = (faraday) (coulomb)` in the UNITS block (value computed from the unit library).
    UnitConstant,
    /// A top-level `LOCAL` (one value shared by the file's blocks, not visible outside).
    ModuleLocal,
    /// Named only in the NEURON block (USEION, POINTER, BBCOREPOINTER, RANDOM, NONSPECIFIC_CURRENT,
    /// EXTERNAL…) and declared in no variable block.
    NeuronOnly,
    /// A special variable (`v`, `t`, `dt`, `celsius`, `area`, `diam`, `secondorder`) used without a
    /// declaration.
    Special,
    Function,
    Procedure,
    FunctionTable,
    /// A DERIVATIVE/KINETIC/LINEAR/NONLINEAR/DISCRETE block name.
    Block(BlockKind),
}

impl VarClass {
    /// Whether the name is something callable (FUNCTION, PROCEDURE, FUNCTION_TABLE).
    pub fn is_callable(self) -> bool {
        matches!(
            self,
            VarClass::Function | VarClass::Procedure | VarClass::FunctionTable
        )
    }

    /// Whether the name is a variable (not callable, not a block).
    pub fn is_variable(self) -> bool {
        !self.is_callable() && !matches!(self, VarClass::Block(_))
    }
}

/// Kinds of blocks a SOLVE statement can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum BlockKind {
    Derivative,
    Kinetic,
    Linear,
    NonLinear,
    Discrete,
}

impl BlockKind {
    pub fn keyword(self) -> &'static str {
        match self {
            BlockKind::Derivative => "DERIVATIVE",
            BlockKind::Kinetic => "KINETIC",
            BlockKind::Linear => "LINEAR",
            BlockKind::NonLinear => "NONLINEAR",
            BlockKind::Discrete => "DISCRETE",
        }
    }
}

/// Who can see a variable and how much storage it has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Visibility {
    /// Listed in RANGE (STATEs are always range): one value per instance, visible from hoc/Python.
    Range,
    /// One value per mechanism, visible: GLOBAL, or a PARAMETER not in RANGE.
    Global,
    /// One value per instance, not visible: an ASSIGNED in neither RANGE nor GLOBAL.
    Hidden,
    /// One value, not visible: CONSTANT, unit constants, top-level LOCAL.
    Constant,
    /// Not storage of this mechanism: special variables, ion variables only named in USEION, POINTERs
    /// only named in the NEURON block, functions and blocks.
    None,
}

/// Special variables NEURON provides.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Special {
    /// `v`, membrane potential (mV).
    V,
    /// `t`, time (ms).
    T,
    /// `dt`, time step (ms).
    Dt,
    /// `celsius`, temperature (degC), a NEURON global.
    Celsius,
    /// `area`, segment area (µm²).
    Area,
    /// `diam`, segment diameter (µm).
    Diam,
    /// `secondorder`, NEURON's integration-order global.
    SecondOrder,
}

impl Special {
    pub fn from_name(name: &str) -> Option<Special> {
        Some(match name {
            "v" => Special::V,
            "t" => Special::T,
            "dt" => Special::Dt,
            "celsius" => Special::Celsius,
            "area" => Special::Area,
            "diam" => Special::Diam,
            "secondorder" => Special::SecondOrder,
            _ => return None,
        })
    }

    /// The unit NEURON uses for it.
    pub fn unit(self) -> &'static str {
        match self {
            Special::V => "mV",
            Special::T | Special::Dt => "ms",
            Special::Celsius => "degC",
            Special::Area => "um2",
            Special::Diam => "um",
            Special::SecondOrder => "1",
        }
    }
}

/// What an ion variable is, for an ion `x`: `ix`, `xi`, `xo`, `ex`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum IonVarKind {
    /// `ix`, the ion's current.
    Current,
    /// `xi`, inside concentration.
    Inside,
    /// `xo`, outside concentration.
    Outside,
    /// `ex`, reversal potential.
    Reversal,
}

/// A variable that belongs to an ion (named in USEION).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct IonVar {
    /// Index into [`SymbolTable::ions`].
    pub ion: usize,
    pub kind: IonVarKind,
    /// Listed after READ.
    pub read: bool,
    /// Listed after WRITE.
    pub write: bool,
}

/// POINTER, BBCOREPOINTER or RANDOM.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum PointerKind {
    Pointer,
    BbcorePointer,
    Random,
}

/// A current the mechanism contributes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum CurrentKind {
    /// NONSPECIFIC_CURRENT: membrane current, not carried by any ion.
    Nonspecific,
    /// ELECTRODE_CURRENT: opposite sign convention (positive depolarises).
    Electrode,
    /// An ion current listed after WRITE in USEION.
    Ion,
}

/// One module-level name.
#[derive(Clone, Debug, Serialize)]
pub struct Symbol {
    pub name: String,
    pub class: VarClass,
    /// The declaration (the first one, for names declared in several places such as NEURON block + ASSIGNED).
    pub span: Span,
    pub visibility: Visibility,
    /// Listed in RANGE.
    pub range: bool,
    /// Listed in GLOBAL.
    pub global: bool,
    /// Array size, `x[3]`.
    pub array: Option<usize>,
    /// Unit as written in the declaration (`S/cm2`), or NEURON's unit for special variables.
    pub unit: Option<String>,
    /// Default value: PARAMETER `= value`, CONSTANT and unit-constant values.
    pub value: Option<f64>,
    /// STATE `START value` or `<tol>` is not kept here; see the AST.
    pub special: Option<Special>,
    pub ion: Option<IonVar>,
    pub pointer: Option<PointerKind>,
    pub current: Option<CurrentKind>,
    /// Named in EXTERNAL (a variable of another mechanism or hoc).
    pub external: bool,
    /// Assigned somewhere in the file (an assignment, a derivative equation, or a reaction state).
    pub written: bool,
    /// Read somewhere in the file.
    pub read: bool,
}

/// One USEION statement.
#[derive(Clone, Debug, Serialize)]
pub struct Ion {
    /// The ion name: `na`, `ca`, …
    pub name: String,
    pub span: Span,
    /// Names after READ, in order.
    pub read: Vec<String>,
    /// Names after WRITE, in order.
    pub write: Vec<String>,
    /// The valence: VALENCE if given, else NEURON's default (na 1, k 1, ca 2), else `None` (NEURON needs
    /// one from some mechanism).
    pub valence: Option<f64>,
    /// VALENCE was written.
    pub valence_explicit: bool,
}

impl Ion {
    /// The name of an ion variable of this ion: `ina`, `nai`, `nao`, `ena`.
    pub fn var_name(&self, kind: IonVarKind) -> String {
        match kind {
            IonVarKind::Current => format!("i{}", self.name),
            IonVarKind::Inside => format!("{}i", self.name),
            IonVarKind::Outside => format!("{}o", self.name),
            IonVarKind::Reversal => format!("e{}", self.name),
        }
    }

    /// Which variable of the ion `name` is, if any.
    pub fn var_kind(&self, name: &str) -> Option<IonVarKind> {
        ion_var_kind(&self.name, name)
    }

    /// Whether a concentration is written (so NEURON recomputes e by Nernst, etc.).
    pub fn writes_concentration(&self) -> bool {
        self.write.iter().any(|w| {
            matches!(
                self.var_kind(w),
                Some(IonVarKind::Inside) | Some(IonVarKind::Outside)
            )
        })
    }
}

fn ion_var_kind(ion: &str, name: &str) -> Option<IonVarKind> {
    if name.len() != ion.len() + 1 {
        return None;
    }
    if name.strip_prefix('i') == Some(ion) {
        Some(IonVarKind::Current)
    } else if name.strip_prefix('e') == Some(ion) {
        Some(IonVarKind::Reversal)
    } else if name.strip_suffix('i') == Some(ion) {
        Some(IonVarKind::Inside)
    } else if name.strip_suffix('o') == Some(ion) {
        Some(IonVarKind::Outside)
    } else {
        None
    }
}

/// The default valence NEURON knows for an ion.
pub fn default_valence(ion: &str) -> Option<f64> {
    match ion {
        "na" | "k" => Some(1.0),
        "ca" => Some(2.0),
        _ => None,
    }
}

/// FUNCTION, PROCEDURE or FUNCTION_TABLE.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum CallableKind {
    Function,
    Procedure,
    FunctionTable,
}

/// A TABLE statement of a FUNCTION/PROCEDURE.
#[derive(Clone, Debug, Serialize)]
pub struct TableInfo {
    /// The tabulated variables (a PROCEDURE's outputs; empty for a FUNCTION, which tabulates its value).
    pub vars: Vec<String>,
    /// DEPEND names: the table is rebuilt when one of them changed.
    pub depend: Vec<String>,
    pub span: Span,
}

/// A FUNCTION, PROCEDURE or FUNCTION_TABLE.
#[derive(Clone, Debug, Serialize)]
pub struct Callable {
    pub name: String,
    pub kind: CallableKind,
    /// Parameter names in order.
    pub params: Vec<String>,
    /// Parameter units as written.
    pub param_units: Vec<Option<String>>,
    /// Result unit (FUNCTION only).
    pub unit: Option<String>,
    pub table: Option<TableInfo>,
    pub span: Span,
}

/// A DERIVATIVE/KINETIC/LINEAR/NONLINEAR/DISCRETE block.
#[derive(Clone, Debug, Serialize)]
pub struct SolvableBlock {
    pub name: String,
    pub kind: BlockKind,
    /// STATEs with a derivative equation (DERIVATIVE) or appearing in a reaction/CONSERVE (KINETIC), in
    /// first-appearance order.
    pub states: Vec<String>,
    pub span: Span,
}

/// Where a SOLVE statement is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum SolveSite {
    Breakpoint,
    Initial,
    /// Any other block (NET_RECEIVE, PROCEDURE, …).
    Other,
}

/// One SOLVE statement.
#[derive(Clone, Debug, Serialize)]
pub struct Solve {
    /// The block or PROCEDURE solved.
    pub block: String,
    /// Its kind, when it is a solvable block.
    pub block_kind: Option<BlockKind>,
    /// The method as written (`cnexp`), `None` when omitted.
    pub method: Option<String>,
    /// The method NEURON uses: the written one, else derivimplicit (DERIVATIVE), sparse (KINETIC), simeq
    /// (LINEAR), newton (NONLINEAR); `None` for PROCEDUREs and DISCRETE blocks without a method.
    pub effective_method: Option<String>,
    /// `STEADYSTATE` rather than `METHOD`.
    pub steady_state: bool,
    pub site: SolveSite,
    pub span: Span,
}

/// A `NAME = (unit1) (unit2)` line of the UNITS block.
#[derive(Clone, Debug, Serialize)]
pub struct UnitConstant {
    pub name: String,
    /// How many `unit2` in one `unit1`; `None` if a unit is unknown to sinew's library.
    pub value: Option<f64>,
    pub span: Span,
}

/// Everything `check` learnt about the file's names.
#[derive(Clone, Debug, Serialize)]
pub struct SymbolTable {
    pub mechanism: Mechanism,
    /// Every module-level name (variables, functions, blocks), in declaration order. Look names up with
    /// [`SymbolTable::get`]. Locals and function arguments are not here (they are scoped to their block).
    pub symbols: Vec<Symbol>,
    /// USEION statements in order.
    pub ions: Vec<Ion>,
    /// FUNCTIONs, PROCEDUREs and FUNCTION_TABLEs in order.
    pub callables: Vec<Callable>,
    /// Solvable blocks in order.
    pub blocks: Vec<SolvableBlock>,
    /// SOLVE statements in source order.
    pub solves: Vec<Solve>,
    /// UNITS-block constants with their values (also in `symbols` as [`VarClass::UnitConstant`]).
    pub unit_constants: Vec<UnitConstant>,
    #[serde(skip)]
    index: HashMap<String, usize>,
}

impl SymbolTable {
    /// The module-level symbol called `name`.
    pub fn get(&self, name: &str) -> Option<&Symbol> {
        self.index.get(name).map(|&i| &self.symbols[i])
    }

    /// The FUNCTION/PROCEDURE/FUNCTION_TABLE called `name`.
    pub fn callable(&self, name: &str) -> Option<&Callable> {
        self.callables.iter().find(|c| c.name == name)
    }

    /// The solvable block called `name`.
    pub fn block(&self, name: &str) -> Option<&SolvableBlock> {
        self.blocks.iter().find(|b| b.name == name)
    }

    /// The ion called `name` (`"na"`).
    pub fn ion(&self, name: &str) -> Option<&Ion> {
        self.ions.iter().find(|i| i.name == name)
    }

    /// Variables of a class, in declaration order.
    pub fn of_class(&self, class: VarClass) -> impl Iterator<Item = &Symbol> {
        self.symbols.iter().filter(move |s| s.class == class)
    }

    /// STATE variables in declaration order.
    pub fn states(&self) -> impl Iterator<Item = &Symbol> {
        self.of_class(VarClass::State)
    }

    /// The value of a CONSTANT or unit constant (`FARADAY`).
    pub fn constant_value(&self, name: &str) -> Option<f64> {
        self.get(name)
            .filter(|s| matches!(s.class, VarClass::Constant | VarClass::UnitConstant))
            .and_then(|s| s.value)
    }

    /// Currents the mechanism writes: NONSPECIFIC, ELECTRODE and ion currents, in declaration order.
    pub fn currents(&self) -> impl Iterator<Item = &Symbol> {
        self.symbols.iter().filter(|s| s.current.is_some())
    }

    fn get_mut(&mut self, name: &str) -> Option<&mut Symbol> {
        match self.index.get(name) {
            Some(&i) => Some(&mut self.symbols[i]),
            None => None,
        }
    }

    fn insert(&mut self, sym: Symbol) -> usize {
        let i = self.symbols.len();
        self.index.insert(sym.name.clone(), i);
        self.symbols.push(sym);
        i
    }
}

/// Built-in functions nocmodl knows without a declaration (NEURON's `extdef.h` and the RANDOM helpers).
pub const BUILTIN_FUNCTIONS: &[&str] = &[
    "first_time",
    "error",
    "f_flux",
    "b_flux",
    "fabs",
    "sqrt",
    "sin",
    "cos",
    "tan",
    "acos",
    "asin",
    "atan",
    "atan2",
    "sinh",
    "cosh",
    "tanh",
    "floor",
    "ceil",
    "fmod",
    "log10",
    "log",
    "pow",
    "printf",
    "prterr",
    "exp",
    "threshold",
    "force",
    "deflate",
    "expfit",
    "derivs",
    "spline",
    "hyperbol",
    "revhyperbol",
    "sigmoid",
    "revsigmoid",
    "harmonic",
    "squarewave",
    "sawtooth",
    "revsawtooth",
    "ramp",
    "pulse",
    "perpulse",
    "step",
    "perstep",
    "erf",
    "exprand",
    "factorial",
    "gauss",
    "normrand",
    "poisrand",
    "poisson",
    "setseed",
    "scop_random",
    "boundary",
    "romberg",
    "legendre",
    "invert",
    "stepforce",
    "schedule",
    "set_seed",
    "nrn_pointing",
    "state_discontinuity",
    "net_send",
    "net_event",
    "net_move",
    "nrn_random_play",
    "at_time",
    "nrn_ghk",
    "random_setseq",
    "random_setids",
    "random_uniform",
    "random_negexp",
    "random_normal",
    "random_ipick",
    "random_dpick",
];

/// C/C++ math functions that compile in generated code although nocmodl does not know them (nocmodl
/// warns "undefined"; sinew says nothing).
const C_MATH_FUNCTIONS: &[&str] = &[
    "fmin",
    "fmax",
    "hypot",
    "round",
    "trunc",
    "expm1",
    "log1p",
    "cbrt",
    "exp2",
    "log2",
    "erfc",
    "tgamma",
    "lgamma",
    "rint",
    "nearbyint",
    "ldexp",
    "copysign",
    "fdim",
    "abs",
    "isnan",
    "isinf",
    "asinh",
    "acosh",
    "atanh",
    "lround",
    "fabsf",
];

/// Names usable as variables without declaration besides the special variables.
const BUILTIN_VARIABLES: &[&str] = &["f_flux", "b_flux", "error"];

/// The SOLVE methods nocmodl knows and the blocks they apply to (`None`: PROCEDUREs under CVODE).
const METHODS: &[(&str, &[BlockKind])] = &[
    ("runge", &[BlockKind::Derivative, BlockKind::Kinetic]),
    ("euler", &[BlockKind::Derivative, BlockKind::Kinetic]),
    ("newton", &[BlockKind::NonLinear]),
    ("simeq", &[BlockKind::Linear]),
    ("_advance", &[BlockKind::Kinetic]),
    ("sparse", &[BlockKind::Kinetic]),
    ("derivimplicit", &[BlockKind::Derivative]),
    ("cnexp", &[BlockKind::Derivative]),
    ("after_cvode", &[]),
    ("cvode_t", &[]),
    ("cvode_t_v", &[]),
];

/// Checks a module and builds its symbol table. Never panics; every problem is a diagnostic.
pub fn check(sources: &SourceMap, module: &Module, options: &CheckOptions) -> Checked {
    let mut cx = Checker::new(sources, module, options);
    cx.declarations();
    cx.bodies();
    cx.finish()
}

pub use crate::names::{closest as suggest, edit_distance};

struct Checker<'a> {
    sources: &'a SourceMap,
    items: Vec<&'a Item>,
    options: &'a CheckOptions,
    table: SymbolTable,
    diags: Vec<Diagnostic>,
    units: UnitEnv,
    /// Resolved unit of each variable with a known unit (for `--units`).
    var_units: HashMap<String, UnitValue>,
    has_verbatim: bool,
    /// Spans of the declarations of each name seen in a variable block (for duplicate reports).
    declared_in_blocks: HashMap<String, Span>,
}

impl<'a> Checker<'a> {
    fn new(sources: &'a SourceMap, module: &'a Module, options: &'a CheckOptions) -> Checker<'a> {
        let items = module.flat_items();
        let has_verbatim = items.iter().any(|it| match &it.kind {
            ItemKind::Verbatim(_) => true,
            _ => item_has_verbatim(it),
        });
        let name = options.default_name.clone().unwrap_or_else(|| {
            items
                .first()
                .and_then(|it| {
                    let file = it.span.file;
                    sources.files().get(file.0 as usize).map(|f| {
                        f.path
                            .file_stem()
                            .map(|s| s.to_string_lossy().into_owned())
                            .unwrap_or_default()
                    })
                })
                .unwrap_or_default()
        });
        let mechanism = Mechanism {
            kind: MechKind::Density,
            suffix: Some(name.clone()),
            name,
            span: None,
            threadsafe: false,
            has_verbatim,
        };
        Checker {
            sources,
            items,
            options,
            table: SymbolTable {
                mechanism,
                symbols: vec![],
                ions: vec![],
                callables: vec![],
                blocks: vec![],
                solves: vec![],
                unit_constants: vec![],
                index: HashMap::new(),
            },
            diags: vec![],
            units: UnitEnv::new(),
            var_units: HashMap::new(),
            has_verbatim,
            declared_in_blocks: HashMap::new(),
        }
    }

    fn emit(&mut self, mut d: Diagnostic) {
        // Statement spans may end in the whitespace before the next token: underline the text only.
        for l in &mut d.labels {
            l.span = trim_span(self.sources, l.span);
        }
        self.diags.push(d);
    }

    fn new_symbol(name: &str, class: VarClass, span: Span) -> Symbol {
        Symbol {
            name: name.to_string(),
            class,
            span,
            visibility: Visibility::None,
            range: false,
            global: false,
            array: None,
            unit: None,
            value: None,
            special: Special::from_name(name),
            ion: None,
            pointer: None,
            current: None,
            external: false,
            written: false,
            read: false,
        }
    }

    // ---------------------------------------------------------------- declarations

    fn declarations(&mut self) {
        let items = self.items.clone();
        // UNITS first (declarations use the aliases), then variable blocks, then callables and blocks,
        // then the NEURON block (which refers to all of them).
        for item in &items {
            if let ItemKind::Units(defs) = &item.kind {
                self.units_block(defs);
            }
        }
        for item in &items {
            match &item.kind {
                ItemKind::Parameter(decls) => self.var_block(decls, VarClass::Parameter),
                ItemKind::Assigned(decls) => self.var_block(decls, VarClass::Assigned),
                ItemKind::State(decls) => self.var_block(decls, VarClass::State),
                ItemKind::Constant(decls) => {
                    for c in decls {
                        self.special_declaration(&c.name, VarClass::Constant);
                        self.declare_var(
                            &c.name,
                            VarClass::Constant,
                            None,
                            c.unit.as_ref(),
                            Some(c.value.value),
                        );
                    }
                }
                ItemKind::Local(decls) => {
                    for l in decls {
                        let array = l.array.as_ref().map(|n| array_size(n.value));
                        self.declare_var(&l.name, VarClass::ModuleLocal, array, None, None);
                    }
                }
                _ => {}
            }
        }
        for item in &items {
            match &item.kind {
                ItemKind::Function(f) => {
                    self.declare_callable(f, CallableKind::Function);
                    self.unconditional_recursion(f);
                }
                ItemKind::Procedure(f) => {
                    self.declare_callable(f, CallableKind::Procedure);
                    self.unconditional_recursion(f);
                }
                ItemKind::FunctionTable(ft) => {
                    if ft.params.is_empty() {
                        self.emit(
                            Diagnostic::error(
                                "function-table-arguments",
                                format!(
                                    "FUNCTION_TABLE `{}` must have one or more arguments",
                                    ft.name.name
                                ),
                            )
                            .with_label(ft.name.span, "declared without arguments")
                            .with_help(
                                "nocmodl refuses it too; for a constant, declare one argument \
                                 and give the table `value = …` in the model file",
                            ),
                        );
                    }
                    let f = Function {
                        name: ft.name.clone(),
                        params: ft.params.clone(),
                        unit: ft.unit.clone(),
                        body: Block {
                            stmts: vec![],
                            span: ft.name.span,
                        },
                    };
                    self.declare_callable(&f, CallableKind::FunctionTable);
                }
                ItemKind::Derivative(b) => self.declare_block(b, BlockKind::Derivative),
                ItemKind::Kinetic(b) => self.declare_block(b, BlockKind::Kinetic),
                ItemKind::Linear(b) => self.declare_block(b, BlockKind::Linear),
                ItemKind::NonLinear(b) => self.declare_block(b, BlockKind::NonLinear),
                ItemKind::Discrete(b) => self.declare_block(b, BlockKind::Discrete),
                _ => {}
            }
        }
        self.lag_results(&items);
        for item in &items {
            if let ItemKind::Neuron(stmts) = &item.kind {
                self.neuron_block(stmts);
            }
        }
        self.visibilities();
        let mut first_net_receive: Option<Span> = None;
        for item in &items {
            if let ItemKind::NetReceive(nr) = &item.kind {
                let span = nr_head_span(item.span, nr);
                if let Some(first) = first_net_receive {
                    self.emit(
                        Diagnostic::error("duplicate", "only one NET_RECEIVE block allowed")
                            .with_label(span, "a second NET_RECEIVE block")
                            .with_label(first, "the first one")
                            .with_help(
                                "nocmodl refuses it too; merge the two bodies into one block",
                            ),
                    );
                } else {
                    first_net_receive = Some(span);
                }
                if nr.params.is_empty() {
                    self.emit(
                        Diagnostic::error(
                            "net-receive-arguments",
                            "NET_RECEIVE block must have at least one argument",
                        )
                        .with_label(span, "no arguments")
                        .with_help(
                            "nocmodl refuses it too; the first argument receives the NetCon \
                             weight: NET_RECEIVE(w) { … }",
                        ),
                    );
                }
            }
            if let ItemKind::NetReceive(nr) = &item.kind
                && self.table.mechanism.kind == MechKind::Density
            {
                let span = nr_head_span(item.span, nr);
                self.emit(
                    Diagnostic::error(
                        "net-receive-density",
                        "NET_RECEIVE can only exist in a POINT_PROCESS",
                    )
                    .with_label(span, "this mechanism is a density mechanism (SUFFIX)")
                    .with_help("declare the mechanism with POINT_PROCESS or ARTIFICIAL_CELL"),
                );
            }
        }
        if self.has_verbatim {
            let span = items.iter().find_map(|it| verbatim_span(it));
            let mut d = Diagnostic::note("verbatim", "VERBATIM C code cannot be compiled by sinew")
                .with_help("the file is valid NMODL; `sinew compile` will refuse it unless the VERBATIM code is rewritten in NMODL");
            if let Some(span) = span {
                d = d.with_label(span, "C code here");
            }
            self.emit(d);
        }
    }

    fn units_block(&mut self, defs: &[UnitDef]) {
        for def in defs {
            match def {
                UnitDef::Alias {
                    name,
                    definition,
                    span,
                } => {
                    let n = name.text.trim();
                    if units::is_library_name(n) || self.units.is_user_defined(n) {
                        let what = if self.units.is_user_defined(n) {
                            "this UNITS block already defines it"
                        } else {
                            "the unit library defines it"
                        };
                        self.emit(
                            Diagnostic::error("units-redefinition", format!("units redefinition: `({n})`"))
                                .with_label(name.span, what)
                                .with_help(format!(
                                    "remove this line; `{n}` can be used as it is (nocmodl rejects even an identical redefinition)"
                                )),
                        );
                        continue;
                    }
                    if let Err(e) = self.units.define(n, &definition.text) {
                        self.emit(
                            Diagnostic::warning("unknown-unit", format!("cannot resolve the unit `{}`: {e}", definition.text.trim()))
                                .with_label(definition.span, "not in sinew's unit library")
                                .with_help("nocmodl rejects units its library does not know; sinew's library is smaller, so this is only a warning"),
                        );
                    }
                    let _ = span;
                }
                UnitDef::Constant {
                    name,
                    value,
                    unit,
                    span,
                } => {
                    let v = match self.units.constant(&value.text, &unit.text) {
                        Ok((v, _)) => Some(v),
                        Err(e) => {
                            self.emit(
                                Diagnostic::warning(
                                    "unknown-unit",
                                    format!("cannot compute `{}`: {e}", name.name),
                                )
                                .with_label(*span, "not in sinew's unit library"),
                            );
                            None
                        }
                    };
                    self.table.unit_constants.push(UnitConstant {
                        name: name.name.clone(),
                        value: v,
                        span: *span,
                    });
                    self.declare_var(name, VarClass::UnitConstant, None, Some(unit), v);
                }
            }
        }
    }

    /// `LAG x BY tau` declares its result `lag_x_tau` (one name for the file, which any block after
    /// the LAG may read; the lowering gives every instance its own value, where nocmodl's
    /// `static double lag_x_tau` is overwritten by each instance's call). As in nocmodl, the name
    /// must be new: declared nowhere, not mentioned before the LAG, and not the result of an
    /// earlier LAG (nocmodl: "lag_x_tau already in use").
    fn lag_results(&mut self, items: &[&Item]) {
        let lags = lag_stmts(items);
        for (k, lag) in lags.iter().enumerate() {
            let name = lag.result_name();
            let earlier = lags[..k]
                .iter()
                .find(|l| l.result_name() == name)
                .map(|l| (l.span, "an earlier LAG declares it here"));
            let declared = self
                .table
                .get(&name)
                .map(|sym| (sym.span, "declared here"))
                .or_else(|| neuron_block_mention(items, &name).map(|s| (s, "named here")));
            let used =
                || mention_before(items, lag, &name).map(|s| (s, "used here, before the LAG"));
            if self.table.get(&name).is_none() {
                self.table
                    .insert(Self::new_symbol(&name, VarClass::ModuleLocal, lag.span));
            }
            let Some((prev, what)) = earlier.or(declared).or_else(used) else {
                continue;
            };
            let help = if earlier.is_some() {
                format!(
                    "nocmodl refuses a second `LAG {} BY {}` too; each LAG keeps its own history \
                     under its own name: lag another variable, or by another PARAMETER",
                    lag.var.name, lag.by.name
                )
            } else {
                format!(
                    "nocmodl refuses it too (\"{name} already in use\"): LAG declares `{name}` \
                     itself; do not declare it, and read it only after the LAG"
                )
            };
            self.emit(
                Diagnostic::error("lag-result", format!("`{name}` already in use"))
                    .with_label(lag.span, format!("this LAG stores its result in `{name}`"))
                    .with_label(prev, what)
                    .with_help(help),
            );
        }
    }

    /// `t` declared in a variable block (nocmodl: "multiple uses for same variable", t is the
    /// INDEPENDENT variable), `v` as a STATE or CONSTANT (nocmodl accepts STATE v, but every use of
    /// v still reads the membrane potential and INITIAL sees v = v0; CONSTANT v does not compile).
    fn special_declaration(&mut self, name: &Ident, class: VarClass) {
        let block = match class {
            VarClass::Parameter => "PARAMETER",
            VarClass::Assigned => "ASSIGNED",
            VarClass::State => "STATE",
            _ => "CONSTANT",
        };
        if class == VarClass::State && matches!(name.name.as_str(), "y" | "j") {
            let global = format!("{}0", name.name);
            self.emit(
                Diagnostic::warning(
                    "libm-clash",
                    format!(
                        "NEURON cannot build this file: the STATE's initial-value global `{global}` \
                         collides with the C library function {global}()"
                    ),
                )
                .with_label(name.span, format!("nocmodl declares `double {global}` for this STATE"))
                .with_help(
                    "nrnivmodl fails with \"redeclared as different kind of entity\"; sinew runs it, \
                     but rename the STATE if the file must also work in NEURON",
                ),
            );
        }
        let diag = match (name.name.as_str(), class) {
            ("t", _) => Diagnostic::error(
                "special-declaration",
                format!(
                    "`t` is the time (the INDEPENDENT variable): it cannot be declared in {block}"
                ),
            )
            .with_label(name.span, "declared here")
            .with_help(
                "nocmodl refuses it too (\"multiple uses for same variable\"); use another name",
            ),
            ("v", VarClass::State | VarClass::Constant) => Diagnostic::error(
                "special-declaration",
                format!("`v` is the membrane potential: it cannot be a {block} here"),
            )
            .with_label(name.span, format!("declared as {block} here"))
            .with_help(
                "declare it in ASSIGNED { v (mV) } (or not at all) to read the membrane potential; \
                 for a variable of the mechanism's own, use another name",
            ),
            _ => return,
        };
        self.emit(diag);
    }

    /// A literal too large for a double (`1e999`): nocmodl accepts it and the C++ compiler makes it
    /// infinity, which is almost never meant.
    fn number_overflow(&mut self, n: &Number) {
        if !n.value.is_finite() {
            self.emit(
                Diagnostic::warning(
                    "number-overflow",
                    format!(
                        "`{}` is too large for a double: its value is infinity",
                        n.text
                    ),
                )
                .with_label(n.span, "overflows to infinity")
                .with_help("the largest double is about 1.8e308"),
            );
        }
    }

    /// A FUNCTION or PROCEDURE that calls itself in a statement of its body's top level (not inside
    /// an `if`, a loop body or the right side of `&&`/`||`) recurses on every call: it never returns
    /// and overflows NEURON's stack (nocmodl accepts it; sinew's run stops at its depth limit,
    /// `crate::mech::recursion`).
    fn unconditional_recursion(&mut self, f: &Function) {
        fn call_of<'e>(e: &'e Expr, name: &str) -> Option<&'e Ident> {
            match &e.kind {
                ExprKind::Call { name: n, args } => {
                    if n.name == name {
                        return Some(n);
                    }
                    args.iter().find_map(|a| call_of(a, name))
                }
                ExprKind::Index { index, .. } => call_of(index, name),
                ExprKind::Unary { operand, .. } => call_of(operand, name),
                ExprKind::Binary {
                    op: BinaryOp::And | BinaryOp::Or,
                    lhs,
                    ..
                } => call_of(lhs, name),
                ExprKind::Binary { lhs, rhs, .. } => {
                    call_of(lhs, name).or_else(|| call_of(rhs, name))
                }
                _ => None,
            }
        }
        let name = f.name.name.as_str();
        // a VERBATIM block may `return` before the call: look only at the statements before one
        let before_verbatim =
            (f.body.stmts.iter()).take_while(|st| !matches!(st.kind, StmtKind::Verbatim(_)));
        let call = before_verbatim.into_iter().find_map(|st| match &st.kind {
            StmtKind::Assign { target, value } => target
                .index
                .as_ref()
                .and_then(|i| call_of(i, name))
                .or_else(|| call_of(value, name)),
            StmtKind::Expr(e) => call_of(e, name),
            StmtKind::If { cond, .. } | StmtKind::While { cond, .. } => call_of(cond, name),
            _ => None,
        });
        if let Some(call) = call {
            self.emit(
                Diagnostic::warning(
                    "unconditional-recursion",
                    format!("`{name}` calls itself on every call: it never returns"),
                )
                .with_label(call.span, "this call is always made")
                .with_label(f.name.span, format!("`{name}` defined here"))
                .with_help(
                    "in NEURON the recursion ends only when the stack overflows and the process \
                     aborts (sinew stops the run with an error); put the call inside an `if` that \
                     stops it",
                ),
            );
        }
    }

    fn var_block(&mut self, decls: &[VarDecl], class: VarClass) {
        for d in decls {
            for n in d
                .value
                .iter()
                .chain(d.limits.iter().flat_map(|(a, b)| [a, b]))
            {
                self.number_overflow(n);
            }
            self.special_declaration(&d.name, class);
            self.declaration_form(d, class);
            let array = d.array.as_ref().map(|n| array_size(n.value));
            let value = d.value.as_ref().map(|n| n.value);
            if class == VarClass::Parameter
                && d.name.name == "v"
                && let Some(val) = &d.value
            {
                self.emit(
                    Diagnostic::warning(
                        "special-default",
                        format!(
                            "default {} of PARAMETER v will be ignored and set by NEURON",
                            val.text
                        ),
                    )
                    .with_label(val.span, "ignored"),
                );
            }
            self.declare_var(&d.name, class, array, d.unit.as_ref(), value);
        }
    }

    fn declare_var(
        &mut self,
        name: &Ident,
        class: VarClass,
        array: Option<usize>,
        unit: Option<&Unit>,
        value: Option<f64>,
    ) {
        if let Some(&prev) = self.declared_in_blocks.get(&name.name) {
            self.emit(
                Diagnostic::error(
                    "duplicate",
                    format!("multiple declaration of `{}`", name.name),
                )
                .with_label(name.span, "declared again here")
                .with_label(prev, "first declared here"),
            );
            return;
        }
        self.declared_in_blocks.insert(name.name.clone(), name.span);
        let mut sym = Self::new_symbol(&name.name, class, name.span);
        sym.array = array;
        sym.unit = unit.map(|u| u.text.trim().to_string());
        sym.value = value;
        if let Some(u) = unit
            && let Ok(uv) = self.units.parse(&u.text)
        {
            self.var_units.insert(name.name.clone(), uv);
        }
        if sym.unit.is_none()
            && let Some(sp) = sym.special
        {
            sym.unit = Some(sp.unit().to_string());
        }
        self.table.insert(sym);
    }

    fn declare_callable(&mut self, f: &Function, kind: CallableKind) {
        let class = match kind {
            CallableKind::Function => VarClass::Function,
            CallableKind::Procedure => VarClass::Procedure,
            CallableKind::FunctionTable => VarClass::FunctionTable,
        };
        if let Some(prev) = self.table.get(&f.name.name) {
            let prev_span = prev.span;
            let msg = if prev.class.is_variable() {
                format!("`{}` used as both variable and function", f.name.name)
            } else {
                format!("`{}` is defined more than once", f.name.name)
            };
            self.emit(
                Diagnostic::error("duplicate", msg)
                    .with_label(f.name.span, "defined again here")
                    .with_label(prev_span, "first defined here"),
            );
            return;
        }
        let mut table = None;
        for s in &f.body.stmts {
            if let StmtKind::Table { vars, depend, .. } = &s.kind {
                table = Some(TableInfo {
                    vars: vars.iter().map(|v| v.name.clone()).collect(),
                    depend: depend.iter().map(|v| v.name.clone()).collect(),
                    span: s.span,
                });
                break;
            }
        }
        self.table.callables.push(Callable {
            name: f.name.name.clone(),
            kind,
            params: f.params.iter().map(|p| p.name.name.clone()).collect(),
            param_units: f
                .params
                .iter()
                .map(|p| p.unit.as_ref().map(|u| u.text.trim().to_string()))
                .collect(),
            unit: f.unit.as_ref().map(|u| u.text.trim().to_string()),
            table,
            span: f.name.span,
        });
        let mut sym = Self::new_symbol(&f.name.name, class, f.name.span);
        sym.special = None;
        sym.unit = f.unit.as_ref().map(|u| u.text.trim().to_string());
        if let Some(u) = &f.unit
            && let Ok(uv) = self.units.parse(&u.text)
        {
            self.var_units.insert(f.name.name.clone(), uv);
        }
        self.table.insert(sym);
    }

    fn declare_block(&mut self, b: &NamedBlock, kind: BlockKind) {
        if let Some(prev) = self.table.get(&b.name.name) {
            let prev_span = prev.span;
            self.emit(
                Diagnostic::error(
                    "duplicate",
                    format!("`{}` is defined more than once", b.name.name),
                )
                .with_label(b.name.span, "defined again here")
                .with_label(prev_span, "first defined here")
                .with_help("nocmodl does not merge blocks: give them different names"),
            );
            return;
        }
        let mut sym = Self::new_symbol(&b.name.name, VarClass::Block(kind), b.name.span);
        sym.special = None;
        self.table.insert(sym);
        self.table.blocks.push(SolvableBlock {
            name: b.name.name.clone(),
            kind,
            states: vec![],
            span: b.name.span,
        });
    }

    /// A name mentioned in the NEURON block: the symbol if declared, else a new NeuronOnly one.
    fn neuron_name(&mut self, id: &Ident) -> usize {
        if let Some(&i) = self.table.index.get(&id.name) {
            return i;
        }
        let sym = Self::new_symbol(&id.name, VarClass::NeuronOnly, id.span);
        self.table.insert(sym)
    }

    fn neuron_block(&mut self, stmts: &[NeuronStmt]) {
        let mut ion_spans: HashMap<String, Span> = HashMap::new();
        for st in stmts {
            match &st.kind {
                NeuronStmtKind::Mechanism { kind, name } => {
                    // nocmodl silently keeps the last of several SUFFIX / POINT_PROCESS /
                    // ARTIFICIAL_CELL statements (across NEURON blocks too); one file naming two
                    // mechanisms is almost certainly a mistake, so it is refused here.
                    if let Some(first) = self.table.mechanism.span {
                        let first_name = self.table.mechanism.name.clone();
                        self.emit(
                            Diagnostic::error(
                                "second-mechanism-name",
                                format!(
                                    "second mechanism name `{}`: this file already declares `{first_name}`",
                                    name.name
                                ),
                            )
                            .with_label(name.span, "second name here")
                            .with_label(first, "first named here")
                            .with_help(
                                "keep one SUFFIX, POINT_PROCESS or ARTIFICIAL_CELL per file \
                                 (nocmodl would silently use the last one)",
                            ),
                        );
                        continue;
                    }
                    let m = &mut self.table.mechanism;
                    m.kind = match kind {
                        MechanismKind::Suffix => MechKind::Density,
                        MechanismKind::PointProcess => MechKind::PointProcess,
                        MechanismKind::ArtificialCell => MechKind::ArtificialCell,
                    };
                    m.name = name.name.clone();
                    m.span = Some(name.span);
                    m.suffix = match (kind, name.name.as_str()) {
                        (MechanismKind::Suffix, "nothing") => None,
                        (MechanismKind::Suffix, n) => Some(n.to_string()),
                        _ => None,
                    };
                }
                NeuronStmtKind::UseIon(u) => self.use_ion(u, st.span, &mut ion_spans),
                NeuronStmtKind::Range(names) => {
                    for n in names {
                        let i = self.neuron_name(n);
                        let sym = &self.table.symbols[i];
                        if sym.class.is_callable() {
                            let span = sym.span;
                            self.emit(
                                Diagnostic::error(
                                    "function-as-variable",
                                    format!("`{}` used as both variable and function", n.name),
                                )
                                .with_label(n.span, "RANGE variable")
                                .with_label(span, "defined as a function here"),
                            );
                            continue;
                        }
                        self.table.symbols[i].range = true;
                    }
                }
                NeuronStmtKind::Global(names) => {
                    for n in names {
                        let Some(&i) = self.table.index.get(&n.name) else {
                            self.emit(
                                Diagnostic::error(
                                    "no-declaration",
                                    format!("`{}` does not have a proper declaration", n.name),
                                )
                                .with_label(n.span, "named GLOBAL but never declared")
                                .with_help(format!(
                                    "declare `{}` in PARAMETER or ASSIGNED",
                                    n.name
                                )),
                            );
                            continue;
                        };
                        let sym = &self.table.symbols[i];
                        match sym.class {
                            VarClass::State => {
                                self.emit(
                                    Diagnostic::error("global-state", format!("`{}` is a STATE variable and hence cannot be declared as GLOBAL", n.name))
                                        .with_label(n.span, "GLOBAL here")
                                        .with_label(sym.span, "declared as STATE here"),
                                );
                            }
                            c if c.is_callable() => {
                                let span = sym.span;
                                self.emit(
                                    Diagnostic::error(
                                        "function-as-variable",
                                        format!("`{}` used as both variable and function", n.name),
                                    )
                                    .with_label(n.span, "GLOBAL variable")
                                    .with_label(span, "defined as a function here"),
                                );
                            }
                            _ => self.table.symbols[i].global = true,
                        }
                    }
                }
                NeuronStmtKind::NonspecificCurrent(names)
                | NeuronStmtKind::ElectrodeCurrent(names) => {
                    let kind = if matches!(st.kind, NeuronStmtKind::NonspecificCurrent(_)) {
                        CurrentKind::Nonspecific
                    } else {
                        CurrentKind::Electrode
                    };
                    for n in names {
                        let i = self.neuron_name(n);
                        self.table.symbols[i].current = Some(kind);
                        if self.table.symbols[i].class == VarClass::NeuronOnly {
                            self.emit(
                                Diagnostic::warning("undeclared-current", format!("current `{}` is not declared in ASSIGNED", n.name))
                                    .with_label(n.span, "declared only here")
                                    .with_help(format!("add `{} (mA/cm2)` (or `(nA)` for a point process) to the ASSIGNED block", n.name)),
                            );
                        }
                    }
                }
                NeuronStmtKind::Pointer(names) | NeuronStmtKind::BbcorePointer(names) => {
                    let kind = if matches!(st.kind, NeuronStmtKind::Pointer(_)) {
                        PointerKind::Pointer
                    } else {
                        PointerKind::BbcorePointer
                    };
                    for n in names {
                        let i = self.neuron_name(n);
                        self.table.symbols[i].pointer = Some(kind);
                        if self.table.symbols[i].class == VarClass::NeuronOnly {
                            let kw = if kind == PointerKind::Pointer {
                                "POINTER"
                            } else {
                                "BBCOREPOINTER"
                            };
                            self.emit(
                                Diagnostic::error(
                                    "no-declaration",
                                    format!("`{}` does not have a proper declaration", n.name),
                                )
                                .with_label(n.span, format!("{kw} named here but not declared"))
                                .with_help(format!("add `{}` to the ASSIGNED block", n.name)),
                            );
                        }
                    }
                }
                NeuronStmtKind::Random(names) => {
                    for n in names {
                        let i = self.neuron_name(n);
                        self.table.symbols[i].pointer = Some(PointerKind::Random);
                    }
                }
                NeuronStmtKind::External(names) => {
                    for n in names {
                        let i = self.neuron_name(n);
                        self.table.symbols[i].external = true;
                    }
                }
                NeuronStmtKind::ThreadSafe(_) => self.table.mechanism.threadsafe = true,
                NeuronStmtKind::Represents(_) => {}
            }
        }
    }

    fn use_ion(&mut self, u: &UseIon, span: Span, seen: &mut HashMap<String, Span>) {
        let ion_name = u.ion.name.clone();
        if let Some(&prev) = seen.get(&ion_name) {
            self.emit(
                Diagnostic::error("duplicate-useion", format!("USEION {ion_name} appears twice"))
                    .with_label(span, "second USEION")
                    .with_label(prev, "first USEION")
                    .with_help("nocmodl does not merge them (\"merging of neuron models not supported\"): list READ and WRITE in one statement"),
            );
            return;
        }
        seen.insert(ion_name.clone(), span);
        if u.read.is_empty() && u.write.is_empty() && u.valence.is_none() {
            self.emit(
                Diagnostic::error(
                    "useion-syntax",
                    format!("USEION {ion_name} reads and writes nothing"),
                )
                .with_label(span, "expected READ or WRITE")
                .with_help(format!(
                    "the syntax is `USEION {ion_name} READ list WRITE list [VALENCE z]`"
                )),
            );
        }
        let valence = u
            .valence
            .as_ref()
            .map(|n| n.value)
            .or_else(|| default_valence(&ion_name));
        if valence.is_none() {
            self.emit(
                Diagnostic::warning("ion-valence", format!("ion `{ion_name}` has no VALENCE"))
                    .with_label(u.ion.span, "NEURON knows the valence only of na, k and ca")
                    .with_help(format!("add `VALENCE z` to this USEION unless another mechanism declares {ion_name}'s valence")),
            );
        }
        let index = self.table.ions.len();
        self.table.ions.push(Ion {
            name: ion_name.clone(),
            span: u.ion.span,
            read: u.read.iter().map(|i| i.name.clone()).collect(),
            write: u.write.iter().map(|i| i.name.clone()).collect(),
            valence,
            valence_explicit: u.valence.is_some(),
        });
        for (names, write) in [(&u.read, false), (&u.write, true)] {
            for n in names {
                let Some(kind) = ion_var_kind(&ion_name, &n.name) else {
                    self.emit(
                        Diagnostic::error("ion-variable", format!("`{}` is not a valid ionic variable for {ion_name}", n.name))
                            .with_label(n.span, "not an ion variable")
                            .with_help(format!(
                                "the variables of {ion_name} are i{ion_name}, {ion_name}i, {ion_name}o and e{ion_name}"
                            )),
                    );
                    continue;
                };
                let i = self.neuron_name(n);
                if self.table.symbols[i].class == VarClass::Constant {
                    // NEURON supplies the ion's value per instance; nocmodl refuses a CONSTANT for it.
                    let declared = self.table.symbols[i].span;
                    self.emit(
                        Diagnostic::error(
                            "ion-constant",
                            format!(
                                "`{}` used in USEION statement can not be re-declared in a CONSTANT block",
                                n.name
                            ),
                        )
                        .with_label(declared, "declared as CONSTANT here")
                        .with_label(n.span, format!("named in USEION {ion_name}"))
                        .with_help(format!(
                            "declare `{}` in ASSIGNED (or PARAMETER for a default value), or drop it from USEION",
                            n.name
                        )),
                    );
                }
                let sym = &mut self.table.symbols[i];
                let iv = sym.ion.get_or_insert(IonVar {
                    ion: index,
                    kind,
                    read: false,
                    write: false,
                });
                if write {
                    iv.write = true;
                } else {
                    iv.read = true;
                }
                if write && kind == IonVarKind::Current {
                    sym.current = Some(CurrentKind::Ion);
                }
                if sym.class == VarClass::NeuronOnly && sym.unit.is_none() {
                    sym.unit = Some(
                        match kind {
                            IonVarKind::Current => "mA/cm2",
                            IonVarKind::Inside | IonVarKind::Outside => "mM",
                            IonVarKind::Reversal => "mV",
                        }
                        .to_string(),
                    );
                }
            }
        }
    }

    fn visibilities(&mut self) {
        for s in &mut self.table.symbols {
            s.visibility = match s.class {
                VarClass::State => Visibility::Range,
                VarClass::Parameter if s.special.is_some() || s.ion.is_some() => Visibility::None,
                VarClass::Assigned
                    if s.special.is_some() || s.ion.is_some() || s.pointer.is_some() =>
                {
                    Visibility::None
                }
                VarClass::Parameter => {
                    if s.range {
                        Visibility::Range
                    } else {
                        Visibility::Global
                    }
                }
                VarClass::Assigned => {
                    if s.range {
                        Visibility::Range
                    } else if s.global {
                        Visibility::Global
                    } else {
                        Visibility::Hidden
                    }
                }
                VarClass::Constant | VarClass::UnitConstant | VarClass::ModuleLocal => {
                    Visibility::Constant
                }
                _ => Visibility::None,
            };
        }
        // RANGE of a name declared nowhere: nocmodl accepts it silently.
        let undeclared: Vec<(String, Span)> = self
            .table
            .symbols
            .iter()
            .filter(|s| {
                s.class == VarClass::NeuronOnly
                    && s.range
                    && s.ion.is_none()
                    && s.pointer.is_none()
                    && s.current.is_none()
                    && !s.external
            })
            .map(|s| (s.name.clone(), s.span))
            .collect();
        for (name, span) in undeclared {
            self.emit(
                Diagnostic::warning(
                    "range-undeclared",
                    format!("RANGE variable `{name}` is never declared"),
                )
                .with_label(span, "named RANGE here")
                .with_help(format!("declare `{name}` in PARAMETER or ASSIGNED")),
            );
        }
    }

    // ---------------------------------------------------------------- bodies

    fn bodies(&mut self) {
        let items = self.items.clone();
        let mut bw = body::BodyWalker::new(self);
        for item in &items {
            bw.item(item);
        }
        bw.finish();
    }

    fn finish(self) -> Checked {
        let mut diagnostics = self.diags;
        // Stable order: by file and position of the primary label, errors kept in emission order otherwise.
        diagnostics.sort_by_key(|d| {
            d.primary_span()
                .map(|s| (s.file.0, s.start))
                .unwrap_or((u32::MAX, 0))
        });
        let _ = self.sources;
        Checked {
            symbols: self.table,
            diagnostics,
        }
    }
}

fn trim_span(sources: &SourceMap, span: Span) -> Span {
    let Some(file) = sources.files().get(span.file.0 as usize) else {
        return span;
    };
    let text = file.text.as_bytes();
    let mut end = (span.end as usize).min(text.len());
    let start = (span.start as usize).min(end);
    while end > start && text[end - 1].is_ascii_whitespace() {
        end -= 1;
    }
    Span {
        end: end as u32,
        ..span
    }
}

/// Where the NEURON block names `name` (RANGE, GLOBAL, USEION, POINTER, …), if it does.
fn neuron_block_mention(items: &[&Item], name: &str) -> Option<Span> {
    for item in items {
        let ItemKind::Neuron(stmts) = &item.kind else {
            continue;
        };
        for s in stmts {
            let names: Vec<&Ident> = match &s.kind {
                NeuronStmtKind::Mechanism { name, .. } => vec![name],
                NeuronStmtKind::UseIon(u) => u.read.iter().chain(&u.write).collect(),
                NeuronStmtKind::Range(l)
                | NeuronStmtKind::Global(l)
                | NeuronStmtKind::NonspecificCurrent(l)
                | NeuronStmtKind::ElectrodeCurrent(l)
                | NeuronStmtKind::Pointer(l)
                | NeuronStmtKind::BbcorePointer(l)
                | NeuronStmtKind::External(l)
                | NeuronStmtKind::ThreadSafe(l)
                | NeuronStmtKind::Random(l) => l.iter().collect(),
                NeuronStmtKind::Represents(_) => vec![],
            };
            if let Some(id) = names.iter().find(|id| id.name == name) {
                return Some(id.span);
            }
        }
    }
    None
}

/// The first mention of `name` in a statement before `lag` (in an earlier block, or earlier in
/// the same block): nocmodl meets that name before the LAG and so cannot declare it there.
fn mention_before(items: &[&Item], lag: &LagStmt, name: &str) -> Option<Span> {
    for (i, item) in items.iter().enumerate().take(lag.item + 1) {
        let Some(body) = item.body() else { continue };
        let mut found = None;
        visit_stmts(body, &mut |s| {
            if found.is_some() || (i == lag.item && s.span.start >= lag.span.start) {
                return;
            }
            visit_stmt_names(s, &mut |id| {
                if found.is_none() && id.name == name {
                    found = Some(id.span);
                }
            });
        });
        if found.is_some() {
            return found;
        }
    }
    None
}

fn array_size(v: f64) -> usize {
    if (0.0..1e9).contains(&v) {
        v as usize
    } else {
        0
    }
}

fn nr_head_span(item: Span, _nr: &NetReceive) -> Span {
    // The NET_RECEIVE keyword and its parameter list: the item's first line at most.
    Span {
        end: item.end.min(item.start + 11),
        ..item
    }
}

fn item_has_verbatim(item: &Item) -> bool {
    fn block(b: &Block) -> bool {
        b.stmts.iter().any(stmt)
    }
    fn stmt(s: &Stmt) -> bool {
        match &s.kind {
            StmtKind::Verbatim(_) => true,
            StmtKind::If {
                then, otherwise, ..
            } => block(then) || otherwise.as_ref().is_some_and(block),
            StmtKind::While { body, .. }
            | StmtKind::From { body, .. }
            | StmtKind::ForNetcons { body, .. }
            | StmtKind::Initial(body)
            | StmtKind::Block(body) => block(body),
            StmtKind::Solve {
                if_error: Some(b), ..
            } => block(b),
            StmtKind::Protect(s) => stmt(s),
            _ => false,
        }
    }
    item_blocks(item).into_iter().any(block)
}

/// The statement blocks of an item.
fn item_blocks(item: &Item) -> Vec<&Block> {
    match &item.kind {
        ItemKind::Initial(b) | ItemKind::Constructor(b) | ItemKind::Destructor(b) => vec![b],
        ItemKind::Breakpoint { body, .. } => vec![body],
        ItemKind::Derivative(b)
        | ItemKind::Kinetic(b)
        | ItemKind::Linear(b)
        | ItemKind::NonLinear(b)
        | ItemKind::Discrete(b) => vec![&b.body],
        ItemKind::Function(f) | ItemKind::Procedure(f) => vec![&f.body],
        ItemKind::NetReceive(nr) => vec![&nr.body],
        ItemKind::Before { body, .. } | ItemKind::After { body, .. } => vec![body],
        _ => vec![],
    }
}

fn verbatim_span(item: &Item) -> Option<Span> {
    fn block(b: &Block) -> Option<Span> {
        b.stmts.iter().find_map(stmt)
    }
    fn stmt(s: &Stmt) -> Option<Span> {
        match &s.kind {
            StmtKind::Verbatim(_) => Some(s.span),
            StmtKind::If {
                then, otherwise, ..
            } => block(then).or_else(|| otherwise.as_ref().and_then(block)),
            StmtKind::While { body, .. }
            | StmtKind::From { body, .. }
            | StmtKind::ForNetcons { body, .. }
            | StmtKind::Initial(body)
            | StmtKind::Block(body) => block(body),
            StmtKind::Protect(s) => stmt(s),
            _ => None,
        }
    }
    match &item.kind {
        ItemKind::Verbatim(_) => Some(Span {
            end: item.span.end.min(item.span.start + 8),
            ..item.span
        }),
        _ => item_blocks(item).into_iter().find_map(block).map(|s| Span {
            end: s.end.min(s.start + 8),
            ..s
        }),
    }
}

/// Names known in every block without declaration, for suggestions and resolution.
fn is_known_variable(name: &str) -> bool {
    Special::from_name(name).is_some() || BUILTIN_VARIABLES.contains(&name)
}

fn is_known_function(name: &str) -> bool {
    BUILTIN_FUNCTIONS.contains(&name) || C_MATH_FUNCTIONS.contains(&name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ion_vars() {
        assert_eq!(ion_var_kind("na", "ina"), Some(IonVarKind::Current));
        assert_eq!(ion_var_kind("na", "nai"), Some(IonVarKind::Inside));
        assert_eq!(ion_var_kind("ca", "cao"), Some(IonVarKind::Outside));
        assert_eq!(ion_var_kind("k", "ek"), Some(IonVarKind::Reversal));
        assert_eq!(ion_var_kind("ca", "ina"), None);
        assert_eq!(ion_var_kind("ca", "dica_dv"), None);
    }
}
