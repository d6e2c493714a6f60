//! Outputs of a run: traces (CSV and NumPy `.npy`), spikes, `summary.json` and a figure (SVG and PNG).
//!
//! Every file of a run is first written under a temporary name inside the output folder and renamed
//! into place only once all of them were written, so a failed or interrupted run (Ctrl-C included, see
//! [`interrupt`]) never leaves a half-written or mixed set of files behind. See docs/outputs.md.

pub mod atomic;
pub mod figure;
mod font;
pub mod interrupt;
pub mod limits;
pub mod npy;
pub mod progress;
mod raster;
pub mod units;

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

/// Why `name` cannot head a column of traces.csv or name a spike source in spikes.csv (which write
/// names as they are, unquoted), if it cannot: empty, or holding a comma, a quote or a control
/// character such as a newline. Checked where the model and linking files are read, before a run.
pub fn column_name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("a name may not be empty")
    } else if name.contains([',', '"']) || name.chars().any(char::is_control) {
        Some(
            "a name may not hold a comma, a quote or a control character (traces.csv and spikes.csv write names unquoted)",
        )
    } else {
        None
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
///
/// The text is that of Rust's `{}` (for 1e-5 ≤ |x| < 1e15 and ±0) or `{:e}` (other finite
/// values), with `nan`, `inf` and `-inf` for the others.
pub fn format_f64(x: f64) -> String {
    let mut text = Vec::with_capacity(F64_TEXT_MAX);
    push_f64(&mut text, x);
    // only ASCII is ever written
    String::from_utf8_lossy(&text).into_owned()
}

/// The longest text [`push_f64`] produces (24 bytes: `-0.0000` and 17 digits, or `-d.`, 16 digits
/// and `e-324`), with room to spare.
const F64_TEXT_MAX: usize = 32;

/// Appends [`format_f64`]'s text of `x` to `out` (no allocation per number: traces have millions
/// of them).
///
/// std writes the shortest digits that read back as `x`, the closest to `x` of those, and of two
/// equally close ones the larger in magnitude. `zmij` finds the same digits, faster, except that it
/// breaks such a tie towards an even last digit; ties are detected here (they need `x` to be a
/// short decimal exactly, a rare case) and rounded up. zmij's layout (`1.5e+20`, `0.001`,
/// `1234.0`) is then turned into that of std's `Display` and `LowerExp`. tests/out_writers.rs
/// compares the result with std's text over millions of values.
fn push_f64(out: &mut Vec<u8>, x: f64) {
    if x.is_nan() {
        return out.extend_from_slice(b"nan");
    }
    if x.is_infinite() {
        return out.extend_from_slice(if x > 0.0 { b"inf" } else { b"-inf" });
    }
    if x == 0.0 {
        return out.extend_from_slice(if x.is_sign_negative() { b"-0" } else { b"0" });
    }
    let mut zb = zmij::Buffer::new();
    let text = zb.format_finite(x).as_bytes();
    let decimal = (1e-5..1e15).contains(&x.abs());
    let (odd, pow2) = odd_times_pow2(x);
    // a tie needs x = N·10^j exactly with N < 10^18, so 5^|j| < 2^60 and j = pow2
    let maybe_tie = (-26..=26).contains(&pow2);
    if !maybe_tie {
        // zmij's layout differs from std's only by the `.0` after an integer (`1234.0`, std
        // `1234`) or the `+` of a positive exponent (`1.5e+20`, std `1.5e20`)
        match text.iter().position(|&b| b == b'e') {
            None if decimal => {
                return out.extend_from_slice(text.strip_suffix(b".0").unwrap_or(text));
            }
            Some(k) if !decimal => {
                let (m, rest) = text.split_at(k + 1);
                out.extend_from_slice(m);
                return out.extend_from_slice(rest.strip_prefix(b"+").unwrap_or(rest));
            }
            // zmij writes 1e15 ≤ |x| < 1e16 without an exponent: laid out again below
            _ => {}
        }
    }
    let (mut digits, mut e) = read_decimal(text);
    if maybe_tie && is_tie_below(odd, pow2, digits, e) {
        digits += 1;
        if digits == 10u64.pow(decimal_len(digits) - 1) {
            e += 1; // 99.5 → 100
        }
        while digits.is_multiple_of(10) {
            digits /= 10;
        }
    }
    let mut text = [0u8; F64_TEXT_MAX];
    let n = layout(&mut text, x < 0.0, decimal, digits, e);
    out.extend_from_slice(&text[..n]);
}

/// (odd, p) with |x| = odd · 2^p, for a finite non-zero x.
fn odd_times_pow2(x: f64) -> (u64, i32) {
    let bits = x.to_bits();
    let raw_exp = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1u64 << 52) - 1);
    let (m, p) = if raw_exp == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1u64 << 52), raw_exp - 1075)
    };
    let tz = m.trailing_zeros();
    (m >> tz, p + tz as i32)
}

/// The number of decimal digits of `d` (≥ 1).
fn decimal_len(d: u64) -> u32 {
    d.checked_ilog10().unwrap_or(0) + 1
}

/// zmij's text read back as (digits, e): |x| ≈ 0.d1d2...dn × 10^e, where `digits` = d1d2...dn
/// has no trailing zero.
fn read_decimal(text: &[u8]) -> (u64, i32) {
    let mut digits = 0u64;
    let mut n = 0i32; // significant digits read, leading zeros not counted
    let mut before_point = 0i32; // of those, how many stand before the point
    let mut zeros_after_point = 0i32; // zeros between the point and the first significant digit
    let mut seen_point = false;
    let mut exp10 = 0i32;
    for (k, &b) in text.iter().enumerate() {
        match b {
            b'0'..=b'9' => {
                if n == 0 && b == b'0' {
                    if seen_point {
                        zeros_after_point += 1;
                    }
                } else {
                    if n < 19 {
                        digits = digits * 10 + u64::from(b - b'0');
                    }
                    n += 1;
                    if !seen_point {
                        before_point += 1;
                    }
                }
            }
            b'.' => seen_point = true,
            b'e' | b'E' => {
                let exp = &text[k + 1..];
                for &c in exp {
                    if c.is_ascii_digit() {
                        exp10 = exp10 * 10 + i32::from(c - b'0');
                    }
                }
                if exp.first() == Some(&b'-') {
                    exp10 = -exp10;
                }
                break;
            }
            _ => {}
        }
    }
    while digits != 0 && digits.is_multiple_of(10) {
        digits /= 10;
    }
    let e = if before_point > 0 {
        before_point
    } else {
        -zeros_after_point
    };
    (digits, e + exp10)
}

/// Whether |x| = odd · 2^pow2 lies exactly halfway between 0.`digits` × 10^e and the next number
/// with as many digits (where std rounds up and zmij may not).
fn is_tie_below(odd: u64, pow2: i32, digits: u64, e: i32) -> bool {
    // halfway = N · 10^j with N = digits·10 + 5, j = e - len(digits) - 1; N·10^j = N·5^j · 2^j
    // with N·5^j odd (or N/5^-j for j < 0), so the powers of two must agree
    let Some(n5) = digits.checked_mul(10).and_then(|d| d.checked_add(5)) else {
        return false;
    };
    let j = e - decimal_len(digits) as i32 - 1;
    if j != pow2 {
        return false;
    }
    let Some(p5) = 5u64.checked_pow(j.unsigned_abs()) else {
        return false;
    };
    if j >= 0 {
        n5.checked_mul(p5) == Some(odd)
    } else {
        odd.checked_mul(p5) == Some(n5)
    }
}

/// Writes digits d1...dn (no trailing zero) with value 0.d1...dn × 10^e the way std does:
/// `Display` (`0.00ddd`, `dd.ddd`, `ddd00`) if `decimal`, else `LowerExp` (`d.ddde-7`, `de20`).
fn layout(
    out: &mut [u8; F64_TEXT_MAX],
    negative: bool,
    decimal: bool,
    digits: u64,
    e: i32,
) -> usize {
    let mut text = [0u8; 20];
    let n = decimal_len(digits) as usize;
    let mut d = digits;
    for k in (0..n).rev() {
        text[k] = b'0' + (d % 10) as u8;
        d /= 10;
    }
    let digits = &text[..n];
    let mut len = 0usize;
    let mut put = |bytes: &[u8]| {
        out[len..len + bytes.len()].copy_from_slice(bytes);
        len += bytes.len();
    };
    if negative {
        put(b"-");
    }
    if decimal {
        if e <= 0 {
            put(b"0.");
            for _ in 0..-e {
                put(b"0");
            }
            put(digits);
        } else if (e as usize) < n {
            put(&digits[..e as usize]);
            put(b".");
            put(&digits[e as usize..]);
        } else {
            put(digits);
            for _ in n..e as usize {
                put(b"0");
            }
        }
    } else {
        put(&digits[..1]);
        if n > 1 {
            put(b".");
            put(&digits[1..]);
        }
        put(b"e");
        let p = e - 1;
        if p < 0 {
            put(b"-");
        }
        let mut pd = [0u8; 4];
        let mut m = p.unsigned_abs();
        let mut w = pd.len();
        loop {
            w -= 1;
            pd[w] = b'0' + (m % 10) as u8;
            m /= 10;
            if m == 0 {
                break;
            }
        }
        put(&pd[w..]);
    }
    len
}

/// Rows per piece of traces.csv formatted by one thread at a time (about 0.7 MB of text for a
/// dozen columns: it stays in the core's cache until it is appended).
const CSV_ROWS_PER_PIECE: usize = 4096;

/// `traces.csv`: a header `t,<name>,...` and one row per time sample, full precision.
pub fn traces_csv(traces: &Traces) -> io::Result<String> {
    let mut bytes = traces_csv_bytes(traces, worker_threads())?;
    bytes.shrink_to_fit();
    String::from_utf8(bytes).map_err(|e| invalid(format!("traces.csv: {e}")))
}

/// How many threads may format in parallel.
fn worker_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// [`traces_csv`] as bytes: the rows are formatted in pieces by up to `threads` threads, each
/// taking the next piece not yet taken (so a core slowed by other work does not hold up the
/// rest), and the pieces are appended to the text in order as they become ready.
fn traces_csv_bytes(traces: &Traces, threads: usize) -> io::Result<Vec<u8>> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};

    traces.validate()?;
    let mut text = Vec::new();
    text.push(b't');
    for name in &traces.names {
        if name.contains([',', '"', '\n']) {
            return Err(invalid(format!(
                "trace name `{name}` contains a comma, quote or newline"
            )));
        }
        text.push(b',');
        text.extend_from_slice(name.as_bytes());
    }
    text.push(b'\n');
    let rows = traces.t.len();
    let cols = traces.columns.len() + 1;
    // at most 24 characters a number, and one comma or newline after it: reserving that (address
    // space only, pages are used as they are written) means the text is never moved
    let most = (rows as u128 * cols as u128 * 25).min(usize::MAX as u128) as usize;
    text.try_reserve_exact(most).map_err(|_| {
        io::Error::new(
            io::ErrorKind::OutOfMemory,
            format!(
                "out of memory for the text of traces.csv (up to {})",
                limits::human_bytes(most as u128)
            ),
        )
    })?;
    let pieces = rows.div_ceil(CSV_ROWS_PER_PIECE);
    let format_piece = |k: usize, s: &mut Vec<u8>| {
        s.clear();
        let end = ((k + 1) * CSV_ROWS_PER_PIECE).min(rows);
        for i in k * CSV_ROWS_PER_PIECE..end {
            push_f64(s, traces.t[i]);
            for col in &traces.columns {
                s.push(b',');
                push_f64(s, col[i]);
            }
            s.push(b'\n');
        }
    };
    let threads = threads.clamp(1, pieces.max(1));
    if threads == 1 {
        let mut piece = Vec::new();
        for k in 0..pieces {
            format_piece(k, &mut piece);
            text.extend_from_slice(&piece);
        }
        return Ok(text);
    }
    struct Assembly {
        text: Vec<u8>,
        /// The next piece to append.
        next: usize,
        /// Pieces formatted ahead of `next`, by number.
        waiting: Vec<(usize, Vec<u8>)>,
        /// Buffers already appended, for reuse.
        spare: Vec<Vec<u8>>,
    }
    let assembly = Mutex::new(Assembly {
        text,
        next: 0,
        waiting: Vec::new(),
        spare: Vec::new(),
    });
    let taken = AtomicUsize::new(0);
    let work = || {
        let mut piece = Vec::new();
        loop {
            let k = taken.fetch_add(1, Ordering::Relaxed);
            if k >= pieces {
                return;
            }
            format_piece(k, &mut piece);
            let mut a = match assembly.lock() {
                Ok(a) => a,
                Err(poisoned) => poisoned.into_inner(),
            };
            a.waiting.push((k, piece));
            // append every piece that is now next in line (never waiting for another thread)
            while let Some(w) = a.waiting.iter().position(|(j, _)| *j == a.next) {
                let (_, ready) = a.waiting.swap_remove(w);
                a.text.extend_from_slice(&ready);
                a.next += 1;
                a.spare.push(ready);
            }
            piece = a.spare.pop().unwrap_or_default();
        }
    };
    std::thread::scope(|s| {
        // a thread that cannot be started leaves its share to the others
        let helpers: Vec<_> = (1..threads)
            .filter_map(|_| std::thread::Builder::new().spawn_scoped(s, work).ok())
            .collect();
        work();
        for h in helpers {
            finished(h);
        }
    });
    let a = match assembly.into_inner() {
        Ok(a) => a,
        Err(poisoned) => poisoned.into_inner(),
    };
    debug_assert!(a.next == pieces && a.waiting.is_empty());
    Ok(a.text)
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
    if interrupt::requested() {
        return Err(atomic::interrupted());
    }
    let threads = worker_threads();
    // The figure and the .npy are made on threads of their own while traces.csv is formatted (on
    // all threads); the files are then written one after the other, in the same order as always.
    // (Either is made on this thread instead if no thread can be started.)
    let make_figure = || {
        let fig = figure::View::from_traces(traces, figure);
        let shapes = fig.shapes();
        (fig.svg_of(&shapes), fig.png_of(&shapes))
    };
    let make_npy = || npy::try_encode_traces(traces);
    std::thread::scope(|s| {
        let figure_job = std::thread::Builder::new()
            .spawn_scoped(s, make_figure)
            .ok();
        let npy_job = std::thread::Builder::new().spawn_scoped(s, make_npy).ok();
        let csv = traces_csv_bytes(traces, threads);
        let mut staged = atomic::Staging::new(dir)?;
        staged.write("traces.csv", &csv?)?;
        let npy = npy_job.map_or_else(make_npy, finished);
        staged.write("traces.npy", &npy?)?;
        staged.write("spikes.csv", spikes_csv(spikes)?.as_bytes())?;
        let mut json = serde_json::to_string_pretty(summary).map_err(io::Error::other)?;
        json.push('\n');
        staged.write("summary.json", json.as_bytes())?;
        let (svg, png) = figure_job.map_or_else(make_figure, finished);
        staged.write("figure.svg", svg.as_bytes())?;
        staged.write("figure.png", &png?)?;
        staged.commit()
    })
}

/// The result of a scoped thread; its panic, if it panicked, goes on in this thread.
fn finished<T>(job: std::thread::ScopedJoinHandle<'_, T>) -> T {
    match job.join() {
        Ok(v) => v,
        Err(e) => std::panic::resume_unwind(e),
    }
}
