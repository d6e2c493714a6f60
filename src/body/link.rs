//! The linking file `link.toml`: which MJCF to load, which mechanism variables drive which actuators
//! (`[[drive]]`), which body quantities are written into which mechanism variables (`[[sense]]`),
//! extra body traces (`[[record]]`) and the coupling rate (`[coupling]`). Format: docs/link-format.md.
//!
//! Parsing ([`LinkFile::parse`]) only checks the file's shape; [`LinkFile::resolve`] then looks every
//! name up in the loaded body and the neural simulation and checks the time steps agree.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::cosim::{NeuralSide, Overwritten};
use super::mujoco::{Body, ObjectKind, Probe};
use super::names;

#[derive(Debug, Clone, PartialEq)]
pub struct LinkError {
    pub file: PathBuf,
    /// 1-based line and column of the offending value, when known.
    pub line_col: Option<(usize, usize)>,
    pub message: String,
}

impl fmt::Display for LinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line_col {
            Some((l, c)) => write!(f, "{}:{l}:{c}: {}", self.file.display(), self.message),
            None => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}

impl std::error::Error for LinkError {}

/// An error at `span` of the linking file `file` (whose text is `text`).
pub(crate) fn error_at(
    file: &Path,
    text: &str,
    span: std::ops::Range<usize>,
    message: String,
) -> LinkError {
    LinkError {
        file: file.to_path_buf(),
        line_col: Some(line_col(text, span.start)),
        message,
    }
}

/// An error at the number if the file gives one that is NaN or infinite (`what` names it).
pub(crate) fn finite(
    file: &Path,
    text: &str,
    what: &str,
    x: &Option<Spanned<f64>>,
) -> Result<(), LinkError> {
    match x {
        Some(v) if !v.get_ref().is_finite() => Err(error_at(
            file,
            text,
            v.span(),
            format!("{what} must be a finite number, not {}", v.get_ref()),
        )),
        _ => Ok(()),
    }
}

/// A number given in the file, or `default` when it is not.
pub(crate) fn number(x: &Option<Spanned<f64>>, default: f64) -> f64 {
    x.as_ref().map_or(default, |v| *v.get_ref())
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkFile {
    /// The MJCF file, relative to the linking file's folder.
    pub mjcf: Spanned<String>,
    /// The MJCF keyframe the body starts from (its name, or `#i` for the i-th); absent: the
    /// model's reference configuration (qpos0), as `mj_resetData` leaves it.
    #[serde(default)]
    pub keyframe: Option<Spanned<String>>,
    #[serde(default)]
    pub coupling: CouplingSpec,
    #[serde(default, rename = "drive")]
    pub drives: Vec<DriveSpec>,
    /// Each entry's span is its `[[sense]]` header.
    #[serde(default, rename = "sense")]
    pub senses: Vec<Spanned<SenseSpec>>,
    /// Each entry's span is its `[[record]]` header.
    #[serde(default, rename = "record")]
    pub records: Vec<Spanned<RecordSpec>>,
    /// The model-level summary and figure (`[analysis]`, see [`super::analysis`]).
    #[serde(default)]
    pub analysis: Option<super::analysis::AnalysisSpec>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSpec {
    /// MuJoCo steps once every this many neural steps (1 = lockstep); its timestep must be k·dt.
    /// Absent = 1; [`CouplingSpec::every`] reads it.
    #[serde(default)]
    pub mujoco_every: Option<Spanned<usize>>,
    /// 2: the neural side steps on a thread of its own while MuJoCo steps (same numbers); 1: both
    /// on one thread. Default: 2 when the machine has more than one CPU.
    #[serde(default)]
    pub threads: Option<Spanned<usize>>,
}

impl CouplingSpec {
    /// MuJoCo steps once every this many neural steps (1 when not given).
    pub fn every(&self) -> usize {
        self.mujoco_every.as_ref().map_or(1, |k| *k.get_ref())
    }
}

/// The default of `[coupling] threads`: 2 when the machine has more than one CPU, else 1.
pub fn default_threads() -> usize {
    match std::thread::available_parallelism() {
        Ok(n) if n.get() > 1 => 2,
        _ => 1,
    }
}

/// `ctrl = clamp(sign · scale · value + offset, lo, hi)`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    /// A mechanism variable reference, e.g. `extensor_force.F` or `extensor(0.5).yt_muscle.F`.
    pub from: Spanned<String>,
    pub actuator: Spanned<String>,
    /// Default 1.
    #[serde(default)]
    pub scale: Option<Spanned<f64>>,
    /// Default 0.
    #[serde(default)]
    pub offset: Option<Spanned<f64>>,
    /// 1 (default) or -1.
    #[serde(default)]
    pub sign: Option<Spanned<f64>>,
    /// `[lo, hi]`: exactly two numbers (checked by [`LinkFile::parse`]).
    #[serde(default)]
    pub clamp: Option<Spanned<Vec<f64>>>,
}

impl DriveSpec {
    pub fn scale(&self) -> f64 {
        number(&self.scale, 1.0)
    }
    pub fn offset(&self) -> f64 {
        number(&self.offset, 0.0)
    }
    pub fn sign(&self) -> f64 {
        number(&self.sign, 1.0)
    }
    /// `(lo, hi)`, once [`LinkFile::parse`] has checked the list has two numbers.
    pub fn clamp(&self) -> Option<(f64, f64)> {
        match self.clamp.as_ref().map(|c| c.get_ref().as_slice()) {
            Some(&[lo, hi]) => Some((lo, hi)),
            _ => None,
        }
    }
}

/// `variable = scale · (quantity − reference) + offset`, written into every variable of `to`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SenseSpec {
    #[serde(default)]
    pub tendon: Option<Spanned<String>>,
    #[serde(default)]
    pub joint: Option<Spanned<String>>,
    #[serde(default)]
    pub actuator: Option<Spanned<String>>,
    #[serde(default)]
    pub sensor: Option<Spanned<String>>,
    /// tendon: `length` (default) or `velocity`; joint: `angle` (default) or `velocity`;
    /// actuator: `force`; sensor: `value` (the default and only one).
    #[serde(default)]
    pub quantity: Option<Spanned<String>>,
    /// Which scalar of a multi-dimensional sensor (0-based, default 0); only for a sensor.
    #[serde(default)]
    pub index: Option<Spanned<usize>>,
    /// One variable reference or a list of them.
    pub to: Spanned<toml::Value>,
    /// Default 1.
    #[serde(default)]
    pub scale: Option<Spanned<f64>>,
    /// Default 0.
    #[serde(default)]
    pub offset: Option<Spanned<f64>>,
    /// Subtract the quantity's value at the initial configuration (after `mj_forward`).
    #[serde(default)]
    pub reference: bool,
}

/// An extra trace of a body quantity (`name` is its column in traces.csv).
/// `value = scale · (quantity − reference) + offset`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    pub name: Spanned<String>,
    #[serde(default)]
    pub tendon: Option<Spanned<String>>,
    #[serde(default)]
    pub joint: Option<Spanned<String>>,
    #[serde(default)]
    pub actuator: Option<Spanned<String>>,
    #[serde(default)]
    pub sensor: Option<Spanned<String>>,
    /// As for a sense, and for an actuator also `ctrl` (the control MuJoCo applied).
    #[serde(default)]
    pub quantity: Option<Spanned<String>>,
    #[serde(default)]
    pub index: Option<Spanned<usize>>,
    /// Default 1.
    #[serde(default)]
    pub scale: Option<Spanned<f64>>,
    /// Default 0.
    #[serde(default)]
    pub offset: Option<Spanned<f64>>,
    #[serde(default)]
    pub reference: bool,
}

/// A drive with its names looked up.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive<V> {
    pub from: String,
    pub var: V,
    pub actuator_name: String,
    pub actuator: usize,
    pub scale: f64,
    pub offset: f64,
    pub sign: f64,
    pub clamp: Option<(f64, f64)>,
}

impl<V> Drive<V> {
    /// The control written for a neural value.
    #[inline]
    pub fn ctrl(&self, value: f64) -> f64 {
        let c = self.sign * self.scale * value + self.offset;
        match self.clamp {
            Some((lo, hi)) => c.clamp(lo, hi),
            None => c,
        }
    }
}

/// What a sense or record reads from the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// A tendon length or velocity, joint angle or velocity, actuator force or sensor value.
    Probe(Probe),
    /// The control actuator `actuator` acts with in a step: `mjData.ctrl` (what the drive wrote),
    /// clipped to the actuator's ctrlrange when it is ctrllimited (`range`), as MuJoCo clips it
    /// when it computes the actuator's force (unless the model turns clipping off). MuJoCo leaves
    /// `mjData.ctrl` itself unclipped.
    Ctrl {
        actuator: usize,
        range: Option<(f64, f64)>,
    },
}

/// `x` clipped to `[lo, hi]` the way MuJoCo clips a control: below `lo` gives `lo`, above `hi`
/// gives `hi`, anything else (NaN too) is kept. Never panics.
#[inline(always)]
pub(crate) fn clip(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

impl Reading {
    #[inline]
    pub fn read(&self, body: &Body) -> f64 {
        match *self {
            Reading::Probe(p) => body.read(p),
            Reading::Ctrl { actuator, range } => {
                let c = body.ctrl(actuator);
                range.map_or(c, |(lo, hi)| clip(c, lo, hi))
            }
        }
    }
}

/// A body quantity mapped linearly: `scale · (read − reference) + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mapped {
    pub read: Reading,
    pub scale: f64,
    pub offset: f64,
    /// 0 unless `reference = true`, then the quantity at the initial configuration.
    pub reference: f64,
}

impl Mapped {
    #[inline]
    pub fn value(&self, body: &Body) -> f64 {
        self.scale * (self.read.read(body) - self.reference) + self.offset
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Sense<V> {
    /// e.g. `tendon extensor length`.
    pub label: String,
    pub source: Mapped,
    pub targets: Vec<V>,
    pub target_names: Vec<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub name: String,
    pub source: Mapped,
}

/// A linking file with every name resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Link<V> {
    pub file: PathBuf,
    pub mjcf: PathBuf,
    /// The MJCF keyframe the body starts from (`None`: qpos0).
    pub keyframe: Option<usize>,
    pub mujoco_every: usize,
    /// 1 or 2 (`[coupling] threads`, resolved).
    pub threads: usize,
    pub drives: Vec<Drive<V>>,
    pub senses: Vec<Sense<V>>,
    pub records: Vec<Record>,
    /// Things that are allowed but probably not meant, each `file:line:col: warning: …`; the run
    /// prints them once, before it starts.
    pub warnings: Vec<String>,
    /// What the run does that the user may not expect, each `file:line:col: note: …`; printed
    /// like the warnings, but not with `--quiet`.
    pub notes: Vec<String>,
}

/// 1-based (line, column) of a byte offset.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// A TOML error of a linking file in its words: the entry it is about (``drive #1, `clamp`: expected
/// a list, got …``), and for a table written with the wrong brackets, the right ones.
fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let (key, message) = crate::sim::model::toml_key_and_message(text, e);
    let header = e.span().and_then(|span| {
        let start = text[..span.start.min(text.len())]
            .rfind('\n')
            .map_or(0, |i| i + 1);
        let line = text[start..].lines().next()?.trim();
        let double = line.starts_with("[[");
        let name = line.trim_start_matches('[').split(']').next()?.trim();
        line.starts_with('[').then(|| (double, name.to_string()))
    });
    match header {
        Some((true, name))
            if message.contains("got a table") && !message.contains("expected a list") =>
        {
            format!("`{name}` is a table: write `[{name}]`, not `[[{name}]]`")
        }
        Some((false, name)) if message.contains("expected a list, got a table") => format!(
            "`{name}` is a list of tables: write `[[{name}]]` (once per entry), not `[{name}]`"
        ),
        _ if key.is_empty() => message,
        _ => {
            let last = key.rsplit('.').next().unwrap_or("");
            let message = match last {
                "mujoco_every" => message.replace(
                    "expected a whole number (0 or more)",
                    "expected a whole number ≥ 1 (MuJoCo steps once every this many neural steps; 1 = lockstep)",
                ),
                "threads" => message.replace(
                    "expected a whole number (0 or more)",
                    "expected 1 or 2",
                ),
                "clamp" => message.replace(
                    "expected a list,",
                    "expected a list of two numbers `[lo, hi]`,",
                ),
                _ => message,
            };
            format!("{}: {message}", entry_words(&key))
        }
    }
}

/// A TOML key path in the words the other errors of a linking file use: `drive[0].clamp` →
/// ``drive #1, `clamp` ``, `sense[4]` → `sense #5` (entries count from 1); other keys quoted.
fn entry_words(key: &str) -> String {
    let entry = ["drive", "sense", "record"].iter().find_map(|list| {
        let rest = key.strip_prefix(list)?.strip_prefix('[')?;
        let (index, rest) = rest.split_once(']')?;
        let n = index.parse::<usize>().ok()?;
        Some((list, n + 1, rest.strip_prefix('.').unwrap_or(rest)))
    });
    match entry {
        Some((list, n, "")) => format!("{list} #{n}"),
        Some((list, n, field)) => format!("{list} #{n}, `{field}`"),
        None => format!("`{key}`"),
    }
}

/// The parsed file together with its text (for line numbers in later errors).
#[derive(Debug, Clone)]
pub struct ParsedLink {
    pub path: PathBuf,
    pub text: String,
    pub file: LinkFile,
}

impl LinkFile {
    /// Parses `text` (`path` is used in messages and to find the MJCF).
    pub fn parse(text: &str, path: &Path) -> Result<ParsedLink, LinkError> {
        let file: LinkFile = toml::from_str(text).map_err(|e| LinkError {
            file: path.to_path_buf(),
            line_col: e.span().map(|s| line_col(text, s.start)),
            message: toml_message(text, &e),
        })?;
        let parsed = ParsedLink {
            path: path.to_path_buf(),
            text: text.to_string(),
            file,
        };
        parsed.check_shape()?;
        Ok(parsed)
    }

    /// Reads and parses a linking file.
    pub fn load(path: &Path) -> Result<ParsedLink, LinkError> {
        let text = std::fs::read_to_string(path).map_err(|e| LinkError {
            file: path.to_path_buf(),
            line_col: None,
            message: format!("cannot read the linking file: {e}"),
        })?;
        LinkFile::parse(&text, path)
    }
}

/// Which body quantity a `[[sense]]` or `[[record]]` entry reads, before lookup.
struct SourceFields<'a> {
    /// The entry's table header (`[[sense]]`), for the mistakes that have no value to point at.
    header: std::ops::Range<usize>,
    tendon: &'a Option<Spanned<String>>,
    joint: &'a Option<Spanned<String>>,
    actuator: &'a Option<Spanned<String>>,
    sensor: &'a Option<Spanned<String>>,
    quantity: &'a Option<Spanned<String>>,
    index: &'a Option<Spanned<usize>>,
    scale: &'a Option<Spanned<f64>>,
    offset: &'a Option<Spanned<f64>>,
    reference: bool,
    /// A `[[record]]` (which may also read an actuator's `ctrl`), not a `[[sense]]`.
    record: bool,
}

impl<'a> SourceFields<'a> {
    fn of_sense(s: &'a Spanned<SenseSpec>) -> SourceFields<'a> {
        let (header, s) = (s.span(), s.get_ref());
        SourceFields {
            header,
            tendon: &s.tendon,
            joint: &s.joint,
            actuator: &s.actuator,
            sensor: &s.sensor,
            quantity: &s.quantity,
            index: &s.index,
            scale: &s.scale,
            offset: &s.offset,
            reference: s.reference,
            record: false,
        }
    }

    fn of_record(r: &'a Spanned<RecordSpec>) -> SourceFields<'a> {
        let (header, r) = (r.span(), r.get_ref());
        SourceFields {
            header,
            tendon: &r.tendon,
            joint: &r.joint,
            actuator: &r.actuator,
            sensor: &r.sensor,
            quantity: &r.quantity,
            index: &r.index,
            scale: &r.scale,
            offset: &r.offset,
            reference: r.reference,
            record: true,
        }
    }
}

/// `models/x/../leg.xml` as `models/leg.xml`: a `..` after a folder name drops both (on the text
/// alone, so only for a path checked to be the same file; a `..` at the start or after another
/// `..` stays).
fn without_dot_dot(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut parts: Vec<Component> = Vec::new();
    for c in path.components() {
        match (c, parts.last()) {
            (Component::CurDir, Some(_)) => {}
            (Component::ParentDir, Some(Component::Normal(_))) => {
                parts.pop();
            }
            _ => parts.push(c),
        }
    }
    if parts.is_empty() {
        return PathBuf::from(".");
    }
    parts.iter().collect()
}

/// A time in seconds as an MJCF would write it: `2.5e-5`, and `0` (not `0e0`).
fn seconds(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:e}")
    }
}

/// "a tendon", "an actuator".
fn with_article(noun: &str) -> String {
    let an = noun.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {noun}", if an { "an" } else { "a" })
}

/// `` `a` or `b` ``.
fn either(words: &[&str]) -> String {
    let quoted: Vec<String> = words.iter().map(|w| format!("`{w}`")).collect();
    quoted.join(" or ")
}

impl ParsedLink {
    fn err_at<T>(&self, span: std::ops::Range<usize>, message: String) -> Result<T, LinkError> {
        Err(self.error_at(span, message))
    }

    fn error_at(&self, span: std::ops::Range<usize>, message: String) -> LinkError {
        error_at(&self.path, &self.text, span, message)
    }

    /// `file:line:col: warning: message`.
    fn warning_at(&self, span: std::ops::Range<usize>, message: String) -> String {
        let (l, c) = line_col(&self.text, span.start);
        format!("{}:{l}:{c}: warning: {message}", self.path.display())
    }

    /// The MJCF path, relative to the linking file's folder.
    pub fn mjcf_path(&self) -> PathBuf {
        let dir = self.path.parent().unwrap_or(Path::new("."));
        let joined = dir.join(self.file.mjcf.get_ref());
        // shorter, for messages and summary.json, when it is the same file (a symlinked folder
        // before a `..` would make it another)
        let short = without_dot_dot(&joined);
        let same = |a: &Path, b: &Path| {
            std::fs::canonicalize(a).is_ok_and(|a| std::fs::canonicalize(b).is_ok_and(|b| a == b))
        };
        if same(&short, &joined) { short } else { joined }
    }

    /// Loads the MJCF the file names; a missing file, a folder or a model MuJoCo refuses is an
    /// error at the `mjcf` value.
    pub fn load_body(&self) -> Result<Body, LinkError> {
        let path = self.mjcf_path();
        let span = self.file.mjcf.span();
        let given = self.file.mjcf.get_ref();
        if path.is_dir() {
            return self.err_at(
                span,
                format!(
                    "mjcf = \"{given}\": {} is a folder; name the MJCF file (an .xml) in it",
                    path.display()
                ),
            );
        }
        if !path.exists() {
            return self.err_at(
                span,
                format!("mjcf = \"{given}\": no such file {} (the path is relative to the linking file's folder)", path.display()),
            );
        }
        Body::load(&path).map_err(|e| {
            let message = match e {
                super::mujoco::BodyError::Load { path, message } => {
                    format!("cannot load {}: {message}", path.display())
                }
                other => other.to_string(),
            };
            self.error_at(span, format!("mjcf = \"{given}\": {message}"))
        })
    }

    /// An error if a number the file gives is NaN or infinite.
    fn finite(&self, what: &str, key: &str, x: &Option<Spanned<f64>>) -> Result<(), LinkError> {
        finite(&self.path, &self.text, &format!("{what}: `{key}`"), x)
    }

    /// Checks what can be checked without the body and the neural model.
    fn check_shape(&self) -> Result<(), LinkError> {
        let f = &self.file;
        if let Some(k) = &f.coupling.mujoco_every
            && *k.get_ref() == 0
        {
            return self.err_at(
                k.span(),
                "[coupling] mujoco_every must be at least 1 (1 = lockstep)".into(),
            );
        }
        if let Some(t) = &f.coupling.threads
            && *t.get_ref() != 1
            && *t.get_ref() != 2
        {
            let message = format!(
                "[coupling] threads must be 1 (MuJoCo and the neural side on one thread) or 2 (the neural side on a thread of its own), not {}",
                t.get_ref()
            );
            return self.err_at(t.span(), message);
        }
        for (i, d) in f.drives.iter().enumerate() {
            let what = format!("drive #{}", i + 1);
            self.finite(&what, "scale", &d.scale)?;
            self.finite(&what, "offset", &d.offset)?;
            if let Some(sign) = &d.sign
                && *sign.get_ref() != 1.0
                && *sign.get_ref() != -1.0
            {
                return self.err_at(
                    sign.span(),
                    format!("{what}: sign must be 1 or -1, not {}", sign.get_ref()),
                );
            }
            if let Some(c) = &d.clamp {
                let &[lo, hi] = c.get_ref().as_slice() else {
                    return self.err_at(
                        c.span(),
                        format!(
                            "{what}: clamp = [lo, hi] takes exactly two numbers, got {}",
                            c.get_ref().len()
                        ),
                    );
                };
                if !lo.is_finite() || !hi.is_finite() {
                    return self.err_at(
                        c.span(),
                        format!(
                            "{what}: clamp = [lo, hi] needs two finite numbers, got [{lo}, {hi}]"
                        ),
                    );
                }
                if lo > hi {
                    return self.err_at(
                        c.span(),
                        format!("{what}: clamp = [lo, hi] needs lo <= hi, got [{lo}, {hi}]"),
                    );
                }
            }
        }
        for (i, s) in f.senses.iter().enumerate() {
            let what = format!("sense #{}", i + 1);
            self.source_kind(&what, &SourceFields::of_sense(s))?;
            self.target_names(i, s.get_ref())?;
        }
        for (i, r) in f.records.iter().enumerate() {
            let what = format!("record #{} (`{}`)", i + 1, r.get_ref().name.get_ref());
            self.source_kind(&what, &SourceFields::of_record(r))?;
        }
        if let Some(a) = &f.analysis {
            a.check_shape(&self.path, &self.text)?;
        }
        Ok(())
    }

    fn target_names(&self, i: usize, s: &SenseSpec) -> Result<Vec<String>, LinkError> {
        let bad = || {
            self.err_at(
                s.to.span(),
                format!("sense #{}: `to` must be a variable reference or a list of them, e.g. \"extensor(0.5).yt_muscle.L\"", i + 1),
            )
        };
        match s.to.get_ref() {
            toml::Value::String(v) => Ok(vec![v.clone()]),
            toml::Value::Array(items) if !items.is_empty() => {
                let mut out = Vec::new();
                for it in items {
                    match it {
                        toml::Value::String(v) => out.push(v.clone()),
                        _ => return bad(),
                    }
                }
                Ok(out)
            }
            _ => bad(),
        }
    }

    /// Which kind of body object an entry reads (`tendon`, …), its name and the quantity, with the
    /// entry's numbers checked; `what` names the entry in messages (`sense #2`).
    fn source_kind<'a>(
        &self,
        what: &str,
        s: &SourceFields<'a>,
    ) -> Result<(&'static str, &'a Spanned<String>, &'static str), LinkError> {
        self.finite(what, "scale", s.scale)?;
        self.finite(what, "offset", s.offset)?;
        let given: Vec<(&'static str, &Spanned<String>)> = [
            ("tendon", s.tendon),
            ("joint", s.joint),
            ("actuator", s.actuator),
            ("sensor", s.sensor),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.as_ref().map(|v| (k, v)))
        .collect();
        let (key, name) = match given.as_slice() {
            [one] => *one,
            [] => {
                return self.err_at(
                    s.header.clone(),
                    format!("{what}: give one of `tendon`, `joint`, `actuator` or `sensor` (the body quantity it reads)"),
                );
            }
            [_, second, ..] => {
                return self.err_at(
                    second.1.span(),
                    format!("{what}: give only one of `tendon`, `joint`, `actuator` or `sensor`"),
                );
            }
        };
        if let Some(index) = s.index
            && key != "sensor"
        {
            return self.err_at(
                index.span(),
                format!("{what}: `index` picks one value of a multi-dimensional sensor; {} has one value (remove `index`)", with_article(key)),
            );
        }
        let allowed: &[&'static str] = match key {
            "tendon" => &["length", "velocity"],
            "joint" => &["angle", "velocity"],
            "actuator" if s.record => &["force", "ctrl"],
            "actuator" => &["force"],
            _ => &["value"],
        };
        let Some(q) = s.quantity else {
            return Ok((key, name, allowed[0]));
        };
        let (q, span) = (q.get_ref().as_str(), q.span());
        if let Some(&known) = allowed.iter().find(|a| **a == q) {
            return Ok((key, name, known));
        }
        if key == "actuator" && q == "ctrl" {
            return self.err_at(
                span,
                format!("{what}: a sense cannot read an actuator's `ctrl` (the drives write it from the neural side); sense its `force`, or record the control with a [[record]]"),
            );
        }
        let noun = with_article(key);
        let msg = match names::closest(q, allowed.iter().copied()) {
            Some(c) => format!(
                "{what}: {noun} has no quantity `{q}`; did you mean `{c}`? (use {})",
                either(allowed)
            ),
            None => format!(
                "{what}: {noun} has no quantity `{q}`; use {}",
                either(allowed)
            ),
        };
        self.err_at(span, msg)
    }

    /// Looks up one body quantity; `what` names the entry in messages (`sense #2`).
    fn source(
        &self,
        body: &Body,
        what: &str,
        s: &SourceFields,
    ) -> Result<(String, Reading), LinkError> {
        let (key, name, q) = self.source_kind(what, s)?;
        let n = name.get_ref().as_str();
        let index = s.index.as_ref().map_or(0, |i| *i.get_ref());
        let reading = match (key, q) {
            ("tendon", "length") => body.tendon_length_probe(n).map(Reading::Probe),
            ("tendon", _) => body.tendon_velocity_probe(n).map(Reading::Probe),
            ("joint", "angle") => body.joint_position_probe(n).map(Reading::Probe),
            ("joint", _) => body.joint_velocity_probe(n).map(Reading::Probe),
            ("actuator", "ctrl") => match body.id(ObjectKind::Actuator, n) {
                Ok(a) if body.actuator_has_delay(a) => {
                    return self.err_at(
                        name.span(),
                        format!("{what}: actuator `{n}` has a delay, so MuJoCo acts with an earlier control than the one in its `ctrl`; record its `force` (what it acted with) instead"),
                    );
                }
                found => found.map(|a| Reading::Ctrl {
                    actuator: a,
                    range: body.ctrl_range(a),
                }),
            },
            ("actuator", _) => body.actuator_force_probe(n).map(Reading::Probe),
            _ => body.sensor_probe(n, index).map(Reading::Probe),
        };
        match reading {
            Ok(r) => Ok((format!("{key} {n} {q}"), r)),
            Err(e) => self.err_at(
                name.span(),
                format!("{what}: {e} (in {})", body.path().display()),
            ),
        }
    }

    fn mapped(
        &self,
        body: &mut Body,
        what: &str,
        s: &SourceFields,
    ) -> Result<(String, Mapped), LinkError> {
        let (label, read) = self.source(body, what, s)?;
        // the reference configuration: the model's initial state, after mj_forward
        let reference = if s.reference {
            body.reset();
            body.forward();
            read.read(body)
        } else {
            0.0
        };
        Ok((
            label,
            Mapped {
                read,
                scale: number(s.scale, 1.0),
                offset: number(s.offset, 0.0),
                reference,
            },
        ))
    }

    fn neural_var<N: NeuralSide>(
        &self,
        neural: &N,
        name: &str,
        span: std::ops::Range<usize>,
        what: &str,
    ) -> Result<N::Var, LinkError> {
        neural.resolve(name).or_else(|msg| {
            let mut msg = format!("{what}: {msg}");
            // a POINTER or an array named without its index is a real name: nothing to suggest
            if !msg.contains("did you mean") && !msg.contains("POINTER") && !msg.contains("array") {
                let known = neural.known_variables();
                if let Some(c) = names::closest(name, known.iter().map(String::as_str)) {
                    msg.push_str(&format!("; did you mean `{c}`?"));
                }
            }
            self.err_at(span, msg)
        })
    }

    /// Resolves every name against the body and the neural model, and checks the time steps:
    /// MuJoCo's timestep (s) must equal `mujoco_every` × the neural dt (ms).
    pub fn resolve<N: NeuralSide>(
        &self,
        body: &mut Body,
        neural: &N,
    ) -> Result<Link<N::Var>, LinkError> {
        let f = &self.file;
        self.check_timestep(body, neural)?;
        let mut warnings = Vec::new();
        let drives = self.resolve_drives(body, neural, &mut warnings)?;
        let senses = self.resolve_senses(body, neural, &mut warnings)?;
        let records = self.resolve_records(body, neural)?;
        let mut notes = Vec::new();
        let keyframe = self.resolve_keyframe(body, &mut notes)?;
        let k = f.coupling.every();
        body.reset();
        Ok(Link {
            file: self.path.clone(),
            mjcf: self.mjcf_path(),
            keyframe,
            mujoco_every: k,
            threads: f
                .coupling
                .threads
                .as_ref()
                .map_or_else(default_threads, |t| *t.get_ref()),
            drives,
            senses,
            records,
            warnings,
            notes,
        })
    }

    /// The keyframe's id: a name of the MJCF's keyframes, or `#i`. Without one, a note when the
    /// MJCF has keyframes (the run does not start from them unless asked).
    fn resolve_keyframe(
        &self,
        body: &Body,
        notes: &mut Vec<String>,
    ) -> Result<Option<usize>, LinkError> {
        let names = body.names(ObjectKind::Keyframe);
        let Some(key) = &self.file.keyframe else {
            if !names.is_empty() {
                let (l, c) = line_col(&self.text, self.file.mjcf.span().start);
                notes.push(format!(
                    "{}:{l}:{c}: note: the MJCF has keyframes ({}), but the run starts from the model's reference configuration (qpos0), as mj_resetData leaves it; to start from one, add keyframe = \"{}\" to the linking file",
                    self.path.display(),
                    names.join(", "),
                    names[0]
                ));
            }
            return Ok(None);
        };
        let name = key.get_ref();
        if names.is_empty() {
            return self.err_at(
                key.span(),
                format!(
                    "keyframe `{name}`: {} has no keyframes (<keyframe><key …/></keyframe>)",
                    body.path().display()
                ),
            );
        }
        let index = name.strip_prefix('#').and_then(|i| i.parse::<usize>().ok());
        match index {
            Some(i) if i < names.len() => return Ok(Some(i)),
            Some(i) if !names.contains(name) => {
                return self.err_at(
                    key.span(),
                    format!(
                        "keyframe `#{i}`: {} has {} keyframe{} (#0 to #{}: {})",
                        body.path().display(),
                        names.len(),
                        if names.len() == 1 { "" } else { "s" },
                        names.len().saturating_sub(1),
                        names.join(", ")
                    ),
                );
            }
            _ => {}
        }
        body.id(ObjectKind::Keyframe, name)
            .map(Some)
            .or_else(|e| self.err_at(key.span(), e.to_string()))
    }

    /// MuJoCo's timestep must be `mujoco_every` neural steps.
    fn check_timestep<N: NeuralSide>(&self, body: &Body, neural: &N) -> Result<(), LinkError> {
        let f = &self.file;
        let k = f.coupling.every();
        let want = k as f64 * neural.dt() * 1e-3;
        let have = body.timestep();
        if (have - want).abs() > 1e-9 * want.abs() {
            let how = if k == 1 {
                format!(
                    "lockstep coupling needs MuJoCo's timestep to equal the neural dt ({} ms = {} s)",
                    neural.dt(),
                    seconds(want)
                )
            } else {
                format!(
                    "mujoco_every = {k} needs MuJoCo's timestep to be {k} × the neural dt ({} ms), i.e. {} s",
                    neural.dt(),
                    seconds(want)
                )
            };
            // point at mujoco_every when it was given, else at the MJCF
            let span = f
                .coupling
                .mujoco_every
                .as_ref()
                .map_or(f.mjcf.span(), |k| k.span());
            return self.err_at(
                span,
                format!("{how}, but {} has a timestep of {} s (`<option timestep=…>`, 0.002 when the file gives none); change the MJCF's timestep, the model's dt or [coupling] mujoco_every", body.path().display(), seconds(have)),
            );
        }
        Ok(())
    }

    /// The drives, each checked against the model and the body (warnings about clamps go to
    /// `warnings`).
    fn resolve_drives<N: NeuralSide>(
        &self,
        body: &Body,
        neural: &N,
        warnings: &mut Vec<String>,
    ) -> Result<Vec<Drive<N::Var>>, LinkError> {
        let f = &self.file;
        let mut drives = Vec::new();
        for (i, d) in f.drives.iter().enumerate() {
            let what = format!("drive #{}", i + 1);
            let var = self.neural_var(neural, d.from.get_ref(), d.from.span(), &what)?;
            let actuator = match body.id(ObjectKind::Actuator, d.actuator.get_ref()) {
                Ok(a) => a,
                Err(e) => {
                    return self.err_at(
                        d.actuator.span(),
                        format!("{what}: {e} (in {})", body.path().display()),
                    );
                }
            };
            if let Some(j) = drives
                .iter()
                .position(|x: &Drive<N::Var>| x.actuator == actuator)
            {
                return self.err_at(
                    d.actuator.span(),
                    format!(
                        "{what}: actuator `{}` is already driven by drive #{}; an actuator has one control (add the two values in a mechanism if both should act)",
                        d.actuator.get_ref(),
                        j + 1
                    ),
                );
            }
            if let (Some(c), Some((lo, hi)), Some((rlo, rhi))) =
                (&d.clamp, d.clamp(), body.ctrl_range(actuator))
                && (lo < rlo || hi > rhi)
            {
                warnings.push(self.warning_at(
                    c.span(),
                    format!(
                        "{what}: clamp = [{lo}, {hi}] is wider than actuator `{}`'s ctrlrange [{rlo}, {rhi}] in {} (ctrllimited): MuJoCo clips the control to [{rlo}, {rhi}] before it acts, so controls beyond it act as the range's ends",
                        d.actuator.get_ref(),
                        body.path().display()
                    ),
                ));
            }
            drives.push(Drive {
                from: d.from.get_ref().clone(),
                var,
                actuator_name: d.actuator.get_ref().clone(),
                actuator,
                scale: d.scale(),
                offset: d.offset(),
                sign: d.sign(),
                clamp: d.clamp(),
            });
        }
        Ok(drives)
    }

    /// The senses, each target variable checked: not `t`, written by one sense only, and not one the
    /// neural side overwrites every step (an ion current is refused, an ASSIGNED variable warned
    /// about in `warnings`).
    fn resolve_senses<N: NeuralSide>(
        &self,
        body: &mut Body,
        neural: &N,
        warnings: &mut Vec<String>,
    ) -> Result<Vec<Sense<N::Var>>, LinkError> {
        let f = &self.file;
        let mut senses = Vec::new();
        // every variable a sense writes: (variable, which sense, its name there)
        let mut written: Vec<(N::Var, usize, String)> = Vec::new();
        for (i, spanned) in f.senses.iter().enumerate() {
            let s = spanned.get_ref();
            let what = format!("sense #{}", i + 1);
            let (label, source) = self.mapped(body, &what, &SourceFields::of_sense(spanned))?;
            let target_names = self.target_names(i, s)?;
            let mut targets = Vec::new();
            for t in &target_names {
                if t.trim() == "t" {
                    // writing it would move the neural simulator's clock
                    return self.err_at(
                        s.to.span(),
                        format!("{what}: `t` is the simulation time and cannot be written by a sense; name a mechanism variable, e.g. \"extensor(0.5).yt_muscle.L\""),
                    );
                }
                let var = self.neural_var(neural, t, s.to.span(), &what)?;
                if let Some(j) = neural.played(var) {
                    return self.err_at(
                        s.to.span(),
                        format!("{what}: `{t}` is played by play[{j}] of the model file ([[play]]): a variable has one writer; sense into another variable, or drop the play"),
                    );
                }
                if let Some((_, _, earlier)) = written.iter().find(|(v, j, _)| *v == var && *j == i)
                {
                    let same = if earlier == t {
                        String::new()
                    } else {
                        format!(" (also as `{earlier}`)")
                    };
                    return self.err_at(
                        s.to.span(),
                        format!(
                            "{what}: `{t}` is listed twice in `to`{same}; name each variable once"
                        ),
                    );
                }
                if let Some((_, j, earlier)) = written.iter().find(|(v, j, _)| *v == var && *j != i)
                {
                    let same = if earlier == t {
                        String::new()
                    } else {
                        format!(" (as `{earlier}`)")
                    };
                    return self.err_at(
                        s.to.span(),
                        format!(
                            "{what}: `{t}` is already written by sense #{}{same}; a variable holds one sensed value (add the two quantities in a mechanism if both should act)",
                            j + 1
                        ),
                    );
                }
                match neural.overwritten_each_step(var) {
                    Some(Overwritten::IonCurrent { ion }) => {
                        return self.err_at(
                            s.to.span(),
                            format!("{what}: `{t}` is the total {ion} current there, which the simulator sums afresh from the mechanisms that write i{ion} every step, so a sensed value would be overwritten before anything reads it; write the quantity into a mechanism's PARAMETER and let that mechanism use it"),
                        );
                    }
                    Some(Overwritten::ByMechanism { mechanism, block }) => {
                        warnings.push(self.warning_at(
                            s.to.span(),
                            format!("{what}: `{t}` is assigned by {mechanism}'s {block} every step, so the sensed value is overwritten within each step (only statements that run before that assignment see it); sense into a PARAMETER (declared RANGE) instead"),
                        ));
                    }
                    Some(Overwritten::ParameterByMechanism { mechanism, block }) => {
                        warnings.push(self.warning_at(
                            s.to.span(),
                            format!("{what}: `{t}` is a PARAMETER, but {mechanism}'s {block} assigns it every step, so the sensed value is overwritten within each step (only statements that run before that assignment see it); sense into a PARAMETER no block assigns instead"),
                        ));
                    }
                    Some(Overwritten::State { mechanism }) => {
                        warnings.push(self.warning_at(
                            s.to.span(),
                            format!("{what}: `{t}` is a STATE of {mechanism}, which integrates it every step: the sensed value only becomes the starting point of that step's update and is replaced by its result (the sense resets the state every step); sense into a PARAMETER (declared RANGE) that the mechanism uses instead"),
                        ));
                    }
                    Some(Overwritten::MembranePotential) => {
                        warnings.push(self.warning_at(
                            s.to.span(),
                            format!("{what}: `{t}` is a membrane potential: the sense sets it every step, like a voltage clamp without a clamp current (no current is injected or recorded, and the cable solve replaces the value within the step); to move the potential, sense into a current source's PARAMETER (an IClamp's amp, or a mechanism's) instead"),
                        ));
                    }
                    None => {}
                }
                written.push((var, i, t.clone()));
                targets.push(var);
            }
            senses.push(Sense {
                label,
                source,
                targets,
                target_names,
            });
        }
        Ok(senses)
    }

    /// The records, their names new (not `t`, not another record's or a neural trace's).
    fn resolve_records<N: NeuralSide>(
        &self,
        body: &mut Body,
        neural: &N,
    ) -> Result<Vec<Record>, LinkError> {
        let f = &self.file;
        let mut records = Vec::new();
        let neural_traces = neural.trace_names();
        for (i, spanned) in f.records.iter().enumerate() {
            let r = spanned.get_ref();
            let what = format!("record #{} (`{}`)", i + 1, r.name.get_ref());
            let (_, source) = self.mapped(body, &what, &SourceFields::of_record(spanned))?;
            if let Some(why) = crate::out::column_name_problem(r.name.get_ref()) {
                return self.err_at(r.name.span(), format!("{what}: {why}"));
            }
            if records.iter().any(|x: &Record| x.name == *r.name.get_ref()) {
                return self.err_at(
                    r.name.span(),
                    format!("{what}: a second record with this name"),
                );
            }
            if r.name.get_ref() == "t" {
                return self.err_at(
                    r.name.span(),
                    format!("{what}: `t` is the time column of the traces; choose another name"),
                );
            }
            if neural_traces.contains(r.name.get_ref()) {
                return self.err_at(
                    r.name.span(),
                    format!("{what}: the neural model records a trace of this name too (a [[record]] of model.toml); rename one of them"),
                );
            }
            records.push(Record {
                name: r.name.get_ref().clone(),
                source,
            });
        }
        Ok(records)
    }
}

#[cfg(test)]
mod path_tests {
    use super::without_dot_dot;
    use std::path::Path;

    #[test]
    fn a_folder_then_dot_dot_drops_both() {
        let p = |s: &str| without_dot_dot(Path::new(s)).display().to_string();
        assert_eq!(p("models/x/../rat/leg.xml"), "models/rat/leg.xml");
        assert_eq!(p("./models/./x/leg.xml"), "./models/x/leg.xml");
        assert_eq!(p("../x/../leg.xml"), "../leg.xml");
        assert_eq!(p("/a/b/../c.xml"), "/a/c.xml");
        assert_eq!(p("x/.."), ".");
    }
}
