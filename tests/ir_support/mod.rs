//! Hand-built kernel IR for the optimisation tests: expression shorthands and a one-kernel density
//! mechanism around a given State body.
#![allow(dead_code)]

use sinew::mech::ir::*;

pub fn c(x: f64) -> Expr {
    Expr::Const(x)
}
pub fn col(k: u32) -> Expr {
    Expr::Load(Place::Column(k))
}
pub fn local(k: u32) -> Expr {
    Expr::Load(Place::Local(k))
}
pub fn bin(op: BinaryOp, a: Expr, b: Expr) -> Expr {
    Expr::Binary(op, Box::new(a), Box::new(b))
}

/// An ASSIGNED RANGE column.
pub fn column(name: &str) -> Column {
    Column {
        name: name.into(),
        class: VarClass::Assigned,
        range: true,
        default: 0.0,
        unit: None,
        array_len: 0,
    }
}

/// A density mechanism with the given columns, one POINTER `p`, the given functions and one State
/// kernel with `locals` locals.
pub fn mechanism(
    columns: Vec<Column>,
    locals: usize,
    body: Vec<Stmt>,
    functions: Vec<Function>,
) -> Mechanism {
    Mechanism {
        name: "t".into(),
        kind: MechanismKind::Density,
        columns,
        globals: vec![],
        ions: vec![],
        pointers: vec![PointerSlot { name: "p".into() }],
        functions,
        kernels: vec![(
            KernelKind::State,
            Kernel {
                name: "state".into(),
                locals: (0..locals).map(|k| format!("l{k}")).collect(),
                body,
            },
        )],
        net_receive_args: 0,
        electrode_current: false,
        halve_dt_for_second_order: false,
        second_order_extrapolated_by: None,
        second_order_extrapolation: false,
        randoms: vec![],
    }
}
