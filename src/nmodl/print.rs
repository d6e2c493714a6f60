//! AST → NMODL text. The output is valid NMODL that parses back to an equal AST: parentheses are written
//! where precedence needs them, numbers and units as they were written, COMMENT and VERBATIM text
//! verbatim, and an INCLUDE as its INCLUDE line (not the included contents).

use super::ast::*;
use std::fmt::Write as _;

/// Writes a module as NMODL.
pub fn print(module: &Module) -> String {
    let mut p = Printer {
        out: String::new(),
        indent: 0,
    };
    for (i, item) in module.items.iter().enumerate() {
        if i > 0 {
            p.out.push('\n');
        }
        p.item(item);
    }
    p.out
}

/// Writes one expression as NMODL (fully parenthesised only where precedence needs it).
pub fn print_expr(expr: &Expr) -> String {
    let mut s = String::new();
    write_expr(&mut s, expr, 0);
    s
}

struct Printer {
    out: String,
    indent: usize,
}

fn join_idents(ids: &[Ident]) -> String {
    ids.iter()
        .map(|i| i.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

fn unit_text(u: &Unit) -> String {
    format!("({})", u.text)
}

fn params_text(params: &[Param]) -> String {
    let ps: Vec<String> = params
        .iter()
        .map(|p| match &p.unit {
            Some(u) => format!("{} {}", p.name.name, unit_text(u)),
            None => p.name.name.clone(),
        })
        .collect();
    format!("({})", ps.join(", "))
}

impl Printer {
    fn line(&mut self, text: &str) {
        for _ in 0..self.indent {
            self.out.push_str("    ");
        }
        self.out.push_str(text);
        self.out.push('\n');
    }

    fn item(&mut self, item: &Item) {
        match &item.kind {
            ItemKind::Title(t) => self.line(&format!("TITLE {t}")),
            ItemKind::Comment(t) => self.raw("COMMENT", t, "ENDCOMMENT"),
            ItemKind::Verbatim(t) => self.raw("VERBATIM", t, "ENDVERBATIM"),
            ItemKind::Neuron(stmts) => {
                self.line("NEURON {");
                self.indent += 1;
                for s in stmts {
                    let text = neuron_stmt(s);
                    self.line(&text);
                }
                self.indent -= 1;
                self.line("}");
            }
            ItemKind::Units(defs) => {
                self.line("UNITS {");
                self.indent += 1;
                for d in defs {
                    let text = match d {
                        UnitDef::Alias {
                            name, definition, ..
                        } => format!("{} = {}", unit_text(name), unit_text(definition)),
                        UnitDef::Constant {
                            name, value, unit, ..
                        } => {
                            format!("{} = {} {}", name.name, unit_text(value), unit_text(unit))
                        }
                    };
                    self.line(&text);
                }
                self.indent -= 1;
                self.line("}");
            }
            ItemKind::Constant(decls) => {
                self.line("CONSTANT {");
                self.indent += 1;
                for d in decls {
                    let mut s = format!("{} = {}", d.name.name, d.value.text);
                    if let Some(u) = &d.unit {
                        let _ = write!(s, " {}", unit_text(u));
                    }
                    self.line(&s);
                }
                self.indent -= 1;
                self.line("}");
            }
            ItemKind::Parameter(decls) => self.decls("PARAMETER", decls),
            ItemKind::Assigned(decls) => self.decls("ASSIGNED", decls),
            ItemKind::State(decls) => self.decls("STATE", decls),
            ItemKind::Independent(decls) => {
                self.line("INDEPENDENT {");
                self.indent += 1;
                for d in decls {
                    let mut s = String::new();
                    if d.sweep {
                        s.push_str("SWEEP ");
                    }
                    let _ = write!(
                        s,
                        "{} FROM {} TO {} WITH {}",
                        d.name.name, d.from.text, d.to.text, d.with.text
                    );
                    if let Some(st) = &d.start {
                        let _ = write!(s, " START {}", st.text);
                    }
                    if let Some(u) = &d.unit {
                        let _ = write!(s, " {}", unit_text(u));
                    }
                    self.line(&s);
                }
                self.indent -= 1;
                self.line("}");
            }
            ItemKind::Initial(b) => self.block_item("INITIAL", b),
            ItemKind::Breakpoint {
                body,
                equation_keyword,
            } => self.block_item(
                if *equation_keyword {
                    "EQUATION"
                } else {
                    "BREAKPOINT"
                },
                body,
            ),
            ItemKind::Derivative(nb) => self.named("DERIVATIVE", nb),
            ItemKind::Kinetic(nb) => self.named("KINETIC", nb),
            ItemKind::Linear(nb) => self.named("LINEAR", nb),
            ItemKind::NonLinear(nb) => self.named("NONLINEAR", nb),
            ItemKind::Discrete(nb) => self.named("DISCRETE", nb),
            ItemKind::Function(f) => self.function("FUNCTION", f),
            ItemKind::Procedure(f) => self.function("PROCEDURE", f),
            ItemKind::FunctionTable(ft) => {
                let mut s = format!("FUNCTION_TABLE {}{}", ft.name.name, params_text(&ft.params));
                if let Some(u) = &ft.unit {
                    let _ = write!(s, " {}", unit_text(u));
                }
                self.line(&s);
            }
            ItemKind::NetReceive(nr) => {
                let head = format!("NET_RECEIVE {}", params_text(&nr.params));
                self.block_item(&head, &nr.body);
            }
            ItemKind::Before { when, body } => {
                self.block_item(&format!("BEFORE {}", when.name), body)
            }
            ItemKind::After { when, body } => {
                self.block_item(&format!("AFTER {}", when.name), body)
            }
            ItemKind::Constructor(b) => self.block_item("CONSTRUCTOR", b),
            ItemKind::Destructor(b) => self.block_item("DESTRUCTOR", b),
            ItemKind::Include { file, .. } => self.line(&format!("INCLUDE \"{file}\"")),
            ItemKind::Define { name, value } => {
                self.line(&format!("DEFINE {} {}", name.name, value.text))
            }
            ItemKind::UnitsOn => self.line("UNITSON"),
            ItemKind::UnitsOff => self.line("UNITSOFF"),
            ItemKind::Local(decls) => self.line(&local_text(decls)),
        }
    }

    /// COMMENT/VERBATIM: the keyword, the text exactly as stored, the closing keyword.
    fn raw(&mut self, open: &str, text: &str, close: &str) {
        for _ in 0..self.indent {
            self.out.push_str("    ");
        }
        self.out.push_str(open);
        // The keyword must be followed by something that is not part of a name.
        if text.starts_with(|c: char| c.is_ascii_alphanumeric() || c == '_') {
            self.out.push(' ');
        }
        self.out.push_str(text);
        self.out.push('\n');
        self.out.push_str(close);
        self.out.push('\n');
    }

    fn decls(&mut self, keyword: &str, decls: &[VarDecl]) {
        self.line(&format!("{keyword} {{"));
        self.indent += 1;
        for d in decls {
            let mut s = d.name.name.clone();
            if let Some(n) = &d.array {
                let _ = write!(s, "[{}]", n.text);
            }
            if let Some(v) = &d.value {
                let _ = write!(s, " = {}", v.text);
            }
            if let Some((lo, hi)) = &d.from_to {
                let _ = write!(s, " FROM {} TO {}", lo.text, hi.text);
            }
            if let Some(st) = &d.start {
                let _ = write!(s, " START {}", st.text);
            }
            if let Some(u) = &d.unit {
                let _ = write!(s, " {}", unit_text(u));
            }
            if let Some((lo, hi)) = &d.limits {
                let _ = write!(s, " <{}, {}>", lo.text, hi.text);
            }
            if let Some(tol) = &d.abstol {
                let _ = write!(s, " <{}>", tol.text);
            }
            self.line(&s);
        }
        self.indent -= 1;
        self.line("}");
    }

    fn named(&mut self, keyword: &str, nb: &NamedBlock) {
        let mut head = format!("{keyword} {}", nb.name.name);
        if !nb.solvefor.is_empty() {
            let _ = write!(head, " SOLVEFOR {}", join_idents(&nb.solvefor));
        }
        self.block_item(&head, &nb.body);
    }

    fn function(&mut self, keyword: &str, f: &Function) {
        let mut head = format!("{keyword} {}{}", f.name.name, params_text(&f.params));
        if let Some(u) = &f.unit {
            let _ = write!(head, " {}", unit_text(u));
        }
        self.block_item(&head, &f.body);
    }

    /// `head {` … `}` on their own lines.
    fn block_item(&mut self, head: &str, body: &Block) {
        self.line(&format!("{head} {{"));
        self.body(body);
        self.line("}");
    }

    fn body(&mut self, body: &Block) {
        self.indent += 1;
        for s in &body.stmts {
            self.stmt(s);
        }
        self.indent -= 1;
    }

    fn stmt(&mut self, stmt: &Stmt) {
        match &stmt.kind {
            StmtKind::If { .. } => {
                let mut cur = stmt;
                let mut head = String::from("if");
                while let StmtKind::If {
                    cond,
                    then,
                    otherwise,
                } = &cur.kind
                {
                    self.line(&format!("{head} ({}) {{", print_expr(cond)));
                    self.body(then);
                    match otherwise {
                        None => {
                            self.line("}");
                            break;
                        }
                        Some(b) => match b.stmts.as_slice() {
                            [only] if matches!(only.kind, StmtKind::If { .. }) => {
                                head = String::from("} else if");
                                cur = only;
                            }
                            _ => {
                                self.line("} else {");
                                self.body(b);
                                self.line("}");
                                break;
                            }
                        },
                    }
                }
            }
            StmtKind::While { cond, body } => {
                self.block_item(&format!("while ({})", print_expr(cond)), body)
            }
            StmtKind::From {
                var,
                lo,
                hi,
                by,
                body,
            } => {
                let mut head = format!(
                    "FROM {} = {} TO {}",
                    var.name,
                    print_expr(lo),
                    print_expr(hi)
                );
                if let Some(b) = by {
                    let _ = write!(head, " BY {}", print_expr(b));
                }
                self.block_item(&head, body);
            }
            StmtKind::Solve {
                block,
                kind,
                if_error,
            } => {
                let mut head = format!("SOLVE {}", block.name);
                match kind {
                    Some(SolveKind::Method(m)) => {
                        let _ = write!(head, " METHOD {}", m.name);
                    }
                    Some(SolveKind::SteadyState(m)) => {
                        let _ = write!(head, " STEADYSTATE {}", m.name);
                    }
                    None => {}
                }
                match if_error {
                    Some(b) => self.block_item(&format!("{head} IFERROR"), b),
                    None => self.line(&head),
                }
            }
            StmtKind::ForNetcons { params, body } => {
                self.block_item(&format!("FOR_NETCONS{}", params_text(params)), body)
            }
            StmtKind::Initial(b) => self.block_item("INITIAL", b),
            StmtKind::Block(b) => self.block_item("", b),
            StmtKind::Verbatim(t) => self.raw("VERBATIM", t, "ENDVERBATIM"),
            StmtKind::Comment(t) => self.raw("COMMENT", t, "ENDCOMMENT"),
            _ => {
                let text = simple_stmt(stmt);
                self.line(&text);
            }
        }
    }
}

fn local_text(decls: &[LocalDecl]) -> String {
    let ds: Vec<String> = decls
        .iter()
        .map(|d| match &d.array {
            Some(n) => format!("{}[{}]", d.name.name, n.text),
            None => d.name.name.clone(),
        })
        .collect();
    format!("LOCAL {}", ds.join(", "))
}

fn target_text(t: &Target) -> String {
    match &t.index {
        Some(i) => format!("{}[{}]", t.name.name, print_expr(i)),
        None => t.name.name.clone(),
    }
}

fn terms_text(terms: &[ReactTerm]) -> String {
    let ts: Vec<String> = terms
        .iter()
        .map(|t| {
            let mut s = String::new();
            if let Some(c) = &t.coefficient {
                let _ = write!(s, "{} ", c.text);
            }
            s.push_str(&t.name.name);
            if let Some(i) = &t.index {
                let _ = write!(s, "[{}]", print_expr(i));
            }
            s
        })
        .collect();
    ts.join(" + ")
}

fn exprs_text(es: &[Expr]) -> String {
    es.iter().map(print_expr).collect::<Vec<_>>().join(", ")
}

/// A statement that fits on one line.
fn simple_stmt(stmt: &Stmt) -> String {
    match &stmt.kind {
        StmtKind::Local(decls) => local_text(decls),
        StmtKind::Assign { target, value } => {
            format!("{} = {}", target_text(target), print_expr(value))
        }
        StmtKind::Derivative {
            state,
            order,
            value,
        } => {
            let primes = "'".repeat((*order).max(1) as usize);
            let index = state
                .index
                .as_ref()
                .map(|i| format!("[{}]", print_expr(i)))
                .unwrap_or_default();
            format!("{}{primes}{index} = {}", state.name.name, print_expr(value))
        }
        StmtKind::Expr(e) => print_expr(e),
        StmtKind::Reaction {
            lhs,
            op,
            rhs,
            rates,
        } => match op {
            ReactionOp::Reversible => format!(
                "~ {} <-> {} ({})",
                terms_text(lhs),
                terms_text(rhs),
                exprs_text(rates)
            ),
            ReactionOp::Forward => format!(
                "~ {} -> {} ({})",
                terms_text(lhs),
                terms_text(rhs),
                exprs_text(rates)
            ),
            ReactionOp::Flux => format!("~ {} << ({})", terms_text(lhs), exprs_text(rates)),
        },
        StmtKind::Equation { lhs, rhs } => format!("~ {} = {}", print_expr(lhs), print_expr(rhs)),
        StmtKind::Conserve { lhs, rhs } => {
            format!("CONSERVE {} = {}", terms_text(lhs), print_expr(rhs))
        }
        StmtKind::Compartment {
            index,
            volume,
            states,
        } => {
            let idx = index
                .as_ref()
                .map(|i| format!("{}, ", i.name))
                .unwrap_or_default();
            let names: Vec<&str> = states.iter().map(|s| s.name.as_str()).collect();
            format!(
                "COMPARTMENT {idx}{} {{ {} }}",
                print_expr(volume),
                names.join(" ")
            )
        }
        StmtKind::LongitudinalDiffusion {
            index,
            flux,
            states,
        } => {
            let idx = index
                .as_ref()
                .map(|i| format!("{}, ", i.name))
                .unwrap_or_default();
            let names: Vec<&str> = states.iter().map(|s| s.name.as_str()).collect();
            format!(
                "LONGITUDINAL_DIFFUSION {idx}{} {{ {} }}",
                print_expr(flux),
                names.join(" ")
            )
        }
        StmtKind::Table {
            vars,
            depend,
            from,
            to,
            with,
        } => {
            let mut s = String::from("TABLE");
            if !vars.is_empty() {
                let _ = write!(s, " {}", join_idents(vars));
            }
            if !depend.is_empty() {
                let _ = write!(s, " DEPEND {}", join_idents(depend));
            }
            let _ = write!(
                s,
                " FROM {} TO {} WITH {}",
                print_expr(from),
                print_expr(to),
                print_expr(with)
            );
            s
        }
        StmtKind::Lag { var, by } => format!("LAG {} BY {}", var.name, by.name),
        StmtKind::Watch(items) => {
            let ws: Vec<String> = items
                .iter()
                .map(|(c, f)| format!("({}) {}", print_expr(c), print_expr(f)))
                .collect();
            format!("WATCH {}", ws.join(", "))
        }
        StmtKind::Protect(inner) => format!("PROTECT {}", simple_stmt(inner)),
        StmtKind::MutexLock => "MUTEXLOCK".to_string(),
        StmtKind::MutexUnlock => "MUTEXUNLOCK".to_string(),
        StmtKind::Conductance { name, ion } => match ion {
            Some(i) => format!("CONDUCTANCE {} USEION {}", name.name, i.name),
            None => format!("CONDUCTANCE {}", name.name),
        },
        // Multi-line statements are written by `Printer::stmt`; this is only reached for nested misuse.
        _ => String::new(),
    }
}

fn neuron_stmt(s: &NeuronStmt) -> String {
    match &s.kind {
        NeuronStmtKind::Mechanism { kind, name } => {
            let kw = match kind {
                MechanismKind::Suffix => "SUFFIX",
                MechanismKind::PointProcess => "POINT_PROCESS",
                MechanismKind::ArtificialCell => "ARTIFICIAL_CELL",
            };
            format!("{kw} {}", name.name)
        }
        NeuronStmtKind::UseIon(u) => {
            let mut t = format!("USEION {}", u.ion.name);
            if !u.read.is_empty() {
                let _ = write!(t, " READ {}", join_idents(&u.read));
            }
            if !u.write.is_empty() {
                let _ = write!(t, " WRITE {}", join_idents(&u.write));
            }
            if let Some(v) = &u.valence {
                let _ = write!(t, " VALENCE {}", v.text);
            }
            if let Some(r) = &u.represents {
                let _ = write!(t, " REPRESENTS {r}");
            }
            t
        }
        NeuronStmtKind::Range(l) => format!("RANGE {}", join_idents(l)),
        NeuronStmtKind::Global(l) => format!("GLOBAL {}", join_idents(l)),
        NeuronStmtKind::NonspecificCurrent(l) => format!("NONSPECIFIC_CURRENT {}", join_idents(l)),
        NeuronStmtKind::ElectrodeCurrent(l) => format!("ELECTRODE_CURRENT {}", join_idents(l)),
        NeuronStmtKind::Pointer(l) => format!("POINTER {}", join_idents(l)),
        NeuronStmtKind::BbcorePointer(l) => format!("BBCOREPOINTER {}", join_idents(l)),
        NeuronStmtKind::External(l) => format!("EXTERNAL {}", join_idents(l)),
        NeuronStmtKind::ThreadSafe(l) if l.is_empty() => "THREADSAFE".to_string(),
        NeuronStmtKind::ThreadSafe(l) => format!("THREADSAFE {}", join_idents(l)),
        NeuronStmtKind::Random(l) => format!("RANDOM {}", join_idents(l)),
        NeuronStmtKind::Represents(r) => format!("REPRESENTS {r}"),
    }
}

/// Binding strength of an expression's top operator (atoms bind tightest).
fn expr_prec(e: &Expr) -> u8 {
    match &e.kind {
        ExprKind::Binary { op, .. } => op.precedence(),
        ExprKind::Unary { .. } => UNARY_PRECEDENCE,
        _ => u8::MAX,
    }
}

/// Writes `e`, in parentheses if its top operator binds looser than `min`.
fn write_expr(out: &mut String, e: &Expr, min: u8) {
    let paren = expr_prec(e) < min;
    if paren {
        out.push('(');
    }
    match &e.kind {
        ExprKind::Number { value, unit } => {
            if value.text.starts_with('-') {
                // A negative literal (from a substituted DEFINE) reads back as unary minus.
                let _ = write!(out, "({})", value.text);
            } else {
                out.push_str(&value.text);
            }
            if let Some(u) = unit {
                let _ = write!(out, " {}", unit_text(u));
            }
        }
        ExprKind::Name(n) => out.push_str(&n.name),
        ExprKind::String(s) => {
            let _ = write!(out, "\"{s}\"");
        }
        ExprKind::Index { name, index } => {
            out.push_str(&name.name);
            out.push('[');
            write_expr(out, index, 0);
            out.push(']');
        }
        ExprKind::Call { name, args } => {
            out.push_str(&name.name);
            out.push('(');
            for (i, a) in args.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                write_expr(out, a, 0);
            }
            out.push(')');
        }
        ExprKind::Unary { op, operand } => {
            out.push(match op {
                UnaryOp::Neg => '-',
                UnaryOp::Not => '!',
            });
            write_expr(out, operand, UNARY_PRECEDENCE);
        }
        ExprKind::Binary { op, lhs, rhs } => {
            let p = op.precedence();
            let (lmin, rmin) = if *op == BinaryOp::Pow {
                (p + 1, p)
            } else {
                (p, p + 1)
            };
            write_expr(out, lhs, lmin);
            let _ = write!(out, " {} ", op.symbol());
            write_expr(out, rhs, rmin);
        }
    }
    if paren {
        out.push(')');
    }
}
