//! The NMODL abstract syntax tree. Every node carries a [`Span`]; nothing here is resolved yet
//! (names are plain identifiers; `check` builds the symbol table).
//!
//! The tree keeps what a printer needs to write the file back (number literals as written, units as
//! written, COMMENT and VERBATIM text) but not layout: comments after `:` are dropped, parentheses are
//! implied by the tree's shape.

use super::source::Span;
use serde::Serialize;

/// A parsed .mod file, after INCLUDE and DEFINE have been resolved (included items keep the spans of
/// the file they came from).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Module {
    pub items: Vec<Item>,
}

impl Module {
    /// The items with every INCLUDE replaced by the included items (recursively), in source order.
    pub fn flat_items(&self) -> Vec<&Item> {
        fn walk<'a>(items: &'a [Item], out: &mut Vec<&'a Item>) {
            for item in items {
                match &item.kind {
                    ItemKind::Include { items, .. } => walk(items, out),
                    _ => out.push(item),
                }
            }
        }
        let mut out = Vec::new();
        walk(&self.items, &mut out);
        out
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// A number literal: its value and its text as written (so the printer reproduces `.12` as `.12`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Number {
    pub value: f64,
    pub text: String,
    pub span: Span,
}

/// A unit as written between parentheses, without them: `mV`, `S/cm2`, `1/ms`, `1`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Unit {
    pub text: String,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Item {
    pub kind: ItemKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum ItemKind {
    Title(String),
    /// `COMMENT … ENDCOMMENT`, the text between the keywords.
    Comment(String),
    /// `VERBATIM … ENDVERBATIM`, raw C kept as opaque text.
    Verbatim(String),
    Neuron(Vec<NeuronStmt>),
    Units(Vec<UnitDef>),
    Constant(Vec<ConstantDecl>),
    Parameter(Vec<VarDecl>),
    Assigned(Vec<VarDecl>),
    State(Vec<VarDecl>),
    Independent(Vec<IndependentDecl>),
    Initial(Block),
    /// `BREAKPOINT` (or its old synonym `EQUATION`, remembered for printing).
    Breakpoint {
        body: Block,
        equation_keyword: bool,
    },
    Derivative(NamedBlock),
    Kinetic(NamedBlock),
    Linear(NamedBlock),
    NonLinear(NamedBlock),
    Discrete(NamedBlock),
    Function(Function),
    Procedure(Function),
    FunctionTable(FunctionTable),
    NetReceive(NetReceive),
    /// `BEFORE INITIAL|BREAKPOINT|STEP { }`.
    Before {
        when: Ident,
        body: Block,
    },
    /// `AFTER INITIAL|SOLVE { }`.
    After {
        when: Ident,
        body: Block,
    },
    Constructor(Block),
    Destructor(Block),
    /// An INCLUDE that was resolved: the file name as written, and the included file's items. The items
    /// are *not* also spliced into the module: consumers flatten `Include` themselves (see
    /// [`Module::flat_items`]); the printer writes the INCLUDE line back, not the contents.
    Include {
        file: String,
        items: Vec<Item>,
    },
    /// `DEFINE NAME value`; uses of NAME are already substituted by the parser.
    Define {
        name: Ident,
        value: Number,
    },
    UnitsOn,
    UnitsOff,
    /// `LOCAL a, b` at top level (outside any block): variables shared by the file's blocks, e.g.
    /// NEURON's own capump.mod.
    Local(Vec<LocalDecl>),
}

/// A block with a name and an optional `SOLVEFOR` list: DERIVATIVE, KINETIC, LINEAR, NONLINEAR, DISCRETE.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NamedBlock {
    pub name: Ident,
    pub solvefor: Vec<Ident>,
    pub body: Block,
}

/// FUNCTION or PROCEDURE.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Function {
    pub name: Ident,
    pub params: Vec<Param>,
    /// The FUNCTION's result unit, `FUNCTION f(x) (mV)`.
    pub unit: Option<Unit>,
    pub body: Block,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Param {
    pub name: Ident,
    pub unit: Option<Unit>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FunctionTable {
    pub name: Ident,
    pub params: Vec<Param>,
    pub unit: Option<Unit>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NetReceive {
    pub params: Vec<Param>,
    pub body: Block,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NeuronStmt {
    pub kind: NeuronStmtKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum MechanismKind {
    Suffix,
    PointProcess,
    ArtificialCell,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum NeuronStmtKind {
    /// SUFFIX, POINT_PROCESS or ARTIFICIAL_CELL and the name.
    Mechanism {
        kind: MechanismKind,
        name: Ident,
    },
    UseIon(UseIon),
    Range(Vec<Ident>),
    Global(Vec<Ident>),
    NonspecificCurrent(Vec<Ident>),
    ElectrodeCurrent(Vec<Ident>),
    Pointer(Vec<Ident>),
    BbcorePointer(Vec<Ident>),
    External(Vec<Ident>),
    /// `THREADSAFE` with its optional list of GLOBALs.
    ThreadSafe(Vec<Ident>),
    Random(Vec<Ident>),
    /// `REPRESENTS ontology_id` at NEURON-block level.
    Represents(String),
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UseIon {
    pub ion: Ident,
    pub read: Vec<Ident>,
    pub write: Vec<Ident>,
    /// `VALENCE z` (or its synonym `CHARGE z`).
    pub valence: Option<Number>,
    pub represents: Option<String>,
}

/// One line of the UNITS block.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum UnitDef {
    /// `(mV) = (millivolt)`.
    Alias {
        name: Unit,
        definition: Unit,
        span: Span,
    },
    /// `FARADAY = (faraday) (coulomb)`: a named constant whose value comes from the unit library.
    Constant {
        name: Ident,
        value: Unit,
        unit: Unit,
        span: Span,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConstantDecl {
    pub name: Ident,
    pub value: Number,
    pub unit: Option<Unit>,
    pub span: Span,
}

/// A declaration in PARAMETER, ASSIGNED or STATE: `gnabar = .12 (S/cm2) <0, 1e9>`, `x[3] (mM)`,
/// `cai (mM) <1e-6>` (a STATE's absolute tolerance), `v (mV)`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VarDecl {
    pub name: Ident,
    pub array: Option<Number>,
    pub value: Option<Number>,
    pub unit: Option<Unit>,
    /// `<lo, hi>` limits (a GUI hint only).
    pub limits: Option<(Number, Number)>,
    /// STATE `FROM lo TO hi` (accepted, ignored by NEURON).
    pub from_to: Option<(Number, Number)>,
    /// STATE `START value`.
    pub start: Option<Number>,
    /// STATE `<tol>`: absolute tolerance for CVODE.
    pub abstol: Option<Number>,
    pub span: Span,
}

/// `INDEPENDENT { t FROM 0 TO 1 WITH 1 (ms) }`, accepted and ignored.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IndependentDecl {
    pub name: Ident,
    pub from: Number,
    pub to: Number,
    pub with: Number,
    pub start: Option<Number>,
    pub unit: Option<Unit>,
    pub sweep: bool,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Block {
    pub stmts: Vec<Stmt>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stmt {
    pub kind: StmtKind,
    pub span: Span,
}

/// The place an assignment writes: `x` or `x[i]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Target {
    pub name: Ident,
    pub index: Option<Expr>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LocalDecl {
    pub name: Ident,
    pub array: Option<Number>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum SolveKind {
    Method(Ident),
    SteadyState(Ident),
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum ReactionOp {
    /// `<->`
    Reversible,
    /// `->`
    Forward,
    /// `<<`
    Flux,
}

/// A term of a reaction: `2 A`, `ca[i]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReactTerm {
    pub coefficient: Option<Number>,
    pub name: Ident,
    pub index: Option<Expr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum StmtKind {
    Local(Vec<LocalDecl>),
    Assign {
        target: Target,
        value: Expr,
    },
    /// `x' = rhs` (order 1) or `x'' = rhs` (order 2).
    Derivative {
        state: Target,
        order: u8,
        value: Expr,
    },
    /// A call used as a statement: `rates(v)`, `net_send(0, 1)`.
    Expr(Expr),
    /// `SOLVE name [METHOD m | STEADYSTATE m] [IFERROR { }]`.
    Solve {
        block: Ident,
        kind: Option<SolveKind>,
        if_error: Option<Block>,
    },
    If {
        cond: Expr,
        then: Block,
        otherwise: Option<Block>,
    },
    While {
        cond: Expr,
        body: Block,
    },
    /// `FROM i = lo TO hi [BY step] { }`.
    From {
        var: Ident,
        lo: Expr,
        hi: Expr,
        by: Option<Expr>,
        body: Block,
    },
    /// `~ lhs <-> rhs (kf, kb)`, `~ lhs -> rhs (kf)`, `~ A << (flux)`.
    Reaction {
        lhs: Vec<ReactTerm>,
        op: ReactionOp,
        rhs: Vec<ReactTerm>,
        rates: Vec<Expr>,
    },
    /// `~ lhs = rhs` in LINEAR / NONLINEAR blocks.
    Equation {
        lhs: Expr,
        rhs: Expr,
    },
    /// `CONSERVE A + B + C = total`.
    Conserve {
        lhs: Vec<ReactTerm>,
        rhs: Expr,
    },
    /// `COMPARTMENT [i, ] volume { states }`.
    Compartment {
        index: Option<Ident>,
        volume: Expr,
        states: Vec<Ident>,
    },
    /// `LONGITUDINAL_DIFFUSION [i, ] flux { states }`.
    LongitudinalDiffusion {
        index: Option<Ident>,
        flux: Expr,
        states: Vec<Ident>,
    },
    /// `TABLE vars DEPEND deps FROM lo TO hi WITH n`.
    Table {
        vars: Vec<Ident>,
        depend: Vec<Ident>,
        from: Expr,
        to: Expr,
        with: Expr,
    },
    /// `LAG x BY tau`.
    Lag {
        var: Ident,
        by: Ident,
    },
    /// `WATCH (cond) flag, …`.
    Watch(Vec<(Expr, Expr)>),
    ForNetcons {
        params: Vec<Param>,
        body: Block,
    },
    /// `INITIAL { }` inside NET_RECEIVE.
    Initial(Block),
    Protect(Box<Stmt>),
    MutexLock,
    MutexUnlock,
    /// `CONDUCTANCE g [USEION ion]`.
    Conductance {
        name: Ident,
        ion: Option<Ident>,
    },
    Verbatim(String),
    Comment(String),
    /// A nested `{ … }`.
    Block(Block),
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum UnaryOp {
    Neg,
    Not,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum BinaryOp {
    Or,
    And,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum ExprKind {
    /// A literal, with the unit written after it if any: `3 (mm)`.
    Number {
        value: Number,
        unit: Option<Unit>,
    },
    Name(Ident),
    Index {
        name: Ident,
        index: Box<Expr>,
    },
    Call {
        name: Ident,
        args: Vec<Expr>,
    },
    Unary {
        op: UnaryOp,
        operand: Box<Expr>,
    },
    Binary {
        op: BinaryOp,
        lhs: Box<Expr>,
        rhs: Box<Expr>,
    },
    /// A string literal, only as a call argument: `printf("v = %g\n", v)`. The text between the quotes
    /// as written (escapes not interpreted).
    String(String),
}

impl BinaryOp {
    /// Binding strength, loosest first: `||` < `&&` < comparisons < `+ -` < `* /` < unary < `^`.
    pub fn precedence(self) -> u8 {
        use BinaryOp::*;
        match self {
            Or => 1,
            And => 2,
            Lt | Le | Gt | Ge | Eq | Ne => 3,
            Add | Sub => 4,
            Mul | Div => 5,
            Pow => 7,
        }
    }

    pub fn symbol(self) -> &'static str {
        use BinaryOp::*;
        match self {
            Or => "||",
            And => "&&",
            Lt => "<",
            Le => "<=",
            Gt => ">",
            Ge => ">=",
            Eq => "==",
            Ne => "!=",
            Add => "+",
            Sub => "-",
            Mul => "*",
            Div => "/",
            Pow => "^",
        }
    }
}

/// Precedence of unary `-` and `!`: tighter than `*`, looser than `^` (so `-x^2` is `-(x^2)`).
pub const UNARY_PRECEDENCE: u8 = 6;

impl Item {
    /// The statements of a block item (INITIAL, BREAKPOINT, the named blocks, FUNCTION, PROCEDURE,
    /// NET_RECEIVE, BEFORE/AFTER, CONSTRUCTOR/DESTRUCTOR); `None` for declarations.
    pub fn body(&self) -> Option<&Block> {
        match &self.kind {
            ItemKind::Initial(b)
            | ItemKind::Breakpoint { body: b, .. }
            | ItemKind::Before { body: b, .. }
            | ItemKind::After { body: b, .. }
            | ItemKind::Constructor(b)
            | ItemKind::Destructor(b) => Some(b),
            ItemKind::Derivative(nb)
            | ItemKind::Kinetic(nb)
            | ItemKind::Linear(nb)
            | ItemKind::NonLinear(nb)
            | ItemKind::Discrete(nb) => Some(&nb.body),
            ItemKind::Function(f) | ItemKind::Procedure(f) => Some(&f.body),
            ItemKind::NetReceive(n) => Some(&n.body),
            _ => None,
        }
    }
}

/// Calls `f` on every statement of `b`, nested ones included (IF/ELSE, WHILE, FROM, `{ }`,
/// FOR_NETCONS, NET_RECEIVE's INITIAL, PROTECT, a SOLVE's IFERROR block), in source order.
pub fn visit_stmts<'a>(b: &'a Block, f: &mut dyn FnMut(&'a Stmt)) {
    for s in &b.stmts {
        visit_stmt(s, f);
    }
}

fn visit_stmt<'a>(s: &'a Stmt, f: &mut dyn FnMut(&'a Stmt)) {
    f(s);
    match &s.kind {
        StmtKind::If {
            then, otherwise, ..
        } => {
            visit_stmts(then, f);
            if let Some(o) = otherwise {
                visit_stmts(o, f);
            }
        }
        StmtKind::Block(b)
        | StmtKind::While { body: b, .. }
        | StmtKind::From { body: b, .. }
        | StmtKind::ForNetcons { body: b, .. }
        | StmtKind::Initial(b)
        | StmtKind::Solve {
            if_error: Some(b), ..
        } => visit_stmts(b, f),
        StmtKind::Protect(inner) => visit_stmt(inner, f),
        _ => {}
    }
}

/// One `LAG var BY by` statement of the file.
#[derive(Clone, Copy, Debug)]
pub struct LagStmt<'a> {
    pub var: &'a Ident,
    pub by: &'a Ident,
    /// The whole statement.
    pub span: Span,
    /// Index of the item holding it in the item list given to [`lag_stmts`].
    pub item: usize,
}

impl LagStmt<'_> {
    /// NEURON's name for its result, `lag_<var>_<by>`.
    pub fn result_name(&self) -> String {
        lag_result_name(&self.var.name, &self.by.name)
    }
}

/// NEURON's name for the result of `LAG var BY by`.
pub fn lag_result_name(var: &str, by: &str) -> String {
    format!("lag_{var}_{by}")
}

/// Every LAG statement in the block items, in source order. The checker and the lowering both
/// find them here, so they agree on which blocks count.
pub fn lag_stmts<'a>(items: &[&'a Item]) -> Vec<LagStmt<'a>> {
    let mut out = vec![];
    for (i, item) in items.iter().enumerate() {
        let Some(body) = item.body() else { continue };
        visit_stmts(body, &mut |s| {
            if let StmtKind::Lag { var, by } = &s.kind {
                out.push(LagStmt {
                    var,
                    by,
                    span: s.span,
                    item: i,
                });
            }
        });
    }
    out
}

/// Calls `f` on the names a statement itself mentions (declares, reads, writes or calls), not those
/// of the statements nested in it (see [`visit_stmts`] for those).
pub fn visit_stmt_names<'a>(s: &'a Stmt, f: &mut dyn FnMut(&'a Ident)) {
    fn terms<'a>(ts: &'a [ReactTerm], f: &mut dyn FnMut(&'a Ident)) {
        for t in ts {
            f(&t.name);
            if let Some(i) = &t.index {
                visit_expr_names(i, f);
            }
        }
    }
    let target = |t: &'a Target, f: &mut dyn FnMut(&'a Ident)| {
        f(&t.name);
        if let Some(i) = &t.index {
            visit_expr_names(i, f);
        }
    };
    match &s.kind {
        StmtKind::Local(decls) => decls.iter().for_each(|d| f(&d.name)),
        StmtKind::Assign { target: t, value }
        | StmtKind::Derivative {
            state: t, value, ..
        } => {
            target(t, f);
            visit_expr_names(value, f);
        }
        StmtKind::Expr(e) | StmtKind::If { cond: e, .. } | StmtKind::While { cond: e, .. } => {
            visit_expr_names(e, f)
        }
        StmtKind::Solve { block, .. } => f(block),
        StmtKind::From {
            var, lo, hi, by, ..
        } => {
            f(var);
            visit_expr_names(lo, f);
            visit_expr_names(hi, f);
            if let Some(b) = by {
                visit_expr_names(b, f);
            }
        }
        StmtKind::Reaction {
            lhs, rhs, rates, ..
        } => {
            terms(lhs, f);
            terms(rhs, f);
            rates.iter().for_each(|e| visit_expr_names(e, f));
        }
        StmtKind::Equation { lhs, rhs } => {
            visit_expr_names(lhs, f);
            visit_expr_names(rhs, f);
        }
        StmtKind::Conserve { lhs, rhs } => {
            terms(lhs, f);
            visit_expr_names(rhs, f);
        }
        StmtKind::Compartment {
            index,
            volume: e,
            states,
        }
        | StmtKind::LongitudinalDiffusion {
            index,
            flux: e,
            states,
        } => {
            if let Some(i) = index {
                f(i);
            }
            visit_expr_names(e, f);
            states.iter().for_each(&mut *f);
        }
        StmtKind::Table {
            vars,
            depend,
            from,
            to,
            with,
        } => {
            vars.iter().chain(depend).for_each(&mut *f);
            for e in [from, to, with] {
                visit_expr_names(e, f);
            }
        }
        StmtKind::Lag { var, by } => {
            f(var);
            f(by);
        }
        StmtKind::Watch(list) => {
            for (c, flag) in list {
                visit_expr_names(c, f);
                visit_expr_names(flag, f);
            }
        }
        StmtKind::ForNetcons { params, .. } => params.iter().for_each(|p| f(&p.name)),
        StmtKind::Conductance { name, ion } => {
            f(name);
            if let Some(i) = ion {
                f(i);
            }
        }
        StmtKind::Initial(_)
        | StmtKind::Protect(_)
        | StmtKind::MutexLock
        | StmtKind::MutexUnlock
        | StmtKind::Verbatim(_)
        | StmtKind::Comment(_)
        | StmtKind::Block(_) => {}
    }
}

/// Calls `f` on every name in an expression (variables, array names, called functions).
pub fn visit_expr_names<'a>(e: &'a Expr, f: &mut dyn FnMut(&'a Ident)) {
    match &e.kind {
        ExprKind::Name(n) => f(n),
        ExprKind::Index { name, index } => {
            f(name);
            visit_expr_names(index, f);
        }
        ExprKind::Call { name, args } => {
            f(name);
            args.iter().for_each(|a| visit_expr_names(a, f));
        }
        ExprKind::Unary { operand, .. } => visit_expr_names(operand, f),
        ExprKind::Binary { lhs, rhs, .. } => {
            visit_expr_names(lhs, f);
            visit_expr_names(rhs, f);
        }
        ExprKind::Number { .. } | ExprKind::String(_) => {}
    }
}
