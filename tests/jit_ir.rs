//! Hand-built IR for the constructs the shipped .mod files exercise little or not at all: recursion,
//! `while`, early `return`, arrays with out-of-range indices (NaN included), dense solves (singular
//! too), runtime calls, pointers, NET_RECEIVE, writes to t/dt. Each mechanism runs through the JIT
//! (scalar and auto) and the interpreter on random data; the results and runtime calls must agree
//! bit for bit.

use sinew::jit::harness::{Instances, Recorder, Rng, agree};
use sinew::jit::{JitOptions, compile};
use sinew::mech::interp::Interpreted;
use sinew::mech::ir::*;

fn c(x: f64) -> Expr {
    Expr::Const(x)
}
fn ld(p: Place) -> Expr {
    Expr::Load(p)
}
fn bin(op: BinaryOp, a: Expr, b: Expr) -> Expr {
    Expr::Binary(op, Box::new(a), Box::new(b))
}
fn local(l: u32) -> Place {
    Place::Local(l)
}
fn col(k: u32) -> Place {
    Place::Column(k)
}

fn column(name: &str, class: VarClass, len: u32) -> Column {
    Column {
        name: name.into(),
        class,
        range: true,
        default: 0.0,
        unit: None,
        array_len: len,
    }
}

fn mechanism(
    columns: Vec<Column>,
    functions: Vec<Function>,
    kernels: Vec<(KernelKind, Kernel)>,
) -> Mechanism {
    Mechanism {
        name: "handmade".into(),
        kind: MechanismKind::PointProcess,
        columns,
        globals: vec![
            Global {
                name: "g0".into(),
                class: VarClass::Parameter,
                value: 2.5,
                unit: None,
                array_len: 3,
            },
            Global {
                name: "g0[1]".into(),
                class: VarClass::Parameter,
                value: -1.0,
                unit: None,
                array_len: 0,
            },
            Global {
                name: "g0[2]".into(),
                class: VarClass::Parameter,
                value: 0.5,
                unit: None,
                array_len: 0,
            },
            Global {
                name: "w".into(),
                class: VarClass::Assigned,
                value: 0.0,
                unit: None,
                array_len: 1,
            },
        ],
        ions: vec![IonUse {
            ion: "na".into(),
            valence: 1.0,
            reads: vec![IonField::E],
            writes: vec![IonField::I],
        }],
        pointers: vec![PointerSlot { name: "p".into() }],
        functions,
        kernels,
        net_receive_args: 2,
        electrode_current: false,
        halve_dt_for_second_order: false,
        second_order_extrapolated_by: None,
        second_order_extrapolation: false,
        randoms: vec![],
    }
}

fn kernel(locals: usize, body: Vec<Stmt>) -> Kernel {
    Kernel {
        name: "k".into(),
        locals: (0..locals).map(|k| format!("l{k}")).collect(),
        body,
    }
}

/// Runs every kernel on fresh random data through the interpreter and both JIT variants.
fn check(m: &Mechanism) {
    let interp = Interpreted::new(m.clone());
    let scalar = compile(m, &JitOptions::scalar()).unwrap_or_else(|e| panic!("{e}"));
    let auto = compile(m, &JitOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    for seed in 1..=6 {
        for (kind, _) in &m.kernels {
            let mut rng = Rng::new(seed);
            let count = 4 + seed as usize % 3;
            let base = Instances::random(m, count, &mut rng);
            let instance = if matches!(kind, KernelKind::NetReceive) {
                count - 1
            } else {
                0
            };
            let mut want = base.clone();
            let mut rw = Recorder::default();
            want.run(&interp, *kind, instance, &mut rw);
            let mut want_by_instance = rw.calls.clone();
            want_by_instance.sort_by_key(|c| c.instance);
            for (label, exe) in [("scalar", &scalar), ("auto", &auto)] {
                let mut got = base.clone();
                let mut rg = Recorder::default();
                got.run(exe, *kind, instance, &mut rg);
                // A vectorised kernel reports two instances' failures lane by lane: the same reports
                // per instance, interleaved differently (documented in jit::vector).
                let want_calls = if exe.vectorised.contains(kind) {
                    rg.calls.sort_by_key(|c| c.instance);
                    &want_by_instance
                } else {
                    &rw.calls
                };
                for ((name, x), (_, y)) in want.values(m).iter().zip(got.values(m)) {
                    assert!(
                        agree(*x, y, 0.0),
                        "{label} {kind:?} seed {seed}: {name}: interpreter {x:e}, JIT {y:e}"
                    );
                }
                assert_eq!(
                    want_calls.len(),
                    rg.calls.len(),
                    "{label} {kind:?}: {:?} vs {:?}",
                    want_calls,
                    rg.calls
                );
                for (a, b) in want_calls.iter().zip(&rg.calls) {
                    assert!(
                        a.what == b.what
                            && a.instance == b.instance
                            && a.args.iter().zip(&b.args).all(|(x, y)| agree(*x, *y, 0.0)),
                        "{label} {kind:?}: {a:?} vs {b:?}"
                    );
                }
            }
        }
    }
}

/// fact(n) = n <= 1 ? 1 : n * fact(n - 1), recursive, with an early return.
fn factorial() -> Function {
    Function {
        name: "fact".into(),
        params: 1,
        locals: vec!["n".into(), "fact".into()],
        result: Some(1),
        body: vec![
            Stmt::If {
                cond: bin(BinaryOp::Le, ld(local(0)), c(1.0)),
                then: vec![Stmt::Assign(local(1), c(1.0)), Stmt::Return],
                otherwise: vec![],
            },
            Stmt::Assign(
                local(1),
                bin(
                    BinaryOp::Mul,
                    ld(local(0)),
                    Expr::Call(0, vec![bin(BinaryOp::Sub, ld(local(0)), c(1.0))]),
                ),
            ),
        ],
    }
}

#[test]
fn recursion_loops_and_selects() {
    // x = floor(5 * column0); y = fact(x); while (i < x) { s += i ^ 1.5; i += 1 }; column1 = y + s
    let body = vec![
        Stmt::Assign(
            local(0),
            Expr::Math(
                MathFn::Floor,
                vec![bin(
                    BinaryOp::Mul,
                    c(5.0),
                    Expr::Math(MathFn::Fabs, vec![ld(col(0))]),
                )],
            ),
        ),
        Stmt::Assign(local(1), Expr::Call(0, vec![ld(local(0))])),
        Stmt::While {
            cond: bin(BinaryOp::Lt, ld(local(2)), ld(local(0))),
            body: vec![
                Stmt::Assign(
                    local(3),
                    bin(
                        BinaryOp::Add,
                        ld(local(3)),
                        bin(BinaryOp::Pow, ld(local(2)), c(1.5)),
                    ),
                ),
                Stmt::Assign(local(2), bin(BinaryOp::Add, ld(local(2)), c(1.0))),
            ],
        },
        Stmt::Assign(
            col(1),
            Expr::Select(
                Box::new(bin(
                    BinaryOp::And,
                    ld(col(0)),
                    bin(BinaryOp::Ne, ld(col(2)), ld(col(2))),
                )),
                Box::new(c(-7.0)),
                Box::new(bin(BinaryOp::Add, ld(local(1)), ld(local(3)))),
            ),
        ),
        // Comparisons with NaN: col2 = 0/0 makes every ordered comparison false.
        Stmt::Assign(local(4), bin(BinaryOp::Div, c(0.0), ld(col(3)))),
        Stmt::Assign(
            col(2),
            bin(
                BinaryOp::Add,
                bin(
                    BinaryOp::Or,
                    bin(BinaryOp::Lt, ld(local(4)), c(1.0)),
                    bin(BinaryOp::Ge, ld(local(4)), c(1.0)),
                ),
                Expr::Unary(
                    UnaryOp::Not,
                    Box::new(bin(BinaryOp::Eq, ld(local(4)), ld(local(4)))),
                ),
            ),
        ),
        Stmt::Assign(
            col(3),
            Expr::Math(
                MathFn::Atan2,
                vec![ld(col(0)), Expr::Math(MathFn::Exp, vec![ld(col(1))])],
            ),
        ),
    ];
    let m = mechanism(
        ["a", "b", "c", "d"]
            .iter()
            .map(|n| column(n, VarClass::Assigned, 1))
            .collect(),
        vec![factorial()],
        vec![(KernelKind::State, kernel(5, body))],
    );
    check(&m);
}

#[test]
fn arrays_with_checked_indices() {
    // arr[3] at columns 1..4; index = 4 * column0 - 1 (in [-5, 3): some instances fail), and a NaN
    // index; global array read with a computed index; a write through an out-of-range index.
    let idx = bin(
        BinaryOp::Sub,
        bin(BinaryOp::Mul, c(4.0), ld(col(0))),
        c(1.0),
    );
    let body = vec![
        Stmt::Assign(
            Place::ColumnIndexed {
                base: 1,
                len: 3,
                index: Box::new(idx.clone()),
            },
            ld(col(0)),
        ),
        Stmt::Assign(
            local(0),
            ld(Place::ColumnIndexed {
                base: 1,
                len: 3,
                index: Box::new(c(2.0)),
            }),
        ),
        Stmt::Assign(
            local(1),
            ld(Place::GlobalIndexed {
                base: 0,
                len: 3,
                index: Box::new(Expr::Math(MathFn::Fabs, vec![idx.clone()])),
            }),
        ),
        Stmt::Assign(
            local(2),
            ld(Place::ColumnIndexed {
                base: 1,
                len: 3,
                index: Box::new(bin(BinaryOp::Div, c(0.0), c(0.0))),
            }),
        ),
        Stmt::Assign(
            col(4),
            bin(
                BinaryOp::Add,
                bin(BinaryOp::Add, ld(local(0)), ld(local(1))),
                ld(local(2)),
            ),
        ),
    ];
    let mut columns = vec![
        column("x", VarClass::Parameter, 1),
        column("arr", VarClass::Assigned, 3),
    ];
    columns.push(column("arr[1]", VarClass::Assigned, 0));
    columns.push(column("arr[2]", VarClass::Assigned, 0));
    columns.push(column("out", VarClass::Assigned, 1));
    let m = mechanism(
        columns,
        vec![],
        vec![
            (KernelKind::State, kernel(3, body.clone())),
            (KernelKind::Init, kernel(3, body[1..].to_vec())),
        ],
    );
    check(&m);
}

#[test]
fn dense_solves_singular_and_not() {
    // [[a, 1], [2, b]] x = [1, a]: singular when a * b == 2 (forced for column0 < 0 by b = 2 / a).
    let a = ld(col(0));
    let b = Expr::Select(
        Box::new(bin(BinaryOp::Lt, ld(col(0)), c(0.0))),
        Box::new(bin(BinaryOp::Div, c(2.0), ld(col(0)))),
        Box::new(ld(col(1))),
    );
    let body = vec![
        Stmt::SolveDense {
            n: 2,
            a: vec![a.clone(), c(1.0), c(2.0), b],
            b: vec![c(1.0), a],
            out: vec![0, 1],
        },
        Stmt::Assign(col(2), ld(local(0))),
        Stmt::Assign(col(3), ld(local(1))),
    ];
    let m = mechanism(
        ["a", "b", "x0", "x1"]
            .iter()
            .map(|n| column(n, VarClass::Assigned, 1))
            .collect(),
        vec![],
        vec![(KernelKind::State, kernel(2, body))],
    );
    check(&m);
}

#[test]
fn runtime_calls_pointers_nodes_ions_and_net_receive() {
    let current = vec![
        // i = g * (v - ena) accumulated into the shared node and ion arrays
        Stmt::Assign(
            local(0),
            bin(
                BinaryOp::Mul,
                ld(col(0)),
                bin(
                    BinaryOp::Sub,
                    ld(Place::Node(NodeField::V)),
                    ld(Place::Ion {
                        slot: 0,
                        field: IonField::E,
                    }),
                ),
            ),
        ),
        Stmt::Assign(
            Place::Node(NodeField::Rhs),
            bin(BinaryOp::Sub, ld(Place::Node(NodeField::Rhs)), ld(local(0))),
        ),
        Stmt::Assign(
            Place::Node(NodeField::D),
            bin(BinaryOp::Add, ld(Place::Node(NodeField::D)), ld(col(0))),
        ),
        Stmt::Assign(
            Place::Ion {
                slot: 0,
                field: IonField::I,
            },
            bin(
                BinaryOp::Add,
                ld(Place::Ion {
                    slot: 0,
                    field: IonField::I,
                }),
                ld(local(0)),
            ),
        ),
        Stmt::Assign(
            Place::Pointer(0),
            bin(
                BinaryOp::Mul,
                ld(Place::Pointer(0)),
                ld(Place::Node(NodeField::Area)),
            ),
        ),
        Stmt::Assign(
            col(1),
            bin(
                BinaryOp::Add,
                Expr::Runtime(RuntimeFn::Uniform, vec![]),
                Expr::Runtime(RuntimeFn::Normal, vec![ld(col(0)), c(2.0)]),
            ),
        ),
        // Writes to t and dt are dropped; reads still see the kernel's inputs.
        Stmt::Assign(Place::Dt, c(99.0)),
        Stmt::Assign(col(2), bin(BinaryOp::Add, ld(Place::Time), ld(Place::Dt))),
    ];
    let net_receive = vec![
        Stmt::Assign(
            Place::NetArg(1),
            bin(BinaryOp::Add, ld(Place::NetArg(0)), ld(Place::Flag)),
        ),
        Stmt::If {
            cond: bin(BinaryOp::Eq, ld(Place::Flag), c(1.0)),
            then: vec![Stmt::Eval(Expr::Runtime(
                RuntimeFn::NetSend,
                vec![bin(BinaryOp::Add, ld(Place::Time), c(5.0)), c(2.0)],
            ))],
            otherwise: vec![Stmt::Eval(Expr::Runtime(
                RuntimeFn::NetEvent,
                vec![ld(Place::Time)],
            ))],
        },
        Stmt::Assign(col(2), ld(Place::NetArg(1))),
        Stmt::Eval(Expr::Runtime(RuntimeFn::Fail, vec![c(2.0), ld(col(2))])),
    ];
    let m = mechanism(
        ["g", "r", "s"]
            .iter()
            .map(|n| column(n, VarClass::Parameter, 1))
            .collect(),
        vec![],
        vec![
            (KernelKind::Current, kernel(1, current)),
            (KernelKind::NetReceive, kernel(0, net_receive)),
        ],
    );
    check(&m);
}

/// A vectorisable kernel with lane-varying ifs, private globals and a gathered table read, checked
/// against the interpreter bit for bit (it has no exp, so even the f64x2 path must be exact).
#[test]
fn vectorised_kernel_without_exp_is_exact() {
    let body = vec![
        Stmt::If {
            cond: bin(BinaryOp::Gt, ld(col(0)), c(0.5)),
            then: vec![Stmt::Assign(
                Place::Global(3),
                bin(BinaryOp::Mul, ld(col(0)), c(3.0)),
            )],
            otherwise: vec![Stmt::Assign(
                Place::Global(3),
                Expr::Math(MathFn::Log, vec![ld(col(0))]),
            )],
        },
        Stmt::Assign(
            col(1),
            bin(
                BinaryOp::Add,
                ld(Place::Global(3)),
                ld(Place::GlobalIndexed {
                    base: 0,
                    len: 3,
                    index: Box::new(bin(BinaryOp::Mul, ld(col(0)), c(3.0))),
                }),
            ),
        ),
        Stmt::Assign(
            col(2),
            Expr::Math(MathFn::Sqrt, vec![ld(Place::Node(NodeField::V))]),
        ),
    ];
    let m = mechanism(
        ["x", "y", "z"]
            .iter()
            .map(|n| column(n, VarClass::State, 1))
            .collect(),
        vec![],
        vec![(KernelKind::State, kernel(0, body))],
    );
    let jit = compile(&m, &JitOptions::default()).unwrap();
    assert_eq!(jit.vectorised, vec![KernelKind::State]);
    check(&m);
}

/// The f64x2 exp against libm's over the whole range where exp is finite and non-zero, and its edges:
/// within 1e-15 relative for normal results (the documented bound; the differential test allows
/// 1e-12), the right infinity, zero or subnormal beyond, NaN for NaN.
#[test]
fn vector_exp_is_accurate_everywhere() {
    let body = vec![Stmt::Assign(
        col(1),
        Expr::Math(MathFn::Exp, vec![ld(col(0))]),
    )];
    let m = mechanism(
        ["x", "y"]
            .iter()
            .map(|n| column(n, VarClass::State, 1))
            .collect(),
        vec![],
        vec![(KernelKind::State, kernel(0, body))],
    );
    let jit = compile(&m, &JitOptions::default()).unwrap();
    assert_eq!(jit.vectorised, vec![KernelKind::State]);
    let mut rng = Rng::new(99);
    let mut xs: Vec<f64> = (0..20000).map(|_| rng.range(-745.0, 709.7)).collect();
    xs.extend((0..20000).map(|_| rng.range(-2.0, 2.0)));
    // Half-way points of the range reduction, where |r| is largest.
    xs.extend((-40..40).map(|k| (k as f64 + 0.5) * std::f64::consts::LN_2));
    xs.extend([
        0.0,
        -0.0,
        1e-300,
        -708.5,
        -740.0,
        -745.2,
        -746.0,
        -800.0,
        -1e300,
        709.78,
        709.8,
        710.0,
        1e300,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
    ]);
    if xs.len() % 2 == 1 {
        xs.push(1.0);
    }
    let mut inst = Instances::new(&m, xs.len());
    inst.columns[0] = xs.clone();
    inst.run(&jit, KernelKind::State, 0, &mut Recorder::default());
    for (x, got) in xs.iter().zip(&inst.columns[1]) {
        let want = x.exp();
        let ok = if want.is_nan() {
            got.is_nan()
        } else if want == 0.0 || want.is_infinite() {
            *got == want
        } else if want < f64::MIN_POSITIVE {
            // Subnormal results keep fewer significant bits.
            (got - want).abs() <= 4.0 * f64::from_bits(1)
        } else {
            (got - want).abs() <= 1e-15 * want
        };
        assert!(ok, "exp({x:e}): libm {want:e}, f64x2 {got:e}");
    }
}

/// Lane-varying `if`s run one side when both lanes agree and the if-converted form when they do not;
/// with a table read by a lane-varying (sometimes out-of-range) index inside, and an `if` nested
/// in a lane-uniform branch whose other branch cannot be vectorised (a guard that only matters on
/// that path). Exact against the interpreter, failure reports included.
#[test]
fn lane_varying_ifs_with_gathers_inside_are_exact() {
    let table_read = ld(Place::GlobalIndexed {
        base: 0,
        len: 3,
        index: Box::new(bin(BinaryOp::Mul, ld(col(0)), c(4.0))),
    });
    let body = vec![
        Stmt::If {
            cond: bin(BinaryOp::Gt, ld(col(0)), c(0.3)),
            then: vec![
                Stmt::Assign(col(1), bin(BinaryOp::Add, table_read.clone(), c(1.0))),
                Stmt::If {
                    cond: bin(BinaryOp::Lt, ld(col(0)), c(0.6)),
                    then: vec![Stmt::Assign(col(2), table_read)],
                    otherwise: vec![Stmt::Assign(col(2), c(-3.0))],
                },
            ],
            otherwise: vec![Stmt::Assign(col(1), ld(col(0)))],
        },
        Stmt::If {
            cond: bin(
                BinaryOp::Eq,
                ld(Place::GlobalIndexed {
                    base: 0,
                    len: 3,
                    index: Box::new(c(1.0)),
                }),
                c(-1.0),
            ),
            then: vec![Stmt::If {
                cond: bin(BinaryOp::Gt, ld(Place::Global(0)), c(100.0)),
                then: vec![Stmt::While {
                    cond: c(0.0),
                    body: vec![],
                }],
                otherwise: vec![Stmt::Assign(col(2), bin(BinaryOp::Mul, ld(col(2)), c(2.0)))],
            }],
            otherwise: vec![Stmt::Assign(col(2), c(7.0))],
        },
    ];
    let m = mechanism(
        ["x", "y", "z"]
            .iter()
            .map(|n| column(n, VarClass::State, 1))
            .collect(),
        vec![],
        vec![(KernelKind::State, kernel(0, body))],
    );
    let jit = compile(&m, &JitOptions::default()).unwrap();
    assert_eq!(jit.vectorised, vec![KernelKind::State]);
    check(&m);
}

/// A `current`-like kernel vectorises: instances that share a node (the random data puts pairs on
/// one node) accumulate into rhs/d and the ion current lane after lane, exactly as the scalar loop
/// does. Reading an accumulated field elsewhere keeps the kernel scalar (a lane could see the other
/// lane's partial sum).
#[test]
fn accumulations_into_shared_nodes_vectorise_exactly() {
    let i = bin(
        BinaryOp::Mul,
        ld(col(0)),
        bin(BinaryOp::Sub, ld(Place::Node(NodeField::V)), ld(col(1))),
    );
    let ina = Place::Ion {
        slot: 0,
        field: IonField::I,
    };
    let body = vec![
        Stmt::Assign(local(0), i),
        Stmt::Assign(
            Place::Node(NodeField::Rhs),
            bin(BinaryOp::Sub, ld(Place::Node(NodeField::Rhs)), ld(local(0))),
        ),
        Stmt::Assign(
            Place::Node(NodeField::D),
            bin(BinaryOp::Add, ld(Place::Node(NodeField::D)), ld(col(0))),
        ),
        Stmt::Assign(
            ina.clone(),
            bin(BinaryOp::Add, ld(ina.clone()), ld(local(0))),
        ),
    ];
    let columns = || {
        ["g", "e"]
            .iter()
            .map(|n| column(n, VarClass::Parameter, 1))
            .collect()
    };
    let m = mechanism(
        columns(),
        vec![],
        vec![(KernelKind::Current, kernel(1, body.clone()))],
    );
    let jit = compile(&m, &JitOptions::default()).unwrap();
    assert_eq!(jit.vectorised, vec![KernelKind::Current]);
    check(&m);

    let mut peeking = body;
    peeking.push(Stmt::Assign(col(1), ld(Place::Node(NodeField::Rhs))));
    let m = mechanism(
        columns(),
        vec![],
        vec![(KernelKind::Current, kernel(1, peeking))],
    );
    let jit = compile(&m, &JitOptions::default()).unwrap();
    assert!(jit.vectorised.is_empty(), "{:?}", jit.vectorised);
    check(&m);
}
