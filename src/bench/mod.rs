//! `sinew bench`: every performance comparison the project makes, measured side by side.
//!
//! A benchmark ([`Benchmark`]) produces rows ([`Row`]): what was measured, sinew's number, the peer's
//! number (NEURON, MuJoCo alone, plain Rust, the Python loop …), their ratio and the target the project
//! set. Ratios always come from one process run in which repetitions of the two sides alternate
//! ([`timing::interleave`]), and the medians are compared, so a busy machine slows both sides alike.
//!
//! The groups: `frontend` (parse + check over the .mod corpus), `jit` (compile time, kernels against
//! hand-written Rust, f64x2 against scalar), `sim` (the cable solver against NEURON 9.0.2 driven by
//! `bench/neuron/time_neuron.py`), `body` (the closed-loop neuromechanical model against MuJoCo alone
//! and against the Python NEURON + MuJoCo loop of `bench/peer/run_peer.py`).
//!
//! `--quick` shrinks every benchmark (short runs, few repetitions) so that CI can check they still
//! run; its numbers are printed but mean little, and nothing asserts timings.

pub mod body;
pub mod frontend;
pub mod hh_rust;
pub mod jit;
pub mod kernel_data;
pub mod neuron;
pub mod sim;
pub mod table;
pub mod timing;

use std::path::{Path, PathBuf};

/// Settings shared by every benchmark.
#[derive(Clone, Debug)]
pub struct Options {
    /// Short runs and few repetitions (a smoke test).
    pub quick: bool,
    /// Repetitions of each side (None: each benchmark's default).
    pub reps: Option<usize>,
    /// The repository: models/, mechanisms/, bench/ are found here.
    pub root: PathBuf,
    /// The Python with NEURON 9.0.2 and MuJoCo 3.17.0.
    pub python: PathBuf,
    /// Print progress lines on stderr.
    pub verbose: bool,
}

impl Options {
    /// Repetitions: `--reps` if given, else `full` (or `quick` with `--quick`).
    pub fn reps(&self, full: usize, quick: usize) -> usize {
        self.reps
            .unwrap_or(if self.quick { quick } else { full })
            .max(1)
    }

    pub fn path(&self, relative: &str) -> PathBuf {
        self.root.join(relative)
    }

    pub fn note(&self, message: impl AsRef<str>) {
        if self.verbose {
            eprintln!("  {}", message.as_ref());
        }
    }
}

/// The repository folder: the current folder when it holds `models/bench`, else the folder the crate
/// was built from.
pub fn default_root() -> PathBuf {
    if let Ok(here) = std::env::current_dir()
        && here.join("models").join("bench").is_dir()
    {
        return here;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `<root>/.venv/bin/python` (made by scripts/setup-python.sh).
pub fn default_python(root: &Path) -> PathBuf {
    root.join(".venv").join("bin").join("python")
}

/// What a ratio must reach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    AtLeast(f64),
    AtMost(f64),
}

impl Target {
    pub fn met(self, ratio: f64) -> bool {
        match self {
            Target::AtLeast(x) => ratio >= x,
            Target::AtMost(x) => ratio <= x,
        }
    }

    pub fn describe(self) -> String {
        match self {
            Target::AtLeast(x) => format!("≥ {}×", trim_number(x)),
            Target::AtMost(x) => format!("≤ {}×", trim_number(x)),
        }
    }
}

fn trim_number(x: f64) -> String {
    let s = format!("{x:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// One line of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The benchmark's `--only` name.
    pub bench: String,
    pub what: String,
    pub sinew: String,
    pub peer: String,
    /// `peer_time / sinew_time` or whatever `ratio_meaning` says.
    pub ratio: Option<f64>,
    /// How the ratio is formed, e.g. "NEURON/sinew".
    pub ratio_meaning: String,
    pub target: Option<Target>,
    /// Anything a reader must know to trust the row (spike counts compared, what was skipped …).
    pub note: String,
}

impl Row {
    pub fn new(bench: &str, what: impl Into<String>) -> Row {
        Row {
            bench: bench.to_string(),
            what: what.into(),
            sinew: String::new(),
            peer: String::new(),
            ratio: None,
            ratio_meaning: String::new(),
            target: None,
            note: String::new(),
        }
    }

    pub fn sinew(mut self, s: impl Into<String>) -> Row {
        self.sinew = s.into();
        self
    }

    pub fn peer(mut self, s: impl Into<String>) -> Row {
        self.peer = s.into();
        self
    }

    pub fn ratio(mut self, ratio: f64, meaning: &str) -> Row {
        self.ratio = Some(ratio);
        self.ratio_meaning = meaning.to_string();
        self
    }

    pub fn target(mut self, t: Target) -> Row {
        self.target = Some(t);
        self
    }

    pub fn note(mut self, s: impl Into<String>) -> Row {
        self.note = s.into();
        self
    }

    /// "met", "MISSED" or "" (no target or no ratio).
    pub fn verdict(&self) -> &'static str {
        match (self.ratio, self.target) {
            (Some(r), Some(t)) if t.met(r) => "met",
            (Some(_), Some(_)) => "MISSED",
            _ => "",
        }
    }
}

/// A named benchmark.
pub struct Benchmark {
    /// `--only` matches this name or a prefix of it ending at a `-` (`sim` selects `sim-axon`, …).
    pub name: &'static str,
    pub about: &'static str,
    pub run: fn(&Options) -> Result<Vec<Row>, String>,
}

/// Every benchmark, in the order the table shows them.
pub fn all() -> Vec<Benchmark> {
    vec![
        Benchmark {
            name: "frontend",
            about: "parse + check of the .mod corpus (files/s, MB/s); nocmodl on the same files for scale",
            run: frontend::run,
        },
        Benchmark {
            name: "jit-compile",
            about: "Cranelift compile time per mechanism and for mechanisms/",
            run: jit::run_compile,
        },
        Benchmark {
            name: "jit-hh",
            about: "hh current+state per instance: JIT against hand-written Rust",
            run: jit::run_hh,
        },
        Benchmark {
            name: "jit-simd",
            about: "f64x2 kernels against scalar kernels",
            run: jit::run_simd,
        },
        Benchmark {
            name: "sim-hh-single",
            about: "(a) one hh compartment for 10 000 ms against NEURON 9.0.2",
            run: sim::run_hh_single,
        },
        Benchmark {
            name: "sim-network",
            about: "(b) 1000 hh cells, ExpSyn, random NetCons, 1000 ms against NEURON 9.0.2",
            run: sim::run_network,
        },
        Benchmark {
            name: "sim-axon",
            about: "(c) 2000 µm hh axon, 2001 segments, 100 ms against NEURON 9.0.2",
            run: sim::run_axon,
        },
        Benchmark {
            name: "body-closedloop",
            about: "closedloop_cpg 10 000 ms: lockstep and multi-rate against MuJoCo alone and the Python loop",
            run: body::run,
        },
    ]
}

/// Whether `--only` entries select the benchmark `name` (no entries: everything).
pub fn selected(name: &str, only: &[String]) -> bool {
    only.is_empty()
        || only.iter().any(|o| {
            name == o || (name.starts_with(o.as_str()) && name[o.len()..].starts_with('-'))
        })
}

/// The median of a sample (the mean of the middle two for an even count); NaN when empty.
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A duration in seconds, written with a unit that keeps three significant figures readable.
pub fn seconds(s: f64) -> String {
    if !s.is_finite() {
        return "—".into();
    }
    if s >= 1.0 {
        format!("{s:.3} s")
    } else if s >= 1e-3 {
        format!("{:.3} ms", s * 1e3)
    } else if s >= 1e-6 {
        format!("{:.3} µs", s * 1e6)
    } else {
        format!("{:.2} ns", s * 1e9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_samples() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn only_matches_names_and_group_prefixes() {
        let only = vec!["sim".to_string(), "jit-hh".to_string()];
        assert!(selected("sim-axon", &only));
        assert!(selected("jit-hh", &only));
        assert!(!selected("jit-simd", &only));
        assert!(!selected("simulator", &["sim".to_string()]));
        assert!(selected("frontend", &[]));
    }

    #[test]
    fn targets_and_verdicts() {
        let row = Row::new("x", "y")
            .ratio(1.1, "a/b")
            .target(Target::AtMost(1.2));
        assert_eq!(row.verdict(), "met");
        let row = Row::new("x", "y")
            .ratio(1.9, "a/b")
            .target(Target::AtLeast(2.0));
        assert_eq!(row.verdict(), "MISSED");
        assert_eq!(Row::new("x", "y").verdict(), "");
        assert_eq!(Target::AtLeast(1.25).describe(), "≥ 1.25×");
        assert_eq!(Target::AtMost(10.0).describe(), "≤ 10×");
    }

    #[test]
    fn seconds_pick_a_readable_unit() {
        assert_eq!(seconds(2.5), "2.500 s");
        assert_eq!(seconds(0.0125), "12.500 ms");
        assert_eq!(seconds(3.2e-6), "3.200 µs");
        assert_eq!(seconds(4.5e-9), "4.50 ns");
    }
}
