//! The second pass of `check`: statements and expressions, with locals in scope.

use super::*;

/// The kind of block a statement is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ctx {
    Initial,
    Breakpoint,
    Derivative,
    Kinetic,
    Linear,
    NonLinear,
    Discrete,
    Function,
    Procedure,
    NetReceive,
    NetReceiveInitial,
    Other,
}

/// The unit of an expression, for `--units`.
#[derive(Clone, Copy, Debug)]
enum U {
    /// Something whose unit is not known: no check.
    Unknown,
    /// A plain number: dimensionless when multiplied, compatible with anything when added.
    Num,
    Known(UnitValue),
}

#[derive(Clone, Debug)]
struct Local {
    array: Option<usize>,
}

pub(super) struct BodyWalker<'c, 'a> {
    cx: &'c mut Checker<'a>,
    scopes: Vec<HashMap<String, Local>>,
    ctx: Ctx,
    /// The FUNCTION/PROCEDURE being walked: name and number of parameters.
    func: Option<(String, usize)>,
    /// Derivative equations seen in the current DERIVATIVE block.
    derivatives: usize,
    /// States of the current solvable block.
    block_states: Vec<String>,
    /// Names already reported undefined (one report per name).
    reported: HashSet<String>,
    /// The span of the first integrating SOLVE in the current BREAKPOINT.
    first_solve: Option<Span>,
    /// Set while resolving names whose array-ness is implicit (COMPARTMENT lists).
    no_array_check: bool,
}

impl<'c, 'a> BodyWalker<'c, 'a> {
    pub(super) fn new(cx: &'c mut Checker<'a>) -> BodyWalker<'c, 'a> {
        BodyWalker {
            cx,
            scopes: vec![],
            ctx: Ctx::Other,
            func: None,
            derivatives: 0,
            block_states: vec![],
            reported: HashSet::new(),
            first_solve: None,
            no_array_check: false,
        }
    }

    pub(super) fn item(&mut self, item: &Item) {
        self.scopes.clear();
        self.func = None;
        match &item.kind {
            ItemKind::Initial(b) => self.top(Ctx::Initial, b),
            ItemKind::Breakpoint { body, .. } => {
                self.first_solve = None;
                self.top(Ctx::Breakpoint, body);
            }
            ItemKind::Derivative(b) => {
                self.derivatives = 0;
                self.block_states.clear();
                self.top(Ctx::Derivative, &b.body);
                if self.derivatives == 0 {
                    self.cx.emit(
                        Diagnostic::error("no-derivative", "No derivative equations in DERIVATIVE block")
                            .with_label(b.name.span, "this DERIVATIVE block has no `x' = …` equation")
                            .with_help("write the ODEs as `x' = …` (a STATE's derivative), or make the block a PROCEDURE"),
                    );
                }
                self.save_states(&b.name.name);
            }
            ItemKind::Kinetic(b) => {
                self.block_states.clear();
                self.top(Ctx::Kinetic, &b.body);
                self.save_states(&b.name.name);
            }
            ItemKind::Linear(b) => self.top(Ctx::Linear, &b.body),
            ItemKind::NonLinear(b) => self.top(Ctx::NonLinear, &b.body),
            ItemKind::Discrete(b) => self.top(Ctx::Discrete, &b.body),
            ItemKind::Function(f) | ItemKind::Procedure(f) => {
                let ctx = if matches!(item.kind, ItemKind::Function(_)) {
                    Ctx::Function
                } else {
                    Ctx::Procedure
                };
                self.func = Some((f.name.name.clone(), f.params.len()));
                let mut scope = HashMap::new();
                for p in &f.params {
                    scope.insert(p.name.name.clone(), Local { array: None });
                }
                self.scopes.push(scope);
                self.top(ctx, &f.body);
            }
            ItemKind::NetReceive(nr) => {
                let mut scope = HashMap::new();
                for p in &nr.params {
                    scope.insert(p.name.name.clone(), Local { array: None });
                }
                scope.insert("flag".to_string(), Local { array: None });
                self.scopes.push(scope);
                self.top(Ctx::NetReceive, &nr.body);
            }
            ItemKind::Before { body, .. }
            | ItemKind::After { body, .. }
            | ItemKind::Constructor(body)
            | ItemKind::Destructor(body) => self.top(Ctx::Other, body),
            _ => {}
        }
    }

    fn save_states(&mut self, block: &str) {
        let states = std::mem::take(&mut self.block_states);
        if let Some(b) = self.cx.table.blocks.iter_mut().find(|b| b.name == block) {
            for s in states {
                if !b.states.contains(&s) {
                    b.states.push(s);
                }
            }
        }
    }

    fn top(&mut self, ctx: Ctx, body: &Block) {
        self.ctx = ctx;
        self.block(body);
    }

    pub(super) fn finish(&mut self) {
        // Ion variables used but declared only in USEION: nocmodl warns "undefined".
        let mut warn = vec![];
        for s in &self.cx.table.symbols {
            if s.class == VarClass::NeuronOnly && s.ion.is_some() && (s.read || s.written) {
                warn.push((s.name.clone(), s.span));
            }
        }
        for (name, span) in warn {
            self.cx.emit(
                Diagnostic::warning("undeclared-ion-variable", format!("ion variable `{name}` is not declared in ASSIGNED"))
                    .with_label(span, "named only in USEION")
                    .with_help(format!("add `{name}` with its unit to the ASSIGNED block (nocmodl warns that it is undefined)")),
            );
        }
    }

    fn block(&mut self, b: &Block) {
        self.scopes.push(HashMap::new());
        for s in &b.stmts {
            self.stmt(s);
        }
        self.scopes.pop();
    }

    fn declare_local(&mut self, name: &str, array: Option<usize>) {
        if self.scopes.is_empty() {
            self.scopes.push(HashMap::new());
        }
        if let Some(scope) = self.scopes.last_mut() {
            scope.insert(name.to_string(), Local { array });
        }
    }

    fn local(&self, name: &str) -> Option<&Local> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }

    fn undefined_level(&self) -> Severity {
        if self.cx.has_verbatim {
            Severity::Warning
        } else {
            Severity::Error
        }
    }

    fn candidates(&self) -> Vec<String> {
        let mut c: Vec<String> = self
            .cx
            .table
            .symbols
            .iter()
            .filter(|s| s.class.is_variable())
            .map(|s| s.name.clone())
            .collect();
        for scope in &self.scopes {
            c.extend(scope.keys().cloned());
        }
        c.extend(["v", "t", "dt", "celsius", "area", "diam"].map(String::from));
        c
    }

    fn stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::Local(decls) => {
                for d in decls {
                    let array = d.array.as_ref().map(|n| array_size(n.value));
                    self.declare_local(&d.name.name, array);
                }
            }
            StmtKind::Assign { target, value } => {
                self.expr(value);
                if let Some(i) = &target.index {
                    self.expr(i);
                }
                self.var(&target.name, true, target.index.is_some());
                if self.ctx == Ctx::Derivative
                    && self.local(&target.name.name).is_none()
                    && self
                        .cx
                        .table
                        .get(&target.name.name)
                        .is_some_and(|s| s.class == VarClass::State)
                {
                    self.cx.emit(
                        Diagnostic::warning("state-assigned", format!("`{}` (a STATE) is assigned a value in a DERIVATIVE block", target.name.name))
                            .with_label(target.name.span, "assigned here")
                            .with_help("multistep integrators (such as runge) may not work correctly; use `x' = …` or assign it in INITIAL"),
                    );
                }
                self.current_hint(&target.name);
                if self.cx.options.units {
                    let lhs = self.name_unit(&target.name.name);
                    let rhs = self.expr_unit(value);
                    self.unit_mismatch(lhs, rhs, value.span, &target.name.name, "assigned");
                }
            }
            StmtKind::Derivative { state, value, .. } => {
                self.expr(value);
                if let Some(i) = &state.index {
                    self.expr(i);
                }
                self.derivatives += 1;
                let name = &state.name.name;
                let is_state = self.local(name).is_none()
                    && self
                        .cx
                        .table
                        .get(name)
                        .is_some_and(|s| s.class == VarClass::State);
                if !is_state {
                    let mut d = Diagnostic::error(
                        "derivative-not-state",
                        format!("`{name}` must be declared as a STATE variable"),
                    )
                    .with_label(state.name.span, "the derivative of a non-STATE");
                    if let Some(sym) = self.cx.table.get(name) {
                        d = d.with_label(sym.span, "declared here");
                    }
                    d = d.with_help(format!("add `{name}` to the STATE block"));
                    self.cx.emit(d);
                } else {
                    self.mark(name, true);
                    if !self.block_states.contains(name) {
                        self.block_states.push(name.clone());
                    }
                    if self.cx.options.units {
                        let lhs = match self.name_unit(name) {
                            U::Known(u) => U::Known(u.div(UnitValue::new(1e-3, [0, 0, 1, 0, 0]))),
                            other => other,
                        };
                        let rhs = self.expr_unit(value);
                        self.unit_mismatch(
                            lhs,
                            rhs,
                            value.span,
                            &format!("{name}'"),
                            "of the derivative",
                        );
                    }
                }
            }
            StmtKind::Expr(e) => self.expr(e),
            StmtKind::Solve {
                block,
                kind,
                if_error,
            } => {
                self.solve(s.span, block, kind.as_ref());
                if let Some(b) = if_error {
                    self.block(b);
                }
            }
            StmtKind::If {
                cond,
                then,
                otherwise,
            } => {
                self.expr(cond);
                self.block(then);
                if let Some(o) = otherwise {
                    self.block(o);
                }
            }
            StmtKind::While { cond, body } => {
                self.expr(cond);
                self.block(body);
            }
            StmtKind::From {
                var,
                lo,
                hi,
                by,
                body,
            } => {
                self.expr(lo);
                self.expr(hi);
                if let Some(b) = by {
                    self.expr(b);
                }
                self.scopes.push(HashMap::new());
                if self.local(&var.name).is_none() && self.cx.table.get(&var.name).is_none() {
                    self.declare_local(&var.name, None);
                } else {
                    self.var(var, true, false);
                }
                self.block(body);
                self.scopes.pop();
            }
            StmtKind::Reaction {
                lhs, rhs, rates, ..
            } => {
                if self.ctx != Ctx::Kinetic {
                    self.cx.emit(
                        Diagnostic::error(
                            "reaction-outside-kinetic",
                            "reaction statements are only allowed in a KINETIC block",
                        )
                        .with_label(s.span, "a reaction here"),
                    );
                }
                for t in lhs.iter().chain(rhs) {
                    self.react_term(t);
                }
                for r in rates {
                    self.expr(r);
                }
            }
            StmtKind::Equation { lhs, rhs } => {
                self.expr(lhs);
                self.expr(rhs);
            }
            StmtKind::Conserve { lhs, rhs } => {
                if self.ctx != Ctx::Kinetic {
                    self.cx.emit(
                        Diagnostic::error(
                            "conserve-outside-kinetic",
                            "CONSERVE is not allowed in this kind of block",
                        )
                        .with_label(s.span, "only KINETIC blocks may CONSERVE"),
                    );
                }
                for t in lhs {
                    self.react_term(t);
                }
                self.expr(rhs);
            }
            StmtKind::Compartment {
                index,
                volume,
                states,
            }
            | StmtKind::LongitudinalDiffusion {
                index,
                flux: volume,
                states,
            } => {
                self.scopes.push(HashMap::new());
                if let Some(i) = index {
                    self.declare_local(&i.name, None);
                }
                self.expr(volume);
                self.scopes.pop();
                // With an index the states are arrays named without one; either way no array check.
                self.no_array_check = true;
                for st in states {
                    self.var(st, false, false);
                }
                self.no_array_check = false;
            }
            StmtKind::Table {
                vars,
                depend,
                from,
                to,
                with,
            } => {
                self.table_stmt(s.span, vars, depend);
                self.expr(from);
                self.expr(to);
                self.expr(with);
                // nocmodl accepts WITH 0 (a table of one point); sinew's lowering refuses it, and
                // `sinew check` says so here rather than only `sinew compile`.
                if !matches!(&with.kind, ExprKind::Number { value, .. } if value.value >= 1.0) {
                    self.cx.emit(
                        Diagnostic::error("table-with", "TABLE … WITH needs a positive integer")
                            .with_label(with.span, "number of intervals")
                            .with_help(
                                "nocmodl accepts WITH 0, but sinew does not build a table without \
                                 intervals: use WITH 1 or more",
                            ),
                    );
                }
            }
            StmtKind::Lag { var, by } => {
                // nocmodl: "x not a STATE or DEPENDENT variable", "tau not a CONSTANT or
                // PARAMETER" (DEPENDENT is ASSIGNED's old name); a LOCAL or an argument is refused.
                let lagged = [VarClass::State, VarClass::Assigned];
                if self.lag_operand(
                    var,
                    &lagged,
                    "a STATE or ASSIGNED variable",
                    "not a STATE or DEPENDENT variable",
                ) {
                    self.var(var, false, false);
                }
                let delay = [VarClass::Parameter, VarClass::Constant];
                if self.lag_operand(
                    by,
                    &delay,
                    "a PARAMETER or CONSTANT",
                    "not a CONSTANT or PARAMETER",
                ) {
                    self.var(by, false, false);
                }
                self.mark(&lag_result_name(&var.name, &by.name), true);
            }
            StmtKind::Watch(list) => {
                if !matches!(self.ctx, Ctx::NetReceive | Ctx::NetReceiveInitial) {
                    self.cx.emit(
                        Diagnostic::error(
                            "watch-outside-net-receive",
                            "WATCH statement only allowed in NET_RECEIVE block",
                        )
                        .with_label(s.span, "WATCH here"),
                    );
                }
                for (c, f) in list {
                    self.expr(c);
                    self.expr(f);
                }
            }
            StmtKind::ForNetcons { params, body } => {
                let mut scope = HashMap::new();
                for p in params {
                    scope.insert(p.name.name.clone(), Local { array: None });
                }
                self.scopes.push(scope);
                self.block(body);
                self.scopes.pop();
            }
            StmtKind::Initial(body) => {
                let saved = self.ctx;
                if saved == Ctx::NetReceive {
                    self.ctx = Ctx::NetReceiveInitial;
                }
                self.block(body);
                self.ctx = saved;
            }
            StmtKind::Protect(inner) => self.stmt(inner),
            StmtKind::Conductance { name, .. } => self.var(name, false, false),
            StmtKind::Block(b) => self.block(b),
            StmtKind::MutexLock
            | StmtKind::MutexUnlock
            | StmtKind::Verbatim(_)
            | StmtKind::Comment(_) => {}
        }
    }

    fn react_term(&mut self, t: &ReactTerm) {
        if let Some(i) = &t.index {
            self.expr(i);
        }
        self.var(&t.name, true, t.index.is_some());
        if self
            .cx
            .table
            .get(&t.name.name)
            .is_some_and(|s| s.class == VarClass::State)
            && !self.block_states.contains(&t.name.name)
        {
            self.block_states.push(t.name.name.clone());
        }
    }

    fn table_stmt(&mut self, span: Span, vars: &[Ident], depend: &[Ident]) {
        match (&self.func, self.ctx) {
            (Some((name, nparams)), Ctx::Function | Ctx::Procedure) => {
                if *nparams != 1 {
                    let name = name.clone();
                    let sym_span = self.cx.table.get(&name).map(|s| s.span);
                    let mut d = Diagnostic::error(
                        "table-arguments",
                        "FUNCTION or PROCEDURE containing a TABLE statement must have exactly one argument",
                    )
                    .with_label(span, "TABLE here");
                    if let Some(sp) = sym_span {
                        d = d.with_label(sp, format!("`{name}` has {nparams} arguments"));
                    }
                    self.cx.emit(d);
                }
            }
            _ => {
                self.cx.emit(
                    Diagnostic::error("table-placement", "TABLE valid only for FUNCTION or PROCEDURE")
                        .with_label(span, "TABLE here")
                        .with_help("move the computation into a PROCEDURE with one argument and put the TABLE there"),
                );
            }
        }
        for (names, what) in [(vars, "table variable"), (depend, "DEPEND variable")] {
            for n in names {
                match self.cx.table.get(&n.name) {
                    Some(sym) if sym.class.is_variable() => {}
                    _ => {
                        let sugg = suggest(&n.name, self.candidates().iter().map(|s| s.as_str()))
                            .map(String::from);
                        let mut d = Diagnostic::warning(
                            "table-undefined",
                            format!("{what} `{}` is not declared", n.name),
                        )
                        .with_label(n.span, "not a PARAMETER, ASSIGNED or STATE");
                        if let Some(s) = sugg {
                            d = d.with_help(format!("did you mean `{s}`?"));
                        }
                        self.cx.emit(d);
                    }
                }
            }
        }
    }

    fn solve(&mut self, span: Span, block: &Ident, kind: Option<&SolveKind>) {
        let (method, steady) = match kind {
            Some(SolveKind::Method(m)) => (Some(m), false),
            Some(SolveKind::SteadyState(m)) => (Some(m), true),
            None => (None, false),
        };
        let site = match self.ctx {
            Ctx::Breakpoint => SolveSite::Breakpoint,
            Ctx::Initial => SolveSite::Initial,
            _ => SolveSite::Other,
        };
        let sym = self.cx.table.get(&block.name).map(|s| (s.class, s.span));
        let block_kind = match sym {
            Some((VarClass::Block(k), _)) => Some(k),
            _ => None,
        };
        let effective = match (method, block_kind) {
            (Some(m), _) => Some(m.name.clone()),
            (None, Some(BlockKind::Derivative)) => Some("derivimplicit".to_string()),
            (None, Some(BlockKind::Kinetic)) => Some("sparse".to_string()),
            (None, Some(BlockKind::Linear)) => Some("simeq".to_string()),
            (None, Some(BlockKind::NonLinear)) => Some("newton".to_string()),
            _ => None,
        };
        self.cx.table.solves.push(Solve {
            block: block.name.clone(),
            block_kind,
            method: method.map(|m| m.name.clone()),
            effective_method: effective,
            steady_state: steady,
            site,
            span,
        });
        if let Some(m) = method
            && !METHODS.iter().any(|(n, _)| *n == m.name)
        {
            let known: Vec<&str> = METHODS.iter().map(|(n, _)| *n).collect();
            let mut d = Diagnostic::error(
                "unknown-method",
                format!("unknown SOLVE method `{}`", m.name),
            )
            .with_label(m.span, "not a method nocmodl knows");
            d = match suggest(&m.name, known.iter().copied()) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None => d.with_help("the methods are cnexp, derivimplicit, euler, runge (DERIVATIVE); sparse, euler, runge (KINETIC); simeq (LINEAR); newton (NONLINEAR)"),
            };
            self.cx.emit(d);
            return;
        }
        let Some((class, def_span)) = sym else {
            let names: Vec<String> = self
                .cx
                .table
                .symbols
                .iter()
                .filter(|s| matches!(s.class, VarClass::Block(_) | VarClass::Procedure))
                .map(|s| s.name.clone())
                .collect();
            let mut d = Diagnostic::error(
                "solve-undefined",
                format!("SOLVE of an undefined block `{}`", block.name),
            )
            .with_label(
                block.span,
                "no DERIVATIVE, KINETIC, LINEAR, NONLINEAR block or PROCEDURE has this name",
            );
            if let Some(s) = suggest(&block.name, names.iter().map(|s| s.as_str())) {
                d = d.with_help(format!("did you mean `{s}`?"));
            }
            self.cx.emit(d);
            return;
        };
        match class {
            VarClass::Block(kind) => {
                if let Some(m) = method {
                    let allowed = METHODS
                        .iter()
                        .find(|(n, _)| *n == m.name)
                        .map(|(_, k)| *k)
                        .unwrap_or(&[]);
                    let bad_steady = steady && m.name == "cnexp";
                    if !allowed.contains(&kind) || bad_steady {
                        let help = match kind {
                            BlockKind::Derivative => {
                                "a DERIVATIVE block is solved with cnexp, derivimplicit, euler or runge"
                            }
                            BlockKind::Kinetic => {
                                "a KINETIC block is solved with sparse (the default), euler or runge"
                            }
                            BlockKind::Linear => "a LINEAR block is solved with simeq",
                            BlockKind::NonLinear => "a NONLINEAR block is solved with newton",
                            BlockKind::Discrete => "a DISCRETE block takes no METHOD",
                        };
                        let help = if bad_steady {
                            "STEADYSTATE of a DERIVATIVE block uses derivimplicit"
                        } else {
                            help
                        };
                        self.cx.emit(
                            Diagnostic::error(
                                "wrong-method",
                                format!(
                                    "method {} can't be used with {} block `{}`",
                                    m.name,
                                    kind.keyword(),
                                    block.name
                                ),
                            )
                            .with_label(m.span, "wrong method for this kind of block")
                            .with_label(
                                def_span,
                                format!("`{}` is a {} block", block.name, kind.keyword()),
                            )
                            .with_help(help),
                        );
                    }
                }
                if kind == BlockKind::Derivative
                    && def_span.file == span.file
                    && def_span.start < span.start
                {
                    self.cx.emit(
                        Diagnostic::error("solve-after-block", format!("the SOLVE statement must be before the DERIVATIVE block for `{}`", block.name))
                            .with_label(block.span, "SOLVE here")
                            .with_label(def_span, "the DERIVATIVE block comes earlier in the file")
                            .with_help("nocmodl needs to see the SOLVE first: move the DERIVATIVE block after the block containing the SOLVE"),
                    );
                }
                if site == SolveSite::Breakpoint && !steady {
                    if let Some(first) = self.first_solve {
                        self.cx.emit(
                            Diagnostic::warning("multiple-solve", "more than one integrating SOLVE statement in a BREAKPOINT block")
                                .with_label(span, "second SOLVE")
                                .with_label(first, "first SOLVE")
                                .with_help("the simulation will be incorrect if more than one is used at a time"),
                        );
                    } else {
                        self.first_solve = Some(span);
                    }
                }
            }
            VarClass::Procedure => {
                if let Some(m) = method {
                    let allowed = METHODS
                        .iter()
                        .find(|(n, _)| *n == m.name)
                        .map(|(_, k)| k.is_empty())
                        .unwrap_or(false);
                    if !allowed {
                        self.cx.emit(
                            Diagnostic::error(
                                "wrong-method",
                                format!(
                                    "method {} can't be used with PROCEDURE `{}`",
                                    m.name, block.name
                                ),
                            )
                            .with_label(
                                m.span,
                                "a PROCEDURE is SOLVEd with after_cvode, cvode_t or cvode_t_v",
                            )
                            .with_label(def_span, "defined as a PROCEDURE here"),
                        );
                    }
                }
            }
            _ => {
                self.cx.emit(
                    Diagnostic::error(
                        "solve-type",
                        format!("illegal or unimplemented SOLVE type: `{}`", block.name),
                    )
                    .with_label(block.span, "not a solvable block")
                    .with_label(def_span, "declared here"),
                );
            }
        }
    }

    /// Whether an operand of LAG is declared in one of the blocks `classes` (not a LOCAL, an
    /// argument or a special variable); reports it otherwise, in nocmodl's words.
    fn lag_operand(&mut self, id: &Ident, classes: &[VarClass], what: &str, nocmodl: &str) -> bool {
        let name = id.name.as_str();
        let class = match self.local(name) {
            Some(_) => None,
            None => self.cx.table.get(name).map(|s| s.class),
        };
        if class.is_some_and(|c| classes.contains(&c)) {
            return true;
        }
        let found = match class {
            None if self.local(name).is_some() => "a LOCAL or an argument here".to_string(),
            None => "declared in no variable block".to_string(),
            Some(c) => format!("declared as {}", describe_class(c)),
        };
        self.cx.emit(
            Diagnostic::error("lag-operand", format!("`{name}` is not {what}"))
                .with_label(id.span, found)
                .with_help(format!(
                    "nocmodl refuses it too (\"{name} {nocmodl}\"); LAG needs \
                     `LAG x BY tau` with x a STATE or ASSIGNED and tau a PARAMETER or CONSTANT"
                )),
        );
        false
    }

    fn mark(&mut self, name: &str, write: bool) {
        if let Some(s) = self.cx.table.get_mut(name) {
            if write {
                s.written = true;
            } else {
                s.read = true;
            }
        }
    }

    /// A variable use: `write` for assignment targets, `indexed` when written `x[i]`.
    fn var(&mut self, id: &Ident, write: bool, indexed: bool) {
        let name = id.name.as_str();
        if let Some(l) = self.local(name) {
            let array = l.array;
            self.array_use(id, array, indexed, true);
            return;
        }
        if let Some((f, _)) = &self.func
            && f == name
            && self.ctx == Ctx::Function
        {
            return;
        }
        if let Some(sym) = self.cx.table.get(name) {
            let (class, span, array) = (sym.class, sym.span, sym.array);
            if !class.is_variable() {
                if self.reported.insert(format!("fv:{name}")) {
                    let what = if class.is_callable() {
                        "function"
                    } else {
                        "block"
                    };
                    self.cx.emit(
                        Diagnostic::error(
                            "function-as-variable",
                            format!("`{name}` used as both variable and {what}"),
                        )
                        .with_label(id.span, "used as a variable here")
                        .with_label(span, format!("defined as a {what} here")),
                    );
                }
                return;
            }
            let checkable = matches!(
                class,
                VarClass::Parameter
                    | VarClass::Assigned
                    | VarClass::State
                    | VarClass::Constant
                    | VarClass::ModuleLocal
            );
            if checkable {
                self.array_use(id, array, indexed, false);
            }
            self.mark(name, write);
            return;
        }
        if is_known_variable(name) {
            return;
        }
        if !self.reported.insert(name.to_string()) {
            return;
        }
        let severity = self.undefined_level();
        let mut d = Diagnostic::error("undefined-name", format!("undefined variable `{name}`"))
            .with_label(id.span, "not declared in any block");
        d.severity = severity;
        let cands = self.candidates();
        if let Some(s) = suggest(name, cands.iter().map(|s| s.as_str())) {
            d = d.with_help(format!("did you mean `{s}`?"));
        } else if let Some(ion) = looks_like_ion_var(name) {
            d = d.with_help(format!(
                "declare it with `USEION {ion} READ {name}` in the NEURON block and in ASSIGNED"
            ));
        } else {
            d = d.with_help(format!(
                "declare `{name}` in PARAMETER, ASSIGNED or STATE, or as LOCAL"
            ));
        }
        if self.cx.has_verbatim {
            d = d
                .with_help("the file has VERBATIM code, which may declare it (nocmodl only warns)");
        }
        self.cx.emit(d);
    }

    fn array_use(&mut self, id: &Ident, array: Option<usize>, indexed: bool, _local: bool) {
        if self.no_array_check {
            return;
        }
        let key = format!("{}:{}", id.name, id.span.start);
        match (array, indexed) {
            (Some(_), false) if self.reported.insert(format!("ni:{key}")) => {
                self.cx.emit(
                    Diagnostic::error(
                        "array-index",
                        format!("`{}` is an array and needs an index", id.name),
                    )
                    .with_label(id.span, "write `name[i]`"),
                );
            }
            (None, true) if self.reported.insert(format!("na:{key}")) => {
                self.cx.emit(
                    Diagnostic::error("array-index", format!("`{}` is not an array", id.name))
                        .with_label(id.span, "indexed here but declared without a size"),
                );
            }
            _ => {}
        }
    }

    /// Writing `ina`-like names that are not declared currents.
    fn current_hint(&mut self, id: &Ident) {
        if self.ctx != Ctx::Breakpoint || self.local(&id.name).is_some() {
            return;
        }
        let Some(sym) = self.cx.table.get(&id.name) else {
            return;
        };
        if sym.current.is_some() || sym.ion.is_some() || !sym.class.is_variable() {
            return;
        }
        let Some(ion) = id.name.strip_prefix('i') else {
            return;
        };
        let declared = self.cx.table.ion(ion).is_some();
        if (declared || matches!(ion, "na" | "k" | "ca"))
            && self.reported.insert(format!("cur:{}", id.name))
        {
            let name = id.name.clone();
            self.cx.emit(
                Diagnostic::warning("undeclared-current", format!("`{name}` is written in BREAKPOINT but is not a current of this mechanism"))
                    .with_label(id.span, "an ordinary variable here")
                    .with_help(format!("to make it the {ion} current, add `USEION {ion} WRITE {name}` to the NEURON block")),
            );
        }
    }

    fn call(&mut self, name: &Ident, args: &[Expr], span: Span) {
        for a in args {
            self.expr(a);
        }
        let n = name.name.as_str();
        match n {
            "net_send"
                if !matches!(
                    self.ctx,
                    Ctx::Initial | Ctx::NetReceive | Ctx::NetReceiveInitial
                ) =>
            {
                self.cx.emit(
                    Diagnostic::error(
                        "net-send-placement",
                        "net_send allowed only in INITIAL and NET_RECEIVE blocks",
                    )
                    .with_label(span, "called here"),
                );
            }
            "net_event" | "net_move"
                if !matches!(self.ctx, Ctx::NetReceive | Ctx::NetReceiveInitial) =>
            {
                self.cx.emit(
                    Diagnostic::error(
                        "net-event-placement",
                        format!("{n} only allowed in NET_RECEIVE block"),
                    )
                    .with_label(span, "called here"),
                );
            }
            _ => {}
        }
        if self.local(n).is_some() {
            return;
        }
        if let Some(sym) = self.cx.table.get(n) {
            let (class, def_span) = (sym.class, sym.span);
            if class.is_variable() {
                if self.reported.insert(format!("fv:{n}")) {
                    self.cx.emit(
                        Diagnostic::error(
                            "function-as-variable",
                            format!("`{n}` used as both variable and function"),
                        )
                        .with_label(name.span, "called here")
                        .with_label(def_span, "declared as a variable here"),
                    );
                }
                return;
            }
            if matches!(class, VarClass::Function | VarClass::Procedure)
                && let Some(c) = self.cx.table.callable(n)
                && c.params.len() != args.len()
            {
                let expected = c.params.len();
                let kind = if class == VarClass::Function {
                    "FUNCTION"
                } else {
                    "PROCEDURE"
                };
                self.cx.emit(
                    Diagnostic::error(
                        "argument-count",
                        format!(
                            "{kind} `{n}` takes {expected} argument{}, but {} {} given",
                            plural(expected),
                            args.len(),
                            if args.len() == 1 { "was" } else { "were" }
                        ),
                    )
                    .with_label(span, "wrong number of arguments")
                    .with_label(def_span, format!("`{n}` defined here"))
                    .with_help("the C++ NEURON generates for this call would not compile"),
                );
            }
            return;
        }
        if is_known_function(n) || !self.reported.insert(format!("fn:{n}")) {
            return;
        }
        let mut cands: Vec<&str> = self
            .cx
            .table
            .callables
            .iter()
            .map(|c| c.name.as_str())
            .chain(BUILTIN_FUNCTIONS.iter().copied())
            .collect();
        cands.sort();
        let mut d = Diagnostic::warning("undefined-function", format!("undefined function `{n}`"))
            .with_label(
                name.span,
                "not a FUNCTION or PROCEDURE of this file, nor a built-in",
            );
        if let Some(s) = suggest(n, cands) {
            d = d.with_help(format!("did you mean `{s}`?"));
        }
        d = d.with_help("nocmodl only warns; the C++ it generates will not compile unless VERBATIM code declares it");
        self.cx.emit(d);
    }

    fn expr(&mut self, e: &Expr) {
        match &e.kind {
            ExprKind::Number { value, .. } => self.cx.number_overflow(value),
            ExprKind::String(_) => {}
            ExprKind::Name(id) => {
                self.var(id, false, false);
                self.ion_read_hint(id);
            }
            ExprKind::Index { name, index } => {
                self.expr(index);
                self.var(name, false, true);
            }
            ExprKind::Call { name, args } => self.call(name, args, e.span),
            ExprKind::Unary { operand, .. } => self.expr(operand),
            ExprKind::Binary { op, lhs, rhs } => {
                self.expr(lhs);
                self.expr(rhs);
                if self.cx.options.units
                    && matches!(
                        op,
                        BinaryOp::Add
                            | BinaryOp::Sub
                            | BinaryOp::Lt
                            | BinaryOp::Le
                            | BinaryOp::Gt
                            | BinaryOp::Ge
                            | BinaryOp::Eq
                            | BinaryOp::Ne
                    )
                    && let (U::Known(a), U::Known(b)) = (self.expr_unit(lhs), self.expr_unit(rhs))
                    && !a.conforms(&b)
                {
                    self.cx.emit(
                        Diagnostic::warning(
                            "units",
                            format!(
                                "`{}` combines quantities of different dimensions",
                                op.symbol()
                            ),
                        )
                        .with_label(lhs.span, format!("{a}"))
                        .with_label(rhs.span, format!("{b}")),
                    );
                }
            }
        }
    }

    /// Reading `ena`-like names that are ordinary variables (no USEION).
    fn ion_read_hint(&mut self, id: &Ident) {
        if self.local(&id.name).is_some() {
            return;
        }
        let Some(ion) = looks_like_ion_var(&id.name) else {
            return;
        };
        let Some(sym) = self.cx.table.get(&id.name) else {
            return;
        };
        if sym.ion.is_some() || sym.class != VarClass::Assigned || sym.written {
            return;
        }
        if self.reported.insert(format!("ion:{}", id.name)) {
            let name = id.name.clone();
            self.cx.emit(
                Diagnostic::warning(
                    "ion-not-used",
                    format!("`{name}` is read but is not an ion variable here"),
                )
                .with_label(id.span, "an ordinary ASSIGNED variable, never set")
                .with_help(format!(
                    "to read NEURON's value, add `USEION {ion} READ {name}` to the NEURON block"
                )),
            );
        }
    }

    // ---------------------------------------------------------------- units

    fn name_unit(&self, name: &str) -> U {
        if self.local(name).is_some() {
            return U::Unknown;
        }
        if let Some(u) = self.cx.var_units.get(name) {
            return U::Known(*u);
        }
        let special = match self.cx.table.get(name) {
            Some(s) if s.class == VarClass::NeuronOnly || s.class == VarClass::Special => {
                s.unit.as_deref().and_then(|u| self.cx.units.parse(u).ok())
            }
            None => Special::from_name(name).and_then(|s| self.cx.units.parse(s.unit()).ok()),
            _ => None,
        };
        special.map(U::Known).unwrap_or(U::Unknown)
    }

    fn expr_unit(&self, e: &Expr) -> U {
        match &e.kind {
            ExprKind::Number { unit: Some(u), .. } => match self.cx.units.parse(&u.text) {
                Ok(v) => U::Known(v),
                Err(_) => U::Unknown,
            },
            ExprKind::Number { .. } => U::Num,
            ExprKind::String(_) => U::Unknown,
            ExprKind::Name(id) | ExprKind::Index { name: id, .. } => self.name_unit(&id.name),
            ExprKind::Call { name, .. } => {
                if self.cx.table.get(&name.name).is_some() {
                    self.name_unit(&name.name)
                } else if matches!(
                    name.name.as_str(),
                    "exp"
                        | "log"
                        | "log10"
                        | "sin"
                        | "cos"
                        | "tan"
                        | "tanh"
                        | "sinh"
                        | "cosh"
                        | "erf"
                ) {
                    U::Num
                } else {
                    U::Unknown
                }
            }
            ExprKind::Unary {
                op: UnaryOp::Neg,
                operand,
            } => self.expr_unit(operand),
            ExprKind::Unary { .. } => U::Num,
            ExprKind::Binary { op, lhs, rhs } => {
                let (a, b) = (self.expr_unit(lhs), self.expr_unit(rhs));
                match op {
                    BinaryOp::Mul | BinaryOp::Div => {
                        let inv = *op == BinaryOp::Div;
                        match (a, b) {
                            (U::Unknown, _) | (_, U::Unknown) => U::Unknown,
                            (U::Num, U::Num) => U::Num,
                            (U::Known(x), U::Num) => U::Known(x),
                            (U::Num, U::Known(y)) => U::Known(if inv { y.powi(-1) } else { y }),
                            (U::Known(x), U::Known(y)) => {
                                U::Known(if inv { x.div(y) } else { x.mul(y) })
                            }
                        }
                    }
                    BinaryOp::Add | BinaryOp::Sub => match (a, b) {
                        (U::Known(x), _) => U::Known(x),
                        (_, U::Known(y)) => U::Known(y),
                        (U::Num, U::Num) => U::Num,
                        _ => U::Unknown,
                    },
                    BinaryOp::Pow => match (a, &rhs.kind) {
                        (U::Num, _) => U::Num,
                        (U::Known(x), ExprKind::Number { value, .. })
                            if value.value.fract() == 0.0 && value.value.abs() < 100.0 =>
                        {
                            U::Known(x.powi(value.value as i32))
                        }
                        (U::Known(x), _) if x.is_dimensionless() => U::Num,
                        _ => U::Unknown,
                    },
                    _ => U::Num,
                }
            }
        }
    }

    fn unit_mismatch(&mut self, lhs: U, rhs: U, span: Span, name: &str, what: &str) {
        if let (U::Known(a), U::Known(b)) = (lhs, rhs)
            && !a.conforms(&b)
        {
            self.cx.emit(
                Diagnostic::warning(
                    "units",
                    format!("the units of `{name}` and the value {what} do not conform"),
                )
                .with_label(span, format!("this has dimensions {}", dims_only(b)))
                .with_help(format!("`{name}` has dimensions {}", dims_only(a))),
            );
        }
    }
}

fn dims_only(u: UnitValue) -> String {
    UnitValue { factor: 1.0, ..u }.to_string()
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// `ena` → `na`, `cai` → `ca`, … for the ions NEURON knows by default.
fn looks_like_ion_var(name: &str) -> Option<&'static str> {
    ["na", "k", "ca"]
        .into_iter()
        .find(|ion| ion_var_kind(ion, name).is_some_and(|k| k != IonVarKind::Current))
}

use super::super::diag::Severity;

/// A variable class in words, for diagnostics.
fn describe_class(c: VarClass) -> &'static str {
    match c {
        VarClass::Parameter => "a PARAMETER",
        VarClass::Assigned => "an ASSIGNED",
        VarClass::State => "a STATE",
        VarClass::Constant => "a CONSTANT",
        VarClass::UnitConstant => "a UNITS constant",
        VarClass::ModuleLocal => "a top-level LOCAL",
        VarClass::NeuronOnly => "a name of the NEURON block only",
        VarClass::Special => "a special variable",
        VarClass::Function | VarClass::Procedure | VarClass::FunctionTable => "a function",
        VarClass::Block(_) => "a block",
    }
}
