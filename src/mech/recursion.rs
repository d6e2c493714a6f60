//! A run-time depth limit for FUNCTIONs and PROCEDUREs that call one another in a cycle.
//!
//! A recursion without a reachable base case (`f = f(x + 1)`, a base case the run's values never
//! reach, `f` → `g` → `f`) would otherwise grow the machine stack until the process aborts. NEURON
//! crashes the same way; sinew stops the run with an error instead.
//!
//! [`guard`] finds the functions that lie on a cycle of the call graph (a function that calls
//! itself, directly or through others) and rewrites only their bodies; every other function and
//! every kernel keeps exactly the IR it had. The functions of one cycle share an internal global,
//! `_recursion_depth_<the cycle's first function>` ([`DEPTH_PREFIX`]), the number of their calls
//! under way. A guarded body becomes
//!
//! ```text
//! depth = depth + 1
//! if depth > limit {
//!     fail(RecursionLimit, <function id>)
//!     depth = inf
//! } else {
//!     <body, with `depth = depth - 1` before every `return`>
//! }
//! depth = depth - 1
//! ```
//!
//! so a call past the limit records [`FailCode::RecursionLimit`] and returns at once (a FUNCTION's
//! value is then 0). Setting the depth to infinity makes every later guarded call of that kernel
//! call return at once too: without it, a function calling itself twice per level would make
//! 2^limit calls before the kernel ends. The simulator reports the first failure and stops the run.
//!
//! The guard is IR, so both back ends execute it alike. The optimiser runs before it
//! (`super::compile`), and it never evaluates calls at compile time: recursive functions are impure
//! there (`super::opt::Purity`) and are neither shared nor moved.
//!
//! The limit is [`RECURSION_LIMIT`] calls, less for a cycle with a function so large that that many
//! of its frames might not fit in [`STACK_BUDGET`] (see [`frame_estimate`]): `sinew` runs on a thread
//! with a 256 MiB stack (`main.rs`). Each guarded function's limit and location are the value and
//! `unit` of the internal global `_recursion_at_<function>` ([`SITE_PREFIX`]).

use super::ir::*;

/// Guarded calls that may be under way at once (less for very large functions, see the module
/// documentation).
pub const RECURSION_LIMIT: u32 = 10_000;

/// The stack the guarded calls of one kernel call may use at most, by [`frame_estimate`].
pub const STACK_BUDGET: usize = 64 << 20;

/// The prefix of the internal global counting the calls under way of one cycle's functions:
/// `_recursion_depth_<the cycle's first function>`.
pub const DEPTH_PREFIX: &str = "_recursion_depth_";

/// The prefix of the internal global holding the limit (its value) and the definition's location
/// (its `unit` field: `file:line:col`) of a guarded function: `_recursion_at_<function>`.
pub const SITE_PREFIX: &str = "_recursion_at_";

/// The functions a body calls directly (in the order met, repeats kept).
pub fn called_functions(body: &[Stmt]) -> Vec<FunctionId> {
    let mut out = Vec::new();
    callees(body, &mut out);
    out
}

/// Appends the functions `body` calls directly to `out`.
fn callees(body: &[Stmt], out: &mut Vec<FunctionId>) {
    fn expr(e: &Expr, out: &mut Vec<FunctionId>) {
        match e {
            Expr::Const(_) => {}
            Expr::Load(p) => place(p, out),
            Expr::Unary(_, a) => expr(a, out),
            Expr::Binary(_, a, b) => {
                expr(a, out);
                expr(b, out);
            }
            Expr::Math(_, args) | Expr::Runtime(_, args) => args.iter().for_each(|a| expr(a, out)),
            Expr::Call(f, args) => {
                out.push(*f);
                args.iter().for_each(|a| expr(a, out));
            }
            Expr::Select(c, a, b) => {
                expr(c, out);
                expr(a, out);
                expr(b, out);
            }
        }
    }
    fn place(p: &Place, out: &mut Vec<FunctionId>) {
        if let Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } = p {
            expr(index, out);
        }
    }
    for s in body {
        match s {
            Stmt::Assign(p, e) => {
                place(p, out);
                expr(e, out);
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                expr(cond, out);
                callees(then, out);
                callees(otherwise, out);
            }
            Stmt::While { cond, body } => {
                expr(cond, out);
                callees(body, out);
            }
            Stmt::Eval(e) => expr(e, out),
            Stmt::SolveDense { a, b, .. } => a.iter().chain(b).for_each(|e| expr(e, out)),
            Stmt::Return => {}
        }
    }
}

/// The call graph: `graph[f]` is what function `f` calls (ids that exist only).
fn call_graph(mech: &Mechanism) -> Vec<Vec<FunctionId>> {
    let n = mech.functions.len();
    mech.functions
        .iter()
        .map(|f| {
            let mut out = Vec::new();
            callees(&f.body, &mut out);
            out.retain(|&c| (c as usize) < n);
            out.sort_unstable();
            out.dedup();
            out
        })
        .collect()
}

/// The functions `from` reaches through one or more calls.
fn reachable(graph: &[Vec<FunctionId>], from: usize) -> Vec<bool> {
    let mut seen = vec![false; graph.len()];
    let mut work: Vec<usize> = graph[from].iter().map(|&c| c as usize).collect();
    while let Some(f) = work.pop() {
        if !seen[f] {
            seen[f] = true;
            work.extend(graph[f].iter().map(|&c| c as usize));
        }
    }
    seen
}

/// For every function: the functions of its call cycle (those it reaches that reach it back, itself
/// included), empty when it is on no cycle.
pub fn cycles(mech: &Mechanism) -> Vec<Vec<FunctionId>> {
    let graph = call_graph(mech);
    let reach: Vec<Vec<bool>> = (0..graph.len()).map(|f| reachable(&graph, f)).collect();
    (0..graph.len())
        .map(|f| {
            if !reach[f][f] {
                return Vec::new();
            }
            (0..graph.len())
                .filter(|&g| reach[f][g] && reach[g][f])
                .map(|g| g as FunctionId)
                .collect()
        })
        .collect()
}

/// A generous bound on the machine stack one call of function `f` takes in either back end, in
/// bytes. The interpreter recurses once per level of expression and statement nesting (measured:
/// about 340 bytes a call plus 115 a level); a JIT frame holds the function's values, those of the
/// small functions it inlines (callees off the cycle, at most 4000 expression nodes) and the
/// matrices of `SolveDense` (measured: under 100 bytes for a small function). Ordinary functions
/// come out at a few KiB, so they get the full [`RECURSION_LIMIT`]; only huge ones get less.
pub fn frame_estimate(mech: &Mechanism, f: FunctionId, cycles: &[Vec<FunctionId>]) -> usize {
    let Some(func) = mech.functions.get(f as usize) else {
        return 0;
    };
    let own = stats(&func.body);
    // What the JIT may inline: the callees off any cycle, transitively.
    let mut inlined = 0;
    let mut seen = vec![false; mech.functions.len()];
    let mut work = Vec::new();
    callees(&func.body, &mut work);
    while let Some(c) = work.pop() {
        let c = c as usize;
        if c >= seen.len() || seen[c] || !cycles.get(c).is_none_or(|m| m.is_empty()) {
            continue;
        }
        seen[c] = true;
        let callee = &mech.functions[c];
        let st = stats(&callee.body);
        inlined += st.nodes + callee.locals.len();
        callees(&callee.body, &mut work);
    }
    1024 + 256 * own.depth
        + 8 * (own.nodes + func.locals.len() + inlined.min(4000))
        + 8 * own.matrix
}

/// Nesting depth, expression nodes and the largest `SolveDense` (entries) of a body.
struct Stats {
    depth: usize,
    nodes: usize,
    matrix: usize,
}

fn stats(body: &[Stmt]) -> Stats {
    fn expr_depth(e: &Expr) -> usize {
        1 + match e {
            Expr::Const(_) => 0,
            Expr::Load(Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. }) => {
                expr_depth(index)
            }
            Expr::Load(_) => 0,
            Expr::Unary(_, a) => expr_depth(a),
            Expr::Binary(_, a, b) => expr_depth(a).max(expr_depth(b)),
            Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
                args.iter().map(expr_depth).max().unwrap_or(0)
            }
            Expr::Select(c, a, b) => expr_depth(c).max(expr_depth(a)).max(expr_depth(b)),
        }
    }
    fn count(e: &Expr) -> usize {
        1 + match e {
            Expr::Const(_) | Expr::Load(_) => 0,
            Expr::Unary(_, a) => count(a),
            Expr::Binary(_, a, b) => count(a) + count(b),
            Expr::Math(_, args) | Expr::Call(_, args) | Expr::Runtime(_, args) => {
                args.iter().map(count).sum()
            }
            Expr::Select(c, a, b) => count(c) + count(a) + count(b),
        }
    }
    let mut out = Stats {
        depth: 0,
        nodes: 0,
        matrix: 0,
    };
    for s in body {
        out.nodes += 1;
        let d = match s {
            Stmt::Assign(p, e) => {
                out.nodes += count(e);
                let index = match p {
                    Place::ColumnIndexed { index, .. } | Place::GlobalIndexed { index, .. } => {
                        out.nodes += count(index);
                        expr_depth(index)
                    }
                    _ => 0,
                };
                expr_depth(e).max(index)
            }
            Stmt::Eval(e) => {
                out.nodes += count(e);
                expr_depth(e)
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => {
                let (t, o) = (stats(then), stats(otherwise));
                out.nodes += count(cond) + t.nodes + o.nodes;
                out.matrix = out.matrix.max(t.matrix).max(o.matrix);
                expr_depth(cond).max(t.depth).max(o.depth)
            }
            Stmt::While { cond, body } => {
                let b = stats(body);
                out.nodes += count(cond) + b.nodes;
                out.matrix = out.matrix.max(b.matrix);
                expr_depth(cond).max(b.depth)
            }
            Stmt::SolveDense { a, b, .. } => {
                out.nodes += a.iter().chain(b).map(count).sum::<usize>();
                out.matrix = out.matrix.max(a.len() + b.len());
                a.iter().chain(b).map(expr_depth).max().unwrap_or(0)
            }
            Stmt::Return => 0,
        };
        out.depth = out.depth.max(d + 1);
    }
    out
}

/// Guards every function of `mech` that lies on a call cycle (see the module documentation);
/// `site(name)` says where the FUNCTION or PROCEDURE `name` is defined (`file:line:col`), for the
/// message. A mechanism without call cycles is left exactly as it is.
pub fn guard(mech: &mut Mechanism, site: &dyn Fn(&str) -> Option<String>) {
    let cycles = cycles(mech);
    let mut done = vec![false; cycles.len()];
    for first in 0..cycles.len() {
        if cycles[first].is_empty() || done[first] {
            continue;
        }
        let members = cycles[first].clone();
        let largest = members
            .iter()
            .map(|&f| frame_estimate(mech, f, &cycles))
            .max()
            .unwrap_or(1);
        let limit = (STACK_BUDGET / largest.max(1)).clamp(1, RECURSION_LIMIT as usize) as f64;
        let depth = mech.globals.len() as GlobalId;
        mech.globals.push(Global {
            name: format!("{DEPTH_PREFIX}{}", mech.functions[first].name),
            class: VarClass::Internal,
            value: 0.0,
            unit: None,
            array_len: 0,
        });
        for &f in &members {
            let f = f as usize;
            done[f] = true;
            let name = mech.functions[f].name.clone();
            mech.globals.push(Global {
                name: format!("{SITE_PREFIX}{name}"),
                class: VarClass::Internal,
                value: limit,
                unit: site(source_name(&name)),
                array_len: 0,
            });
            let body = std::mem::take(&mut mech.functions[f].body);
            mech.functions[f].body = guarded_body(body, depth, f as FunctionId, limit);
        }
    }
}

/// The name a function has in the .mod file: a TABLE'd FUNCTION `f`'s own body is the IR function
/// `_f_f` (lowering turns `f` into the table lookup).
pub fn source_name(ir_name: &str) -> &str {
    ir_name.strip_prefix("_f_").unwrap_or(ir_name)
}

fn guarded_body(body: Vec<Stmt>, depth: GlobalId, id: FunctionId, limit: f64) -> Vec<Stmt> {
    let g = || Expr::Load(Place::Global(depth));
    let step = |op| {
        Stmt::Assign(
            Place::Global(depth),
            Expr::Binary(op, Box::new(g()), Box::new(Expr::Const(1.0))),
        )
    };
    let fail = vec![
        Stmt::Eval(Expr::Runtime(
            RuntimeFn::Fail,
            vec![
                Expr::Const(FailCode::RecursionLimit as u32 as f64),
                Expr::Const(id as f64),
            ],
        )),
        Stmt::Assign(Place::Global(depth), Expr::Const(f64::INFINITY)),
    ];
    vec![
        step(BinaryOp::Add),
        Stmt::If {
            cond: Expr::Binary(BinaryOp::Gt, Box::new(g()), Box::new(Expr::Const(limit))),
            then: fail,
            otherwise: count_out_before_returns(body, &step(BinaryOp::Sub)),
        },
        step(BinaryOp::Sub),
    ]
}

/// `body` with `leave` before every `return` (a `return` leaves the function from wherever it is).
fn count_out_before_returns(body: Vec<Stmt>, leave: &Stmt) -> Vec<Stmt> {
    let mut out = Vec::with_capacity(body.len());
    for s in body {
        match s {
            Stmt::Return => {
                out.push(leave.clone());
                out.push(Stmt::Return);
            }
            Stmt::If {
                cond,
                then,
                otherwise,
            } => out.push(Stmt::If {
                cond,
                then: count_out_before_returns(then, leave),
                otherwise: count_out_before_returns(otherwise, leave),
            }),
            Stmt::While { cond, body } => out.push(Stmt::While {
                cond,
                body: count_out_before_returns(body, leave),
            }),
            other => out.push(other),
        }
    }
    out
}

/// What the simulator says when a kernel failed with [`FailCode::RecursionLimit`] and `value`:
/// which FUNCTION or PROCEDURE, its limit, where it is defined and the cycle it is on.
pub fn describe_failure(mech: &Mechanism, value: f64) -> String {
    let Some(f) = mech.functions.get(value as usize) else {
        return format!("a FUNCTION or PROCEDURE recursed too deeply (function {value})");
    };
    let keyword = |f: &Function| {
        if f.result.is_some() {
            "FUNCTION"
        } else {
            "PROCEDURE"
        }
    };
    let name = source_name(&f.name);
    let site = mech
        .globals
        .iter()
        .find(|g| g.name.strip_prefix(SITE_PREFIX) == Some(f.name.as_str()));
    let limit = site.map(|g| g.value).unwrap_or(RECURSION_LIMIT as f64);
    let at = site
        .and_then(|g| g.unit.as_deref())
        .map(|u| format!(" ({u})"))
        .unwrap_or_default();
    let cycle = cycles(mech)
        .get(value as usize)
        .map(|c| {
            c.iter()
                .filter(|&&g| g as usize != value as usize)
                .filter_map(|&g| mech.functions.get(g as usize))
                .map(|g| source_name(&g.name).to_string())
                .filter(|g| g != name)
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    let through = if cycle.is_empty() {
        String::new()
    } else {
        format!(", through {}", cycle.join(", "))
    };
    format!(
        "{} {name} recursed deeper than {limit} calls{at}{through}; a recursion without a \
         reachable base case?",
        keyword(f)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn function(name: &str, body: Vec<Stmt>) -> Function {
        Function {
            name: name.into(),
            params: 1,
            locals: vec!["x".into(), name.into()],
            result: Some(1),
            body,
        }
    }

    fn call(f: FunctionId) -> Stmt {
        Stmt::Assign(
            Place::Local(1),
            Expr::Call(f, vec![Expr::Load(Place::Local(0))]),
        )
    }

    fn mechanism(functions: Vec<Function>) -> Mechanism {
        Mechanism {
            name: "m".into(),
            kind: MechanismKind::Density,
            columns: vec![],
            globals: vec![],
            ions: vec![],
            pointers: vec![],
            functions,
            kernels: vec![],
            net_receive_args: 0,
            electrode_current: false,
            halve_dt_for_second_order: false,
            second_order_extrapolated_by: None,
            second_order_extrapolation: false,
            randoms: vec![],
        }
    }

    #[test]
    fn only_functions_on_a_cycle_are_guarded() {
        // 0 → 1 → 0 is a cycle, 2 calls itself, 3 calls 0 but is not on a cycle, 4 calls nothing.
        let mut m = mechanism(vec![
            function("f", vec![call(1)]),
            function("g", vec![call(0), Stmt::Return]),
            function("h", vec![call(2)]),
            function("k", vec![call(0)]),
            function("leaf", vec![]),
        ]);
        let before = m.clone();
        assert_eq!(
            cycles(&m),
            vec![vec![0, 1], vec![0, 1], vec![2], vec![], vec![]]
        );
        guard(&mut m, &|name| Some(format!("m.mod:{}:1", name.len())));
        for f in [3, 4] {
            assert_eq!(m.functions[f], before.functions[f]);
        }
        for f in [0, 1, 2] {
            assert_ne!(m.functions[f].body, before.functions[f].body);
        }
        let names: Vec<&str> = m.globals.iter().map(|g| g.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "_recursion_depth_f",
                "_recursion_at_f",
                "_recursion_at_g",
                "_recursion_depth_h",
                "_recursion_at_h"
            ]
        );
        assert_eq!(
            describe_failure(&m, 1.0),
            "FUNCTION g recursed deeper than 10000 calls (m.mod:1:1), through f; a recursion \
             without a reachable base case?"
        );
    }

    #[test]
    fn a_huge_function_gets_a_lower_limit() {
        // f = f(x) + 1 + 1 + … (900 additions, nested 900 deep around the call)
        let mut e = Expr::Call(0, vec![Expr::Load(Place::Local(0))]);
        for _ in 0..900 {
            e = Expr::Binary(BinaryOp::Add, Box::new(e), Box::new(Expr::Const(1.0)));
        }
        let mut m = mechanism(vec![function("f", vec![Stmt::Assign(Place::Local(1), e)])]);
        guard(&mut m, &|_| None);
        let limit = m.globals[1].value;
        // the interpreter was measured at about 100 KiB a call for this one
        assert!(
            limit < 1000.0 && limit * 100e3 < STACK_BUDGET as f64,
            "{limit}"
        );
        assert!(describe_failure(&m, 0.0).contains(&format!("deeper than {limit} calls;")));
    }

    #[test]
    fn a_mechanism_without_cycles_is_unchanged() {
        let mut m = mechanism(vec![function("f", vec![call(1)]), function("g", vec![])]);
        let before = m.clone();
        guard(&mut m, &|_| None);
        assert_eq!(m, before);
    }

    #[test]
    fn every_return_counts_out() {
        let body = vec![
            Stmt::If {
                cond: Expr::Const(1.0),
                then: vec![Stmt::Return],
                otherwise: vec![],
            },
            Stmt::While {
                cond: Expr::Const(1.0),
                body: vec![Stmt::Return],
            },
            Stmt::Return,
        ];
        let leave = Stmt::Eval(Expr::Const(7.0));
        let out = count_out_before_returns(body, &leave);
        fn returns_have_leave(body: &[Stmt], leave: &Stmt) -> usize {
            let mut n = 0;
            for (k, s) in body.iter().enumerate() {
                match s {
                    Stmt::Return => {
                        assert_eq!(&body[k - 1], leave);
                        n += 1;
                    }
                    Stmt::If {
                        then, otherwise, ..
                    } => {
                        n += returns_have_leave(then, leave) + returns_have_leave(otherwise, leave)
                    }
                    Stmt::While { body, .. } => n += returns_have_leave(body, leave),
                    _ => {}
                }
            }
            n
        }
        assert_eq!(returns_have_leave(&out, &leave), 3);
    }
}
