//! Outputs of a run: traces (CSV and NumPy `.npy`), spikes, `summary.json` and a figure (SVG and PNG).
//!
//! Every file of a run is first written under a temporary name inside the output folder and renamed
//! into place only once all of them were written, so a failed or interrupted run (Ctrl-C included, see
//! [`interrupt`]) never leaves a half-written or mixed set of files behind. See docs/outputs.md.

pub mod atomic;
pub mod figure;
mod font;
pub mod interrupt;
pub mod npy;
pub mod progress;
mod raster;

use std::fmt::Write as _;
use std::io;
use std::path::Path;

pub use figure::{Figure, FigureSpec, Panel, PanelSpec, Series};

/// Recorded time series: one shared time axis (ms) and one column per recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Traces {
    /// Column names, as in the model file (`[[record]] name`) or the linking file.
    pub names: Vec<String>,
    /// Sample times in ms.
    pub t: Vec<f64>,
    /// `columns[j][i]` is recording `names[j]` at time `t[i]`.
    pub columns: Vec<Vec<f64>>,
}

impl Traces {
    /// Checks that every column has one value per time sample and that names are unique.
    pub fn validate(&self) -> io::Result<()> {
        if self.names.len() != self.columns.len() {
            return Err(invalid(format!(
                "traces: {} names but {} columns",
                self.names.len(),
                self.columns.len()
            )));
        }
        for (name, col) in self.names.iter().zip(&self.columns) {
            if col.len() != self.t.len() {
                return Err(invalid(format!(
                    "trace `{name}` has {} samples but the time axis has {}",
                    col.len(),
                    self.t.len()
                )));
            }
            if name == "t" {
                return Err(invalid(
                    "a trace may not be named `t` (the time column)".into(),
                ));
            }
        }
        let mut sorted: Vec<&String> = self.names.iter().collect();
        sorted.sort();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(invalid(format!("two traces are named `{}`", w[0])));
        }
        Ok(())
    }

    /// The column called `name`, if any.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let j = self.names.iter().position(|n| n == name)?;
        Some(&self.columns[j])
    }

    /// Adds a column; its length must match the time axis (checked by [`Traces::validate`]).
    pub fn push(&mut self, name: impl Into<String>, values: Vec<f64>) {
        self.names.push(name.into());
        self.columns.push(values);
    }
}

/// One spike: the name of its source (as in the model file) and its time in ms.
#[derive(Debug, Clone, PartialEq)]
pub struct Spike {
    pub source: String,
    pub t: f64,
}

pub(crate) fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg)
}

/// Formats a number so that parsing it gives back exactly the same f64 (the shortest such text).
/// Plain decimal notation for moderate magnitudes, exponent notation otherwise.
pub fn format_f64(x: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, x);
    s
}

/// [`format_f64`] appended to `out` (no allocation per number: traces have millions of them).
fn push_f64(out: &mut String, x: f64) {
    use std::fmt::Write;
    let a = x.abs();
    let _ = if x == 0.0 || (1e-5..1e15).contains(&a) {
        write!(out, "{x}")
    } else if x.is_nan() {
        write!(out, "nan")
    } else if x.is_infinite() {
        write!(out, "{}", if x > 0.0 { "inf" } else { "-inf" })
    } else {
        write!(out, "{x:e}")
    };
}

/// `traces.csv`: a header `t,<name>,...` and one row per time sample, full precision.
pub fn traces_csv(traces: &Traces) -> io::Result<String> {
    traces.validate()?;
    let mut s = String::with_capacity(traces.t.len() * (traces.names.len() + 1) * 20);
    s.push('t');
    for name in &traces.names {
        if name.contains([',', '"', '\n']) {
            return Err(invalid(format!(
                "trace name `{name}` contains a comma, quote or newline"
            )));
        }
        s.push(',');
        s.push_str(name);
    }
    s.push('\n');
    for (i, t) in traces.t.iter().enumerate() {
        push_f64(&mut s, *t);
        for col in &traces.columns {
            s.push(',');
            push_f64(&mut s, col[i]);
        }
        s.push('\n');
    }
    Ok(s)
}

/// `spikes.csv`: a header `source,t` and one row per spike, in the order given.
pub fn spikes_csv(spikes: &[Spike]) -> io::Result<String> {
    let mut s = String::from("source,t\n");
    for spike in spikes {
        if spike.source.contains([',', '"', '\n']) {
            return Err(invalid(format!(
                "spike source `{}` contains a comma, quote or newline",
                spike.source
            )));
        }
        let _ = writeln!(s, "{},{}", spike.source, format_f64(spike.t));
    }
    Ok(s)
}

/// The files `sinew run` writes into its output folder.
pub const RUN_FILES: [&str; 6] = [
    "traces.csv",
    "traces.npy",
    "spikes.csv",
    "summary.json",
    "figure.svg",
    "figure.png",
];

/// Writes all outputs of a run into `dir` (created if missing): traces.csv, traces.npy, spikes.csv,
/// summary.json, figure.svg and figure.png. Either all of them appear, or none is changed: each is
/// written to a temporary name and the renames happen only after every file was written and no
/// interrupt (Ctrl-C) was requested.
pub fn write_run(
    dir: &Path,
    traces: &Traces,
    spikes: &[Spike],
    summary: &serde_json::Value,
    figure: &FigureSpec,
) -> io::Result<()> {
    traces.validate()?;
    let fig = Figure::from_traces(traces, figure);
    let mut staged = atomic::Staging::new(dir)?;
    staged.write("traces.csv", traces_csv(traces)?.as_bytes())?;
    staged.write("traces.npy", &npy::encode_traces(traces))?;
    staged.write("spikes.csv", spikes_csv(spikes)?.as_bytes())?;
    let mut json = serde_json::to_string_pretty(summary).map_err(io::Error::other)?;
    json.push('\n');
    staged.write("summary.json", json.as_bytes())?;
    staged.write("figure.svg", fig.to_svg().as_bytes())?;
    staged.write("figure.png", &fig.to_png()?)?;
    staged.commit()
}
