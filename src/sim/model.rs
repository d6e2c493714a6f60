//! The model file (`model.toml`, docs/model-format.md): serde structures, parsing and the checks that
//! need no mechanism (the ones that do are in `build`). Every error names the file and the key.

use super::morphology::{self, Point3d, Segments};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// A mistake in a model file: which file, which key, and what was expected.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError {
    pub file: PathBuf,
    /// Dotted key path (`section[0].insert.hh.gnabar`), or empty when the whole file is at fault.
    pub key: String,
    pub message: String,
    /// Line and column (from 1) of the key's value in the file, when known.
    pub line_col: Option<(usize, usize)>,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((line, col)) = self.line_col {
            write!(f, ":{line}:{col}")?;
        }
        if !self.key.is_empty() {
            write!(f, ": `{}`", self.key)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ModelError {}

impl ModelError {
    pub fn new(file: &Path, key: impl Into<String>, message: impl Into<String>) -> ModelError {
        ModelError {
            file: file.to_path_buf(),
            key: key.into(),
            message: message.into(),
            line_col: None,
        }
    }

    /// The error with the place of its key in `text` (the model file's text): the value of
    /// `section[0].insert.hh.gnabar`, or the name of a table such as `section[0].insert.hhx`; the
    /// deepest part of the key the file has when the rest is missing.
    pub fn at_key_in(mut self, text: &str) -> ModelError {
        if self.line_col.is_none() && !self.key.is_empty() {
            self.line_col = place_of_key(text, &self.key);
        }
        self
    }
}

/// Line and column (from 1) of a dotted key such as `record[2].name` in model-file text: its
/// value, or a table's name (see [`ModelError::at_key_in`]).
pub fn place_of_key(text: &str, key: &str) -> Option<(usize, usize)> {
    key_offset(text, key).map(|offset| crate::body::link::line_col(text, offset))
}

/// One step of a dotted key path: a table key or an array index.
enum KeyPart<'a> {
    Name(&'a str),
    Index(usize),
}

/// `section[0].insert.hh` → section, [0], insert, hh. None for a path this cannot read.
fn key_parts(key: &str) -> Option<Vec<KeyPart<'_>>> {
    let mut parts = Vec::new();
    for dotted in key.split('.') {
        let (name, mut rest) = dotted.split_once('[').map_or((dotted, ""), |(n, r)| (n, r));
        if !name.is_empty() {
            parts.push(KeyPart::Name(name));
        }
        while !rest.is_empty() {
            let (index, after) = rest.split_once(']')?;
            parts.push(KeyPart::Index(index.parse().ok()?));
            rest = after.strip_prefix('[').unwrap_or(after);
        }
    }
    Some(parts)
}

/// Where the key's value starts in `text` (a scalar or array value), or its name (a table); the
/// deepest part found when the rest of the path is not in the file.
fn key_offset(text: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let parts = key_parts(key)?;
    let root = DeTable::parse(text).ok()?;
    let root = DeValue::Table(root.into_inner());
    let mut value = &root;
    let mut found = None;
    for part in parts {
        let next = match (part, value) {
            (KeyPart::Name(name), DeValue::Table(table)) => {
                table.get_key_value(name).map(|(k, v)| {
                    let at = match v.get_ref() {
                        DeValue::Table(_) => k.span().start,
                        _ => v.span().start,
                    };
                    (at, v)
                })
            }
            (KeyPart::Index(i), DeValue::Array(items)) => items.get(i).map(|v| (v.span().start, v)),
            _ => None,
        };
        let Some((at, v)) = next else { break };
        found = Some(at);
        value = v.get_ref();
    }
    found
}

/// The parsed `model.toml`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Mechanism globals by NEURON's name `<name>_<suffix>` (`usetable_hh`).
    #[serde(default)]
    pub globals: BTreeMap<String, NumberOrList>,
    #[serde(default)]
    pub ions: BTreeMap<String, IonSpec>,
    #[serde(default, rename = "section")]
    pub sections: Vec<SectionSpec>,
    #[serde(default, rename = "point")]
    pub points: Vec<PointSpec>,
    #[serde(default, rename = "artificial")]
    pub artificials: Vec<ArtificialSpec>,
    #[serde(default, rename = "netcon")]
    pub netcons: Vec<NetConSpec>,
    #[serde(default, rename = "pointer")]
    pub pointers: Vec<PointerSpec>,
    #[serde(default, rename = "record")]
    pub records: Vec<RecordSpec>,
    #[serde(default)]
    pub spikes: Vec<SpikeSpec>,
    /// Waveforms played into variables (NEURON's `Vector.play`, `super::play`).
    #[serde(default, rename = "play")]
    pub plays: Vec<super::play::PlaySpec>,
    /// FUNCTION_TABLE values by mechanism and function (`super::function_tables`).
    #[serde(default)]
    pub function_tables: BTreeMap<String, BTreeMap<String, super::function_tables::TableSpec>>,
}

fn default_dt() -> f64 {
    0.025
}
fn default_celsius() -> f64 {
    6.3
}
fn default_v_init() -> f64 {
    -65.0
}
fn default_nseg() -> u32 {
    1
}
fn default_ra() -> f64 {
    35.4
}
fn default_cm() -> NumberOrList {
    NumberOrList::Number(1.0)
}
fn default_delay() -> f64 {
    1.0
}
fn default_weight() -> Vec<f64> {
    vec![0.0]
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// ms; required for `sinew run`, 0 when omitted (a library user steps by hand).
    #[serde(default)]
    pub tstop: f64,
    #[serde(default = "default_dt")]
    pub dt: f64,
    #[serde(default = "default_celsius")]
    pub celsius: f64,
    #[serde(default = "default_v_init")]
    pub v_init: f64,
    #[serde(default)]
    pub secondorder: u32,
    /// Extra folders searched for .mod files (relative to the model file's folder).
    #[serde(default)]
    pub mechanisms: Vec<String>,
    /// ms between trace samples (default dt).
    #[serde(default)]
    pub record_interval: Option<f64>,
    /// How the mechanisms' conductance di/dv is computed.
    #[serde(default)]
    pub conductance: ConductanceSpec,
    /// NEURON's `Random123_globalindex` (the key every RANDOM stream shares), 0 by default.
    #[serde(default)]
    pub random123_globalindex: u32,
}

/// `[simulation] conductance`: `"difference"` (NEURON's finite difference at v + 0.001, the
/// default) or `"symbolic"` (the derivative of the current expressions; see
/// `crate::mech::lower::Conductance`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ConductanceSpec {
    #[default]
    Difference,
    Symbolic,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        SimulationSpec {
            tstop: 0.0,
            dt: default_dt(),
            celsius: default_celsius(),
            v_init: default_v_init(),
            secondorder: 0,
            mechanisms: Vec::new(),
            record_interval: None,
            conductance: ConductanceSpec::Difference,
            random123_globalindex: 0,
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IonSpec {
    pub valence: Option<f64>,
    /// Initial inside concentration (mM), NEURON's `<ion>i0_<ion>_ion`.
    pub ci0: Option<f64>,
    /// Initial outside concentration (mM), NEURON's `<ion>o0_<ion>_ion`.
    pub co0: Option<f64>,
    /// Reversal potential (mV) where it is a parameter.
    pub e: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectionSpec {
    pub name: String,
    /// µm (default 100; not with `pt3d`).
    #[serde(rename = "L")]
    pub length: Option<f64>,
    /// µm: one diameter for the section, or one per segment (`[d1, d2, …]`, x = 0 to 1; default
    /// 500; not with `pt3d`).
    pub diam: Option<NumberOrList>,
    /// 3-D points `[x, y, z, diam]` (µm), NEURON's `pt3dadd`: the section's length and the
    /// segments' areas, diameters and resistances come from them.
    pub pt3d: Option<Vec<Vec<f64>>>,
    #[serde(default = "default_nseg")]
    pub nseg: u32,
    #[serde(rename = "Ra", default = "default_ra")]
    pub ra: f64,
    /// µF/cm²: one for the section, or one per segment.
    #[serde(default = "default_cm")]
    pub cm: NumberOrList,
    /// `parent(x)`: this section's 0 end connects to x of the parent.
    pub parent: Option<String>,
    /// Density mechanisms with their parameter overrides (one value for every segment, or one per
    /// segment).
    #[serde(default)]
    pub insert: BTreeMap<String, BTreeMap<String, NumberOrList>>,
    /// The `insert` names in the file's order (NEURON numbers RANDOM streams in the order the
    /// mechanisms are inserted); filled by [`parse`], empty otherwise (then `insert`'s order).
    #[serde(skip)]
    pub insert_order: Vec<String>,
}

impl SectionSpec {
    /// NEURON's length of a new section (µm).
    pub const DEFAULT_LENGTH: f64 = 100.0;
    /// NEURON's diameter of a new section (µm).
    pub const DEFAULT_DIAM: f64 = 500.0;

    /// The section's segments: frusta between its 3-D points, or cylinders of L and diam. An
    /// error (the key below the section and what is wrong) for a segment without membrane (3-D
    /// points of diameter 0 only), and for what [`check`] refuses when it has not run (a diameter
    /// list that is not one per segment, a 3-D point that is not four numbers).
    pub fn segments(&self) -> Result<Segments, (String, String)> {
        if let Some(points) = &self.pt3d {
            let segments = morphology::frusta(&points_3d(points)?, self.nseg, self.ra);
            if let Some(j) = segments.area.iter().position(|&a| a <= 0.0) {
                let why = format!(
                    "segment {} of {} (x = {}) has no membrane: the diameters of the 3-D points \
                     it covers are all 0",
                    j + 1,
                    self.nseg,
                    (j as f64 + 0.5) / self.nseg as f64
                );
                return Err(("pt3d".to_string(), why));
            }
            return Ok(segments);
        }
        let diam = (self.diam.as_ref())
            .map_or(Ok(vec![Self::DEFAULT_DIAM; self.nseg as usize]), |d| {
                d.per_segment(self.nseg)
            })
            .map_err(|why| ("diam".to_string(), why))?;
        let length = self.length.unwrap_or(Self::DEFAULT_LENGTH);
        Ok(morphology::cylinders(length, &diam, self.ra))
    }
}

/// One number, or a list of numbers: a section's `diam` and `cm` and its mechanisms' parameters
/// take one per segment, from x = 0 to x = 1, as NEURON's `for seg in sec: seg.diam = …` sets
/// them (a list must have `nseg` numbers: [`check`] says so for diam and cm, the model's build
/// for parameters); an array parameter (`PARAMETER { dur[3] }`) takes its elements.
#[derive(Debug, Clone, PartialEq)]
pub enum NumberOrList {
    Number(f64),
    List(Vec<f64>),
}

impl NumberOrList {
    /// The value in each segment of a section of `nseg`: the number in all of them, or the list,
    /// which must have one per segment (the message says what it has otherwise).
    pub fn per_segment(&self, nseg: u32) -> Result<Vec<f64>, String> {
        match self {
            NumberOrList::Number(v) => Ok(vec![*v; nseg as usize]),
            NumberOrList::List(v) if v.len() == nseg as usize => Ok(v.clone()),
            NumberOrList::List(v) => Err(format!(
                "expected one value per segment ({nseg} for nseg = {nseg}), got {}",
                v.len()
            )),
        }
    }

    /// Each value given, with its key below `key` (`key[1]` for the second of a list).
    fn values<'a>(&'a self, key: &'a str) -> impl Iterator<Item = (f64, String)> + 'a {
        let list = match self {
            NumberOrList::Number(v) => std::slice::from_ref(v),
            NumberOrList::List(v) => v.as_slice(),
        };
        let listed = matches!(self, NumberOrList::List(_));
        (list.iter().enumerate()).map(move |(j, &v)| {
            let k = if listed {
                format!("{key}[{j}]")
            } else {
                key.to_string()
            };
            (v, k)
        })
    }
}

impl<'de> Deserialize<'de> for NumberOrList {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<NumberOrList, D::Error> {
        struct Values;
        impl<'de> serde::de::Visitor<'de> for Values {
            type Value = NumberOrList;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a number, or a list of numbers (one per segment, or an array's elements)",
                )
            }
            fn visit_f64<E>(self, v: f64) -> Result<NumberOrList, E> {
                Ok(NumberOrList::Number(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<NumberOrList, E> {
                Ok(NumberOrList::Number(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<NumberOrList, E> {
                Ok(NumberOrList::Number(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<NumberOrList, A::Error> {
                let mut values = Vec::new();
                while let Some(v) = seq.next_element::<f64>()? {
                    values.push(v);
                }
                Ok(NumberOrList::List(values))
            }
        }
        d.deserialize_any(Values)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    pub name: String,
    pub mechanism: String,
    /// `sec(x)`.
    pub at: String,
    #[serde(default)]
    pub params: BTreeMap<String, NumberOrList>,
    /// Stream ids of RANDOM variables, `{ ranvar = [id1, id2, id3] }`: NEURON's
    /// `obj.ranvar.set_ids(id1, id2, id3)` then `set_seq(0)` (NetStim's `noiseFromRandom123`).
    #[serde(default, deserialize_with = "random_ids")]
    pub random: BTreeMap<String, [u32; 3]>,
}

/// `random = { var = [id1, id2, id3] }`: exactly three ids per variable (a longer list was read
/// as its first three before), the error at the variable's key.
fn random_ids<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<String, [u32; 3]>, D::Error> {
    struct Ids([u32; 3]);
    impl<'de> Deserialize<'de> for Ids {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Ids, D::Error> {
            let ids = Vec::<u32>::deserialize(d)?;
            <[u32; 3]>::try_from(ids.as_slice()).map(Ids).map_err(|_| {
                serde::de::Error::custom(format!(
                    "expected three stream ids `[id1, id2, id3]`, got {}",
                    ids.len()
                ))
            })
        }
    }
    let map = BTreeMap::<String, Ids>::deserialize(d)?;
    Ok(map.into_iter().map(|(var, Ids(ids))| (var, ids)).collect())
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArtificialSpec {
    pub name: String,
    pub mechanism: String,
    #[serde(default)]
    pub params: BTreeMap<String, NumberOrList>,
    /// Stream ids of RANDOM variables, `{ ranvar = [id1, id2, id3] }`: NEURON's
    /// `obj.ranvar.set_ids(id1, id2, id3)` then `set_seq(0)` (NetStim's `noiseFromRandom123`).
    #[serde(default, deserialize_with = "random_ids")]
    pub random: BTreeMap<String, [u32; 3]>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConSpec {
    /// A point process or artificial cell name (calls net_event), or `sec(x)` (a voltage).
    pub source: String,
    /// mV, for voltage sources (default 10).
    pub threshold: Option<f64>,
    pub target: Option<String>,
    #[serde(default = "default_delay")]
    pub delay: f64,
    /// The NET_RECEIVE arguments: a list, or one number for the first (`weight = 0.01`).
    #[serde(default = "default_weight", deserialize_with = "one_or_many")]
    pub weight: Vec<f64>,
}

/// A list of numbers, or one number as a list of one.
fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany {
        One(f64),
        Many(Vec<f64>),
    }
    match OneOrMany::deserialize(d) {
        Ok(OneOrMany::One(x)) => Ok(vec![x]),
        Ok(OneOrMany::Many(xs)) => Ok(xs),
        Err(_) => Err(serde::de::Error::custom(
            "expected a number or a list of numbers (the NET_RECEIVE arguments)",
        )),
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointerSpec {
    /// A point process name, or `sec(x).mech` for a density mechanism.
    pub owner: String,
    pub pointer: String,
    /// Any variable reference.
    pub target: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    pub name: String,
    pub var: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpikeSpec {
    pub name: String,
    pub source: String,
    pub threshold: Option<f64>,
}

/// Reads and parses a model file, then checks what can be checked without mechanisms.
pub fn load(path: &Path) -> Result<ModelFile, ModelError> {
    parse(path, &read(path)?)
}

/// The text of a model file.
pub fn read(path: &Path) -> Result<String, ModelError> {
    std::fs::read_to_string(path)
        .map_err(|e| ModelError::new(path, "", format!("cannot read the model file: {e}")))
}

/// The `[section.insert]` names of each section in the file's order (a second, lenient reading of
/// the file: `ModelFile`'s maps are sorted by name).
#[derive(Deserialize)]
struct InsertOrder {
    #[serde(default)]
    section: Vec<SectionInsertOrder>,
}

#[derive(Deserialize)]
struct SectionInsertOrder {
    #[serde(default)]
    insert: KeysInOrder,
}

#[derive(Default)]
struct KeysInOrder(Vec<String>);

impl<'de> Deserialize<'de> for KeysInOrder {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Keys;
        impl<'de> serde::de::Visitor<'de> for Keys {
            type Value = KeysInOrder;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<KeysInOrder, A::Error> {
                // the deserializer visits the keys sorted: put them back in the file's order by
                // where they are written
                let mut keys = Vec::new();
                while let Some(k) = map.next_key::<toml::Spanned<String>>()? {
                    map.next_value::<serde::de::IgnoredAny>()?;
                    keys.push((k.span().start, k.into_inner()));
                }
                keys.sort();
                Ok(KeysInOrder(keys.into_iter().map(|(_, k)| k).collect()))
            }
        }
        d.deserialize_map(Keys)
    }
}

/// Parses model-file text (`path` names the file in errors) and checks it.
pub fn parse(path: &Path, text: &str) -> Result<ModelFile, ModelError> {
    let mut model: ModelFile = toml::from_str(text).map_err(|e| toml_error(path, text, &e))?;
    if let Ok(order) = toml::from_str::<InsertOrder>(text) {
        for (sec, o) in model.sections.iter_mut().zip(order.section) {
            sec.insert_order = o.insert.0;
        }
    }
    check(path, &model).map_err(|e| e.at_key_in(text))?;
    for w in warnings(path, &model) {
        eprintln!("warning: {}", w.at_key_in(text));
    }
    Ok(model)
}

/// What is legal but probably not meant (printed by [`parse`] as warnings).
pub fn warnings(path: &Path, m: &ModelFile) -> Vec<ModelError> {
    let mut out = Vec::new();
    for (name, ion) in &m.ions {
        // an ion used only for its concentrations (a second messenger) may have no charge
        if ion.valence == Some(0.0) && ion.e.is_none() {
            out.push(ModelError::new(
                path,
                format!("ions.{name}.valence"),
                format!(
                    "valence 0: where the reversal potential e{name} is computed from the \
                     concentrations (Nernst, RT/(zF)·ln(co/ci)), it has no value for z = 0 and \
                     NEURON uses 0 mV; give the ion's charge or a fixed `e = …` if a mechanism \
                     reads e{name}"
                ),
            ));
        }
        for (k, c) in [("ci0", ion.ci0), ("co0", ion.co0)] {
            if c == Some(0.0) && ion.e.is_none() {
                out.push(ModelError::new(
                    path,
                    format!("ions.{name}.{k}"),
                    "a concentration of 0 mM: where the reversal potential is computed from \
                     the concentrations (Nernst), it becomes ±1e6 mV (NEURON's rule)",
                ));
            }
        }
    }
    out
}

/// A TOML error in the file's words, with the key it is about where the file shows it.
fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> ModelError {
    let (key, message) = toml_key_and_message(text, e);
    let mut error = ModelError::new(path, key, message);
    error.line_col = e
        .span()
        .map(|span| crate::body::link::line_col(text, span.start));
    error
}

/// The dotted key a TOML error is about (empty when unknown) and its message in the file's words
/// (also used for link.toml).
pub(crate) fn toml_key_and_message(text: &str, e: &toml::de::Error) -> (String, String) {
    let raw = e.message().trim();
    let message = crate::names::toml_message(raw);
    let Some(span) = e.span() else {
        return (String::new(), message);
    };
    let literal = text.get(span.clone()).unwrap_or("").trim();
    if raw.starts_with("duplicate key") {
        return (
            String::new(),
            duplicate_key_message(text, span.start, literal),
        );
    }
    let mut key = key_at(text, span.clone()).unwrap_or_default();
    if raw.starts_with("missing field") && span.start == 0 {
        // the whole file's table starts there too (and a table's span is not the first one's)
        key.clear();
    }
    if raw.starts_with("unknown field") {
        // the message names the field: the key is the table it is in
        key = key
            .rsplit_once('.')
            .map_or(String::new(), |(table, _)| table.to_string());
    }
    let message = toml_value_message(&message, &key, literal, raw.ends_with("expected u32"));
    (key, message)
}

/// "expected a number, got the string \"5\"" for serde's "invalid type: string \"5\", expected
/// a number", and the limits of counts, integers and floating-point numbers in words.
/// `u32`: the value was for a 32-bit whole number (the message no longer says so).
fn toml_value_message(message: &str, key: &str, literal: &str, u32: bool) -> String {
    let last = key.rsplit('.').next().unwrap_or("");
    if message.contains("floating-point number overflowed") {
        return format!(
            "`{literal}` is too large for a floating-point number (the largest is about 1.8e308)"
        );
    }
    if message.contains("integer number overflowed") {
        return format!("`{literal}` is too large a whole number");
    }
    if let Some(rest) = message.strip_prefix("invalid value: integer `")
        && let Some((n, _)) = rest.split_once('`')
    {
        return match last {
            "nseg" => format!("expected 1 to 32767 segments, got {n}"),
            "secondorder" => {
                format!("expected 0 (backward Euler) or 2 (Crank–Nicolson), got {n}")
            }
            _ if u32 => {
                format!("expected a whole number from 0 to 4294967295, got {n}")
            }
            _ => format!("expected a whole number (0 or more), got {n}"),
        };
    }
    let Some(rest) = message.strip_prefix("invalid type: ") else {
        return message.to_string();
    };
    let Some((got, expected)) = rest.rsplit_once(", expected ") else {
        return message.to_string();
    };
    let got = if let Some(n) = got.strip_prefix("integer `").and_then(|g| {
        g.strip_suffix("` as i128")
            .or_else(|| g.strip_suffix("` as u128"))
    }) {
        format!(
            "the whole number {n}, which is too large for a TOML integer (64 bits); write \
             it as a floating-point number ({n}.0)"
        )
    } else if let Some(s) = got.strip_prefix("string ") {
        format!("the string {s}")
    } else if got == "map" {
        "a table".to_string()
    } else if got == "sequence" {
        "a list".to_string()
    } else if let Some(b) = got.strip_prefix("boolean ") {
        format!("the boolean {}", b.trim_matches('`'))
    } else if let Some(n) = got.strip_prefix("integer ") {
        format!("the whole number {}", n.trim_matches('`'))
    } else if let Some(n) = got.strip_prefix("floating point ") {
        format!("the number {}", n.trim_matches('`'))
    } else {
        got.to_string()
    };
    let expected = match expected {
        "a sequence" => "a list",
        "a map" => "a table",
        e => e,
    };
    format!("expected {expected}, got {got}")
}

/// "duplicate key `L` (first given at line 16)": the key at `offset`, and where the same table
/// already has it, when that can be found in the text.
fn duplicate_key_message(text: &str, offset: usize, key: &str) -> String {
    let line_start = text[..offset.min(text.len())]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let header = text[line_start..].trim_start().starts_with('[');
    let before = &text[..line_start];
    let mut first = None;
    for (i, line) in before.lines().enumerate() {
        let t = line.trim_start();
        if header {
            let name = t
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim();
            if t.starts_with('[') && name == key {
                first = Some(i + 1);
            }
        } else {
            if t.starts_with('[') {
                first = None;
            }
            if let Some(after) = t.strip_prefix(key)
                && after.trim_start().starts_with(['=', '.'])
            {
                first = Some(i + 1);
            }
        }
    }
    let what = if header { "table" } else { "key" };
    match first {
        Some(line) => format!("duplicate {what} `{key}`: it is already given at line {line}"),
        None => format!("duplicate {what} `{key}`: it is already given above"),
    }
}

/// The dotted key (`section[1].nseg`) of the value or key at `at` in model-file text: the
/// innermost one whose span holds it.
fn key_at(text: &str, at: std::ops::Range<usize>) -> Option<String> {
    use toml::de::{DeTable, DeValue};
    type Range = std::ops::Range<usize>;
    fn visit(value: &DeValue<'_>, path: &str, at: &Range, best: &mut Option<(usize, String)>) {
        let consider = |best: &mut Option<(usize, String)>, span: Range, key| {
            let holds = span.start <= at.start && at.end <= span.end && at.start < span.end;
            if holds && best.as_ref().is_none_or(|(len, _)| span.len() <= *len) {
                *best = Some((span.len(), key));
            }
        };
        match value {
            DeValue::Table(table) => {
                for (k, v) in table.iter() {
                    let key = if path.is_empty() {
                        k.get_ref().to_string()
                    } else {
                        format!("{path}.{}", k.get_ref())
                    };
                    consider(best, k.span(), key.clone());
                    consider(best, v.span(), key.clone());
                    visit(v.get_ref(), &key, at, best);
                }
            }
            DeValue::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    let key = format!("{path}[{i}]");
                    consider(best, v.span(), key.clone());
                    visit(v.get_ref(), &key, at, best);
                }
            }
            _ => {}
        }
    }
    let root = DeTable::parse(text).ok()?;
    let root = DeValue::Table(root.into_inner());
    let mut best = None;
    visit(&root, "", &at, &mut best);
    best.map(|(_, key)| key)
}

/// `pt3d`'s lists as points, or the key (`pt3d[i]`) and message for the first that is not four
/// numbers.
fn points_3d(points: &[Vec<f64>]) -> Result<Vec<Point3d>, (String, String)> {
    (points.iter().enumerate())
        .map(|(i, p)| {
            <Point3d>::try_from(p.as_slice()).map_err(|_| {
                let why = format!("expected [x, y, z, diam] (µm), got {} numbers", p.len());
                (format!("pt3d[{i}]"), why)
            })
        })
        .collect()
}

/// A section's `pt3d`: no `L` or `diam` beside it (they come from the points), at least two points
/// `[x, y, z, diam]` of numbers finite in single precision, diameters ≥ 0, and a finite length > 0.
fn check_points(
    path: &Path,
    key: &str,
    sec: &SectionSpec,
    points: &[Vec<f64>],
) -> Result<(), ModelError> {
    let err = |k: String, msg: String| Err(ModelError::new(path, format!("{key}.{k}"), msg));
    for (k, given) in [("L", sec.length.is_some()), ("diam", sec.diam.is_some())] {
        if given {
            return err(
                k.into(),
                format!(
                    "a section with `pt3d` takes its {} from the 3-D points; remove `{k}`",
                    if k == "L" { "length" } else { "diameters" }
                ),
            );
        }
    }
    if points.len() < 2 {
        return err(
            "pt3d".into(),
            format!(
                "expected at least two 3-D points [x, y, z, diam], got {}",
                points.len()
            ),
        );
    }
    let xyzd =
        points_3d(points).map_err(|(k, why)| ModelError::new(path, format!("{key}.{k}"), why))?;
    for (i, p) in xyzd.iter().enumerate() {
        let k = format!("pt3d[{i}]");
        if let Some(v) = p.iter().find(|v| !v.is_finite()) {
            return err(k, format!("expected finite numbers, got {v}"));
        }
        // NEURON keeps the points in single precision: check what they become
        if let Some(v) = p.iter().find(|&&v| !(v as f32).is_finite()) {
            return err(
                k,
                format!(
                    "{v} is beyond single precision (about ±3.4e38), in which NEURON keeps 3-D points"
                ),
            );
        }
        if p[3] < 0.0 {
            return err(k, format!("expected a diameter ≥ 0 µm, got {}", p[3]));
        }
    }
    let arc = morphology::arc_lengths(&morphology::single_precision(&xyzd));
    let length = arc.last().copied().unwrap_or(0.0);
    if !length.is_finite() {
        return err(
            "pt3d".into(),
            "the 3-D points are too far apart for single precision, in which NEURON keeps them \
             (their distance is infinite)"
                .into(),
        );
    }
    if length <= 0.0 {
        return err(
            "pt3d".into(),
            "the 3-D points are all at one place (in single precision, as NEURON keeps them): \
             the section would have no length"
                .into(),
        );
    }
    Ok(())
}

fn check(path: &Path, m: &ModelFile) -> Result<(), ModelError> {
    let err = |key: String, msg: String| Err(ModelError::new(path, key, msg));
    let finite = |v: f64, key: String| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(ModelError::new(
                path,
                key,
                format!("expected a finite number, got {v}"),
            ))
        }
    };
    let finite_lists = |values: &BTreeMap<String, NumberOrList>, key: &str| {
        for (name, v) in values {
            for (v, k) in v.values(&format!("{key}.{name}")) {
                finite(v, k)?;
            }
        }
        Ok(())
    };
    let s = &m.simulation;
    if !(s.dt > 0.0 && s.dt.is_finite()) {
        return err(
            "simulation.dt".into(),
            format!("expected a positive time step in ms, got {}", s.dt),
        );
    }
    if !(s.tstop >= 0.0 && s.tstop.is_finite()) {
        return err(
            "simulation.tstop".into(),
            format!("expected a stop time ≥ 0 ms, got {}", s.tstop),
        );
    }
    for (k, v) in [("celsius", s.celsius), ("v_init", s.v_init)] {
        finite(v, format!("simulation.{k}"))?;
    }
    if s.secondorder != 0 && s.secondorder != 2 {
        return err(
            "simulation.secondorder".into(),
            format!(
                "expected 0 (backward Euler) or 2 (Crank–Nicolson), got {}",
                s.secondorder
            ),
        );
    }
    if let Some(ri) = s.record_interval
        && !(ri > 0.0 && ri.is_finite())
    {
        return err(
            "simulation.record_interval".into(),
            format!("expected a positive interval in ms, got {ri}"),
        );
    }
    finite_lists(&m.globals, "globals")?;
    for (name, ion) in &m.ions {
        let key = |k: &str| format!("ions.{name}.{k}");
        for (k, v) in [
            ("valence", ion.valence),
            ("ci0", ion.ci0),
            ("co0", ion.co0),
            ("e", ion.e),
        ] {
            if let Some(v) = v {
                finite(v, key(k))?;
            }
        }
        for (k, c) in [("ci0", ion.ci0), ("co0", ion.co0)] {
            if let Some(c) = c
                && c < 0.0
            {
                return err(key(k), format!("expected a concentration ≥ 0 mM, got {c}"));
            }
        }
    }
    let mut names: BTreeMap<String, String> = BTreeMap::new();
    let mut claim = |name: &str, key: String| -> Result<(), ModelError> {
        let section = key.starts_with("section[");
        let valid = if section {
            is_section_name(name)
        } else {
            is_identifier(name)
        };
        if !valid {
            let element = if section {
                ", or such a name with an index as NEURON names the sections of an array: `dend[3]`"
            } else {
                ""
            };
            return Err(ModelError::new(
                path,
                key,
                format!(
                    "`{name}` is not a valid name (letters, digits and `_`, not starting with a \
                     digit{element})"
                ),
            ));
        }
        if let Some(first) = names.get(name) {
            return Err(ModelError::new(
                path,
                key,
                format!("the name `{name}` is already used by {first}"),
            ));
        }
        names.insert(name.to_string(), key);
        Ok(())
    };
    for (i, sec) in m.sections.iter().enumerate() {
        let key = format!("section[{i}]");
        claim(&sec.name, format!("{key}.name"))?;
        let positive = |v: f64, k: &str, what: &str| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(ModelError::new(
                    path,
                    format!("{key}.{k}"),
                    format!("expected a positive {what}, got {v}"),
                ))
            }
        };
        if let Some(points) = &sec.pt3d {
            check_points(path, &key, sec, points)?;
        }
        if let Some(length) = sec.length {
            positive(length, "L", "length in µm")?;
        }
        positive(sec.ra, "Ra", "axial resistivity in Ω·cm")?;
        if sec.nseg == 0 || sec.nseg > 32767 {
            return err(
                format!("{key}.nseg"),
                format!("expected 1 to 32767 segments, got {}", sec.nseg),
            );
        }
        if let Err(why) = sec.cm.per_segment(sec.nseg) {
            return err(format!("{key}.cm"), why);
        }
        if let Some(diam) = &sec.diam {
            if let Err(why) = diam.per_segment(sec.nseg) {
                return err(format!("{key}.diam"), why);
            }
            for (d, k) in diam.values("diam") {
                positive(d, &k, "diameter in µm")?;
            }
        }
        for (c, k) in sec.cm.values("cm") {
            if !(c >= 0.0 && c.is_finite()) {
                return err(
                    format!("{key}.{k}"),
                    format!("expected a finite capacitance ≥ 0 µF/cm², got {c}"),
                );
            }
        }
        for (mech, params) in &sec.insert {
            finite_lists(params, &format!("{key}.insert.{mech}"))?;
        }
    }
    for (i, p) in m.points.iter().enumerate() {
        claim(&p.name, format!("point[{i}].name"))?;
        finite_lists(&p.params, &format!("point[{i}].params"))?;
    }
    for (i, a) in m.artificials.iter().enumerate() {
        claim(&a.name, format!("artificial[{i}].name"))?;
        finite_lists(&a.params, &format!("artificial[{i}].params"))?;
    }
    let mut record_names: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, r) in m.records.iter().enumerate() {
        if let Some(why) = crate::out::column_name_problem(&r.name) {
            return err(format!("record[{i}].name"), format!("`{}`: {why}", r.name));
        }
        if r.name == "t" {
            return err(
                format!("record[{i}].name"),
                "`t` is the time column; choose another name".into(),
            );
        }
        if let Some(j) = record_names.insert(&r.name, i) {
            return err(
                format!("record[{i}].name"),
                format!("`{}` is already the name of record[{j}]", r.name),
            );
        }
    }
    let mut spike_names: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, s) in m.spikes.iter().enumerate() {
        if let Some(why) = crate::out::column_name_problem(&s.name) {
            return err(format!("spikes[{i}].name"), format!("`{}`: {why}", s.name));
        }
        if let Some(j) = spike_names.insert(&s.name, i) {
            return err(
                format!("spikes[{i}].name"),
                format!("`{}` is already the name of spikes[{j}]", s.name),
            );
        }
        if let Some(th) = s.threshold {
            finite(th, format!("spikes[{i}].threshold"))?;
        }
    }
    for (i, nc) in m.netcons.iter().enumerate() {
        if !(nc.delay >= 0.0 && nc.delay.is_finite()) {
            return err(
                format!("netcon[{i}].delay"),
                format!("expected a delay ≥ 0 ms, got {}", nc.delay),
            );
        }
        if let Some(th) = nc.threshold {
            finite(th, format!("netcon[{i}].threshold"))?;
        }
        for (j, &w) in nc.weight.iter().enumerate() {
            let key = match nc.weight.len() {
                1 => format!("netcon[{i}].weight"),
                _ => format!("netcon[{i}].weight[{j}]"),
            };
            finite(w, key)?;
        }
    }
    Ok(())
}

/// A section's name: an identifier, or an identifier with an index (`dend[3]`, the name NEURON
/// gives an element of a section array, as Import3d makes them from a morphology file).
fn is_section_name(s: &str) -> bool {
    match s.strip_suffix(']').and_then(|s| s.split_once('[')) {
        Some((name, index)) => {
            // digits as NEURON writes them: `dend[03]` would be a second name for `dend[3]`
            let digits = !index.is_empty() && index.chars().all(|c| c.is_ascii_digit());
            is_identifier(name) && digits && (index == "0" || !index.starts_with('0'))
        }
        None => is_identifier(s),
    }
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// An error about a run's stop time, at the place it was set: `--tstop 1e7: …` when `--tstop`
/// (`tstop_flag`) replaced the model file's, else `file:line:col: \`simulation.tstop\`: …`.
pub fn stop_time_error(file: &Path, tstop_flag: Option<f64>, message: &str) -> String {
    match tstop_flag {
        Some(t) => format!("--tstop {}: {message}", crate::out::format_f64(t)),
        None => {
            let text = std::fs::read_to_string(file).unwrap_or_default();
            let error = ModelError::new(file, "simulation.tstop", message.to_string());
            error.at_key_in(&text).to_string()
        }
    }
}

/// Why a stop time shorter than one step of `dt` cannot run (no step at all, or one that ends past
/// it), for model.toml's tstop and `--tstop`.
pub fn shorter_than_one_step(tstop: f64, dt: f64) -> Option<String> {
    (tstop < dt).then(|| {
        format!(
            "tstop {tstop} ms is shorter than one step of dt = {dt} ms: the run would {}; make \
             tstop longer or dt shorter",
            if tstop <= 0.5 * dt {
                "take no step at all"
            } else {
                "end at t = dt, past tstop"
            }
        )
    })
}

/// "`x` is not a … ; did you mean `y`? (… are: a, b, c)": the tail of an unknown-name message.
pub fn unknown(what: &str, name: &str, known: &[String]) -> String {
    let mut msg = format!("unknown {what} `{name}`");
    if let Some(k) = crate::names::closest(name, known.iter().map(String::as_str)) {
        msg.push_str(&format!("; did you mean `{k}`?"));
    }
    if known.is_empty() {
        msg.push_str(" (there are none)");
    } else {
        const SHOWN: usize = 40;
        let list: Vec<&str> = known.iter().take(SHOWN).map(String::as_str).collect();
        msg.push_str(&format!(" (known: {}", list.join(", ")));
        if known.len() > SHOWN {
            msg.push_str(&format!(", … {} more", known.len() - SHOWN));
        }
        msg.push(')');
    }
    msg
}

/// A parsed `sec(x)` location.
#[derive(Debug, Clone, PartialEq)]
pub struct Location {
    pub section: String,
    pub x: f64,
}

/// Splits `sec(x)` (the whole string) into section name and x; None when it is not of that form.
pub fn parse_location(s: &str) -> Option<Result<Location, String>> {
    let s = s.trim();
    let open = s.find('(')?;
    let inner = s[open + 1..].strip_suffix(')')?;
    let section = s[..open].trim().to_string();
    Some(match inner.trim().parse::<f64>() {
        Ok(x) if (0.0..=1.0).contains(&x) => Ok(Location { section, x }),
        Ok(x) => Err(format!("x = {x} is outside [0, 1] in `{s}`")),
        Err(_) => Err(format!(
            "expected a number in [0, 1] between the parentheses of `{s}`"
        )),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions_pick_the_closest_name() {
        let known = vec!["gnabar".to_string(), "gkbar".to_string(), "gl".to_string()];
        let msg = unknown("parameter", "gnbar", &known);
        assert!(msg.contains("did you mean `gnabar`"), "{msg}");
        assert!(msg.contains("gkbar, gl"), "{msg}");
        assert!(!unknown("parameter", "zzzzzzzz", &known).contains("did you mean"));
    }

    #[test]
    fn locations_parse() {
        assert_eq!(
            parse_location("soma(0.5)"),
            Some(Ok(Location {
                section: "soma".into(),
                x: 0.5
            }))
        );
        assert!(matches!(parse_location("soma(1.5)"), Some(Err(_))));
        assert_eq!(parse_location("stim"), None);
    }
}

#[cfg(test)]
mod insert_order_tests {
    #[test]
    fn insert_names_keep_the_file_order() {
        let text = "[[section]]\nname = \"a\"\n[section.insert.zz]\n[section.insert.aa]\n\
                    [[section]]\nname = \"b\"\ninsert = { pas = {}, hh = { gnabar = 0.1 } }\n";
        let m = super::parse(std::path::Path::new("m.toml"), text).map_err(|e| e.to_string());
        let order: Vec<Vec<String>> = m
            .map(|m| m.sections.into_iter().map(|s| s.insert_order).collect())
            .unwrap_or_default();
        assert_eq!(order, [vec!["zz", "aa"], vec!["pas", "hh"]]);
    }
}
