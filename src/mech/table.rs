//! TABLE: a FUNCTION or PROCEDURE of one argument whose results are tabulated on a grid and
//! interpolated, with NEURON's exact arithmetic so results are bit-identical:
//!
//! - built on first use and again whenever a DEPEND variable differs from its value at the last build
//!   (and only while `usetable_<suffix>` ≠ 0, its default being 1);
//! - `dx = (hi - lo)/n`, `mfac = 1/dx`, points `x = lo; x += dx` (accumulated, not `lo + i·dx`);
//! - lookup `xi = mfac·(arg - lo)`: NaN → every output NaN; `xi ≤ 0` → first entry; `xi ≥ n` → last;
//!   else `i = (int) xi`, `θ = xi - i`, `t[i] + θ·(t[i+1] - t[i])`.
//!
//! The tabled function becomes two IR functions: the original body (`_f_<name>`) and the public one
//! built here, which checks, builds and looks up.

use super::ir::{BinaryOp, Expr, Function, FunctionId, GlobalId, LocalId, MathFn, Place, Stmt};
use super::solve::{bin, c, load};

pub struct TableSpec {
    pub name: String,
    /// FUNCTION (tables its value) or PROCEDURE (tables `outputs`).
    pub is_function: bool,
    /// The PROCEDURE's tabled variables.
    pub outputs: Vec<Place>,
    /// First global of each table (one per output, or one for a FUNCTION), `n + 1` long.
    pub tables: Vec<GlobalId>,
    pub n: u32,
    pub lo: Expr,
    pub hi: Expr,
    /// Each DEPEND variable and the global holding its value at the last build.
    pub depend: Vec<(Place, GlobalId)>,
    pub tmin: GlobalId,
    pub mfac: GlobalId,
    /// 1 until the first build.
    pub maktable: GlobalId,
    pub usetable: GlobalId,
    /// The original body, `_f_<name>`.
    pub inner: FunctionId,
    pub param_name: String,
}

pub fn table_function(spec: &TableSpec) -> Function {
    let g = |id: GlobalId| Place::Global(id);
    let mut locals = vec![spec.param_name.clone()];
    let mut local = |name: &str| {
        locals.push(name.to_string());
        (locals.len() - 1) as LocalId
    };
    let result = if spec.is_function {
        Some(local(&spec.name))
    } else {
        None
    };
    let (tmax, dx, i, x, xi, theta) = (
        local("_tmax"),
        local("_dx"),
        local("_i"),
        local("_x"),
        local("_xi"),
        local("_theta"),
    );
    let l = |id: LocalId| Place::Local(id);
    let arg = load(&l(0));
    let n = spec.n as f64;
    let entry = |table: GlobalId, index: Expr| {
        load(&Place::GlobalIndexed {
            base: table,
            len: spec.n + 1,
            index: Box::new(index),
        })
    };
    let outputs: Vec<Place> = if spec.is_function {
        vec![l(result.unwrap())]
    } else {
        spec.outputs.clone()
    };

    // Untabled: call the original.
    let call_inner = |x: Expr| Expr::Call(spec.inner, vec![x]);
    let direct = match result {
        Some(r) => vec![Stmt::Assign(l(r), call_inner(arg.clone()))],
        None => vec![Stmt::Eval(call_inner(arg.clone()))],
    };

    // Build.
    let mut fill = Vec::new();
    if spec.is_function {
        let index = Box::new(load(&l(i)));
        fill.push(Stmt::Assign(
            Place::GlobalIndexed {
                base: spec.tables[0],
                len: spec.n + 1,
                index,
            },
            call_inner(load(&l(x))),
        ));
    } else {
        fill.push(Stmt::Eval(call_inner(load(&l(x)))));
        for (out, &table) in spec.outputs.iter().zip(&spec.tables) {
            let index = Box::new(load(&l(i)));
            fill.push(Stmt::Assign(
                Place::GlobalIndexed {
                    base: table,
                    len: spec.n + 1,
                    index,
                },
                load(out),
            ));
        }
    }
    fill.push(Stmt::Assign(
        l(x),
        bin(BinaryOp::Add, load(&l(x)), load(&l(dx))),
    ));
    fill.push(Stmt::Assign(l(i), bin(BinaryOp::Add, load(&l(i)), c(1.0))));
    let mut build = vec![
        Stmt::Assign(g(spec.maktable), c(0.0)),
        Stmt::Assign(g(spec.tmin), spec.lo.clone()),
        Stmt::Assign(l(tmax), spec.hi.clone()),
        Stmt::Assign(
            l(dx),
            bin(
                BinaryOp::Div,
                bin(BinaryOp::Sub, load(&l(tmax)), load(&g(spec.tmin))),
                c(n),
            ),
        ),
        Stmt::Assign(g(spec.mfac), bin(BinaryOp::Div, c(1.0), load(&l(dx)))),
        Stmt::Assign(l(i), c(0.0)),
        Stmt::Assign(l(x), load(&g(spec.tmin))),
        Stmt::While {
            cond: bin(BinaryOp::Lt, load(&l(i)), c(n + 1.0)),
            body: fill,
        },
    ];
    for (dep, saved) in &spec.depend {
        build.push(Stmt::Assign(g(*saved), load(dep)));
    }
    let mut stale = bin(BinaryOp::Ne, load(&g(spec.maktable)), c(0.0));
    for (dep, saved) in &spec.depend {
        stale = bin(
            BinaryOp::Or,
            stale,
            bin(BinaryOp::Ne, load(&g(*saved)), load(dep)),
        );
    }

    // Look up.
    let set_all = |value: &dyn Fn(GlobalId) -> Expr| -> Vec<Stmt> {
        let tables: Vec<GlobalId> = spec.tables.clone();
        outputs
            .iter()
            .zip(tables)
            .map(|(o, t)| Stmt::Assign(o.clone(), value(t)))
            .collect()
    };
    let interpolate = {
        let mut s = vec![
            Stmt::Assign(l(i), Expr::Math(MathFn::Floor, vec![load(&l(xi))])),
            Stmt::Assign(l(theta), bin(BinaryOp::Sub, load(&l(xi)), load(&l(i)))),
        ];
        s.extend(set_all(&|t| {
            let lo = entry(t, load(&l(i)));
            let hi = entry(t, bin(BinaryOp::Add, load(&l(i)), c(1.0)));
            bin(
                BinaryOp::Add,
                lo.clone(),
                bin(BinaryOp::Mul, load(&l(theta)), bin(BinaryOp::Sub, hi, lo)),
            )
        }));
        s
    };
    let lookup = vec![
        Stmt::If {
            cond: stale,
            then: build,
            otherwise: vec![],
        },
        Stmt::Assign(
            l(xi),
            bin(
                BinaryOp::Mul,
                load(&g(spec.mfac)),
                bin(BinaryOp::Sub, arg, load(&g(spec.tmin))),
            ),
        ),
        Stmt::If {
            cond: bin(BinaryOp::Ne, load(&l(xi)), load(&l(xi))),
            then: set_all(&|_| load(&l(xi))),
            otherwise: vec![Stmt::If {
                cond: bin(BinaryOp::Le, load(&l(xi)), c(0.0)),
                then: set_all(&|t| entry(t, c(0.0))),
                otherwise: vec![Stmt::If {
                    cond: bin(BinaryOp::Ge, load(&l(xi)), c(n)),
                    then: set_all(&|t| entry(t, c(n))),
                    otherwise: interpolate,
                }],
            }],
        },
    ];
    let body = vec![Stmt::If {
        cond: bin(BinaryOp::Eq, load(&g(spec.usetable)), c(0.0)),
        then: direct,
        otherwise: lookup,
    }];
    Function {
        name: spec.name.clone(),
        params: 1,
        locals,
        result,
        body,
    }
}
