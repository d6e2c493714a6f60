//! The IR as small readable text (`sinew compile --emit ir`, insta snapshots). Places print by name:
//! `col.m`, `glob.usetable_hh`, `node.v`, `ion.na.e`, `ptr.Vd`, `arg0`, `%name` for locals.

use super::ir::*;
use std::fmt::Write;

pub fn print_mechanism(m: &Mechanism) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "mechanism {} ({:?})", m.name, m.kind);
    if m.electrode_current {
        let _ = writeln!(out, "  electrode_current");
    }
    if m.halve_dt_for_second_order {
        let _ = writeln!(out, "  halve_dt_for_second_order");
    }
    if m.net_receive_args > 0 {
        let _ = writeln!(out, "  net_receive_args {}", m.net_receive_args);
    }
    for (i, ion) in m.ions.iter().enumerate() {
        let _ = writeln!(
            out,
            "  ion {i} {} valence {} read {:?} write {:?}",
            ion.ion, ion.valence, ion.reads, ion.writes
        );
    }
    for (i, c) in m.columns.iter().enumerate() {
        if c.array_len == 0 && c.name.contains('[') {
            continue;
        }
        let arr = if c.array_len > 0 {
            format!("[{}]", c.array_len)
        } else {
            String::new()
        };
        let range = if c.range { " range" } else { "" };
        let _ = writeln!(
            out,
            "  column {i} {}{arr} {:?}{range} = {:?}",
            c.name, c.class, c.default
        );
    }
    for (i, g) in m.globals.iter().enumerate() {
        if g.array_len == 0 && g.name.contains('[') {
            continue;
        }
        let arr = if g.array_len > 0 {
            format!("[{}]", g.array_len)
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "  global {i} {}{arr} {:?} = {:?}",
            g.name, g.class, g.value
        );
    }
    for (i, p) in m.pointers.iter().enumerate() {
        let _ = writeln!(out, "  pointer {i} {}", p.name);
    }
    for f in &m.functions {
        let params: Vec<&str> = f
            .locals
            .iter()
            .take(f.params as usize)
            .map(|s| s.as_str())
            .collect();
        let kind = if f.result.is_some() {
            "function"
        } else {
            "procedure"
        };
        let _ = writeln!(out, "\n{kind} {}({})", f.name, params.join(", "));
        let p = Printer {
            m,
            locals: &f.locals,
        };
        p.block(&mut out, &f.body, 1);
    }
    for (kind, k) in &m.kernels {
        let _ = writeln!(out, "\nkernel {kind:?}");
        let p = Printer {
            m,
            locals: &k.locals,
        };
        p.block(&mut out, &k.body, 1);
    }
    out
}

struct Printer<'a> {
    m: &'a Mechanism,
    locals: &'a [String],
}

impl Printer<'_> {
    fn block(&self, out: &mut String, body: &[Stmt], depth: usize) {
        for s in body {
            self.stmt(out, s, depth);
        }
    }

    fn stmt(&self, out: &mut String, s: &Stmt, depth: usize) {
        let pad = "  ".repeat(depth);
        match s {
            Stmt::Assign(p, e) => {
                let _ = writeln!(out, "{pad}{} = {}", self.place(p), self.expr(e));
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let _ = writeln!(out, "{pad}if {} {{", self.expr(cond));
                self.block(out, then, depth + 1);
                if !otherwise.is_empty() {
                    let _ = writeln!(out, "{pad}}} else {{");
                    self.block(out, otherwise, depth + 1);
                }
                let _ = writeln!(out, "{pad}}}");
            }
            Stmt::While { cond, body } => {
                let _ = writeln!(out, "{pad}while {} {{", self.expr(cond));
                self.block(out, body, depth + 1);
                let _ = writeln!(out, "{pad}}}");
            }
            Stmt::Eval(e) => {
                let _ = writeln!(out, "{pad}{}", self.expr(e));
            }
            Stmt::SolveDense { n, a, b, out: o } => {
                let outs: Vec<String> = o.iter().map(|l| self.local(*l)).collect();
                let _ = writeln!(out, "{pad}[{}] = solve_dense({n}) {{", outs.join(", "));
                for r in 0..*n as usize {
                    let row: Vec<String> = (0..*n as usize)
                        .map(|k| self.expr(&a[r * *n as usize + k]))
                        .collect();
                    let _ = writeln!(out, "{pad}  [{}] | {}", row.join(", "), self.expr(&b[r]));
                }
                let _ = writeln!(out, "{pad}}}");
            }
            Stmt::Return => {
                let _ = writeln!(out, "{pad}return");
            }
        }
    }

    fn local(&self, l: LocalId) -> String {
        match self.locals.get(l as usize) {
            Some(n) => format!("%{n}.{l}"),
            None => format!("%{l}"),
        }
    }

    fn place(&self, p: &Place) -> String {
        let col = |c: ColumnId| {
            self.m
                .columns
                .get(c as usize)
                .map(|c| c.name.clone())
                .unwrap_or_else(|| format!("?{c}"))
        };
        let glob = |g: GlobalId| {
            self.m
                .globals
                .get(g as usize)
                .map(|g| g.name.clone())
                .unwrap_or_else(|| format!("?{g}"))
        };
        match p {
            Place::Local(l) => self.local(*l),
            Place::Column(c) => format!("col.{}", col(*c)),
            Place::ColumnIndexed { base, index, .. } => {
                format!("col.{}[{}]", col(*base), self.expr(index))
            }
            Place::Global(g) => format!("glob.{}", glob(*g)),
            Place::GlobalIndexed { base, index, .. } => {
                format!("glob.{}[{}]", glob(*base), self.expr(index))
            }
            Place::Node(f) => format!("node.{}", format!("{f:?}").to_lowercase()),
            Place::Ion { slot, field } => {
                let ion = self
                    .m
                    .ions
                    .get(*slot as usize)
                    .map(|i| i.ion.as_str())
                    .unwrap_or("?");
                format!("ion.{ion}.{}", format!("{field:?}").to_lowercase())
            }
            Place::Pointer(k) => format!(
                "ptr.{}",
                self.m
                    .pointers
                    .get(*k as usize)
                    .map(|p| p.name.as_str())
                    .unwrap_or("?")
            ),
            Place::NetArg(k) => format!("arg{k}"),
            Place::Time => "t".into(),
            Place::Dt => "dt".into(),
            Place::Celsius => "celsius".into(),
            Place::Flag => "flag".into(),
        }
    }

    fn expr(&self, e: &Expr) -> String {
        match e {
            Expr::Const(x) => format!("{x:?}"),
            Expr::Load(p) => self.place(p),
            Expr::Unary(UnaryOp::Neg, a) => format!("-{}", self.atom(a)),
            Expr::Unary(UnaryOp::Not, a) => format!("!{}", self.atom(a)),
            Expr::Binary(op, a, b) => {
                let sym = match op {
                    BinaryOp::Add => "+",
                    BinaryOp::Sub => "-",
                    BinaryOp::Mul => "*",
                    BinaryOp::Div => "/",
                    BinaryOp::Pow => "^",
                    BinaryOp::Lt => "<",
                    BinaryOp::Le => "<=",
                    BinaryOp::Gt => ">",
                    BinaryOp::Ge => ">=",
                    BinaryOp::Eq => "==",
                    BinaryOp::Ne => "!=",
                    BinaryOp::And => "&&",
                    BinaryOp::Or => "||",
                };
                format!("({} {sym} {})", self.expr(a), self.expr(b))
            }
            Expr::Math(f, args) => {
                format!("{}({})", format!("{f:?}").to_lowercase(), self.args(args))
            }
            Expr::Call(id, args) => {
                let name = self
                    .m
                    .functions
                    .get(*id as usize)
                    .map(|f| f.name.as_str())
                    .unwrap_or("?");
                format!("call {name}({})", self.args(args))
            }
            Expr::Select(c, a, b) => format!(
                "select({}, {}, {})",
                self.expr(c),
                self.expr(a),
                self.expr(b)
            ),
            Expr::Runtime(f, args) => format!("rt.{f:?}({})", self.args(args)),
        }
    }

    fn atom(&self, e: &Expr) -> String {
        self.expr(e)
    }

    fn args(&self, args: &[Expr]) -> String {
        args.iter()
            .map(|a| self.expr(a))
            .collect::<Vec<_>>()
            .join(", ")
    }
}
