//! `net_send(delay, flag)`'s delivery time is summed as NEURON's generated C++ sums the text
//! `t + <delay>` that nocmodl writes: `t` joins the leftmost operand of the delay's `+`/`-` chain
//! unless the chain is in parentheses (NEURON 9.0.2's nocmodl, checked on the forms below).
use sinew::mech::ir::{BinaryOp, Expr, KernelKind, Mechanism, Place, RuntimeFn, Stmt};
use sinew::mech::lower::{LowerOptions, lower, lower_with_sources};
use sinew::nmodl::parse::{ParseOptions, parse};
use sinew::nmodl::source::SourceMap;

const SRC: &str = "
NEURON { ARTIFICIAL_CELL Ns RANGE a, b, c }
PARAMETER { a = 0.1 b = 0.2 c = 0.3 }
FUNCTION f(x) { f = x }
NET_RECEIVE (w) {
    net_send(a + b, 1)
    net_send(a - b, 2)
    net_send(a * b, 3)
    net_send(-a + b, 4)
    net_send((a + b), 5)
    net_send(a + b + c, 6)
    net_send(f(a) + b, 7)
    net_send(a + (b + c), 8)
    net_send(a + b * c, 9)
    net_send(a*b + c, 10)
    net_send(a - (b - c), 11)
    net_send(((a + b)) + c, 12)
    net_send( ( a - b  : a comment
              ) - c, 13)
    net_send(a, 14)
}
";

/// What C++ computes for nocmodl's `t + <delay as written>` (fully parenthesized).
const NEURON: [&str; 14] = [
    "((t + a) + b)",
    "((t + a) - b)",
    "(t + (a * b))",
    "((t + -a) + b)",
    "(t + (a + b))",
    "(((t + a) + b) + c)",
    "((t + f(a)) + b)",
    "((t + a) + (b + c))",
    "((t + a) + (b * c))",
    "((t + (a * b)) + c)",
    "((t + a) - (b - c))",
    "((t + (a + b)) + c)",
    "((t + (a - b)) - c)",
    "(t + a)",
];

fn show(m: &Mechanism, e: &Expr) -> String {
    match e {
        Expr::Const(x) => format!("{x}"),
        Expr::Load(Place::Time) => "t".into(),
        Expr::Load(Place::Column(c)) => m.columns[*c as usize].name.clone(),
        Expr::Unary(_, x) => format!("-{}", show(m, x)),
        Expr::Binary(op, x, y) => {
            let op = match op {
                BinaryOp::Add => "+",
                BinaryOp::Sub => "-",
                BinaryOp::Mul => "*",
                _ => "?",
            };
            format!("({} {op} {})", show(m, x), show(m, y))
        }
        Expr::Call(f, args) => {
            let args: Vec<String> = args.iter().map(|a| show(m, a)).collect();
            format!("{}({})", m.functions[*f as usize].name, args.join(", "))
        }
        other => format!("{other:?}"),
    }
}

/// The delivery times of the NET_RECEIVE block's `net_send`s, in order.
fn times(m: &Mechanism) -> Vec<String> {
    let (_, k) = m
        .kernels
        .iter()
        .find(|(kind, _)| *kind == KernelKind::NetReceive)
        .expect("a NET_RECEIVE kernel");
    k.body
        .iter()
        .filter_map(|s| match s {
            Stmt::Eval(Expr::Runtime(RuntimeFn::NetSend, a)) => Some(show(m, &a[0])),
            _ => None,
        })
        .collect()
}

#[test]
fn net_send_time_is_summed_like_nocmodls_cpp() {
    let mut sources = SourceMap::new();
    let file = sources.add("ns.mod", SRC);
    let module = parse(&mut sources, file, &ParseOptions::default()).expect("parses");
    let (m, _) = lower_with_sources(&module, "ns", &LowerOptions::default(), Some(&sources))
        .expect("lowers");
    assert_eq!(times(&m), NEURON);
}

#[test]
fn without_the_sources_every_delay_counts_as_unparenthesized() {
    let mut sources = SourceMap::new();
    let file = sources.add("ns.mod", SRC);
    let module = parse(&mut sources, file, &ParseOptions::default()).expect("parses");
    let (m, _) = lower(&module, "ns", &LowerOptions::default()).expect("lowers");
    let got = times(&m);
    assert_eq!(got[0], NEURON[0]);
    assert_eq!(got[4], "((t + a) + b)");
}
