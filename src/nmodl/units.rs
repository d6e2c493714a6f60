//! The unit library (CODATA 2018 constants), a small unit algebra, and the UNITS block.
//!
//! Units are written in NMODL the way the Unix `units` program reads them: factors separated by spaces,
//! `-` or `*`; everything after a `/` is in the denominator; digits right after a name are a power
//! (`cm2`, `um3`); `^n` is a power too; plain numbers are scale factors (`(1e-3)`). A name is looked up
//! as written, then without a plural `s`, then as a prefix (`milli`, `m`, `u`, `µ`, …) followed by a
//! known name.
//!
//! As in NEURON's unit library, the mole is a pure number (Avogadro's), so `faraday` (`e-mole`) is a
//! charge and `k-mole` (the gas constant) an energy per kelvin; `degC` is a kelvin (no offset).
//!
//! nocmodl never converts units in expressions (a number is just its value); the only values it
//! computes are UNITS-block constants such as `FARADAY = (faraday) (coulomb)`: [`UnitEnv::constant`].

use std::collections::HashMap;
use std::fmt;

/// Number of base dimensions: length (m), mass (kg), time (s), charge (C), temperature (K).
pub const NDIMS: usize = 5;
const DIM_NAMES: [&str; NDIMS] = ["m", "kg", "s", "C", "K"];

/// Elementary charge, C (exact since 2019).
pub const ELEMENTARY_CHARGE: f64 = 1.602176634e-19;
/// Avogadro's number, 1/mol (exact).
pub const AVOGADRO: f64 = 6.02214076e23;
/// Boltzmann's constant, J/K (exact).
pub const BOLTZMANN: f64 = 1.380649e-23;
/// Faraday's constant e·N_A, C/mol (96485.33212…).
pub const FARADAY: f64 = ELEMENTARY_CHARGE * AVOGADRO;
/// The gas constant k·N_A, J/(mol·K) (8.314462618…).
pub const GAS_CONSTANT: f64 = BOLTZMANN * AVOGADRO;

/// A unit's value: a scale factor times a product of powers of the base dimensions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitValue {
    /// The size of the unit in SI base units (`mV` → 1e-3).
    pub factor: f64,
    /// Powers of m, kg, s, C, K.
    pub dims: [i8; NDIMS],
}

#[allow(clippy::should_implement_trait)]
impl UnitValue {
    /// A pure number.
    pub const fn number(factor: f64) -> UnitValue {
        UnitValue {
            factor,
            dims: [0; NDIMS],
        }
    }

    pub const fn new(factor: f64, dims: [i8; NDIMS]) -> UnitValue {
        UnitValue { factor, dims }
    }

    pub fn mul(self, other: UnitValue) -> UnitValue {
        let mut dims = self.dims;
        for (d, o) in dims.iter_mut().zip(other.dims) {
            *d = d.saturating_add(o);
        }
        UnitValue {
            factor: self.factor * other.factor,
            dims,
        }
    }

    pub fn div(self, other: UnitValue) -> UnitValue {
        self.mul(other.powi(-1))
    }

    pub fn powi(self, n: i32) -> UnitValue {
        let n8 = n.clamp(-100, 100) as i8;
        let mut dims = self.dims;
        for d in dims.iter_mut() {
            *d = d.saturating_mul(n8);
        }
        UnitValue {
            factor: self.factor.powi(n),
            dims,
        }
    }

    pub fn is_dimensionless(&self) -> bool {
        self.dims == [0; NDIMS]
    }

    /// Same dimensions (whatever the scale).
    pub fn conforms(&self, other: &UnitValue) -> bool {
        self.dims == other.dims
    }
}

impl fmt::Display for UnitValue {
    /// `1e-3 kg m^2 s^-3 C^-1` style: the factor (if not 1) and the base dimensions.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts: Vec<String> = Vec::new();
        if self.factor != 1.0 {
            parts.push(format!("{}", self.factor));
        }
        for (name, &p) in DIM_NAMES.iter().zip(&self.dims) {
            match p {
                0 => {}
                1 => parts.push((*name).to_string()),
                _ => parts.push(format!("{name}^{p}")),
            }
        }
        if parts.is_empty() {
            write!(f, "1")
        } else {
            write!(f, "{}", parts.join(" "))
        }
    }
}

/// Why a unit could not be understood.
#[derive(Clone, Debug, PartialEq)]
pub enum UnitError {
    /// A name that is neither in the library nor defined in the UNITS block.
    Unknown(String),
    /// Something that is not unit syntax.
    Syntax(String),
}

impl fmt::Display for UnitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UnitError::Unknown(name) => write!(f, "unknown unit `{name}`"),
            UnitError::Syntax(text) => write!(f, "cannot read the unit `{text}`"),
        }
    }
}

const M: [i8; NDIMS] = [1, 0, 0, 0, 0];
const KG: [i8; NDIMS] = [0, 1, 0, 0, 0];
const S: [i8; NDIMS] = [0, 0, 1, 0, 0];
const C: [i8; NDIMS] = [0, 0, 0, 1, 0];
const K: [i8; NDIMS] = [0, 0, 0, 0, 1];
const NONE: [i8; NDIMS] = [0; NDIMS];

const fn d(m: i8, kg: i8, s: i8, c: i8, k: i8) -> [i8; NDIMS] {
    [m, kg, s, c, k]
}

const JOULE: [i8; NDIMS] = d(2, 1, -2, 0, 0);
const AMP: [i8; NDIMS] = d(0, 0, -1, 1, 0);
const VOLT: [i8; NDIMS] = d(2, 1, -2, -1, 0);
const OHM: [i8; NDIMS] = d(2, 1, -1, -2, 0);
const SIEMENS: [i8; NDIMS] = d(-2, -1, 1, 2, 0);
const FARAD: [i8; NDIMS] = d(-2, -1, 2, 2, 0);
const VOLUME: [i8; NDIMS] = d(3, 0, 0, 0, 0);
const PRESSURE: [i8; NDIMS] = d(-1, 1, -2, 0, 0);

/// The built-in names: (name, factor in SI, dimensions). Written for sinew after the names and values of
/// NEURON's unit library; a few conveniences every .mod file defines itself (`A`, `S`, `M`, `molar`,
/// `mol`, `L`, `J`, `W`, `F`) are included so that declarations can be checked even without a UNITS block.
const LIBRARY: &[(&str, f64, [i8; NDIMS])] = &[
    ("m", 1.0, M),
    ("meter", 1.0, M),
    ("metre", 1.0, M),
    ("cm", 1e-2, M),
    ("mm", 1e-3, M),
    ("km", 1e3, M),
    ("nm", 1e-9, M),
    ("micron", 1e-6, M),
    ("angstrom", 1e-10, M),
    ("inch", 0.0254, M),
    ("in", 0.0254, M),
    ("foot", 0.3048, M),
    ("feet", 0.3048, M),
    ("ft", 0.3048, M),
    ("kg", 1.0, KG),
    ("gram", 1e-3, KG),
    ("gramme", 1e-3, KG),
    ("gm", 1e-3, KG),
    ("mg", 1e-6, KG),
    // In the library `g` is the acceleration of gravity, not the gram.
    ("g", 9.80665, d(1, 0, -2, 0, 0)),
    ("sec", 1.0, S),
    ("s", 1.0, S),
    ("second", 1.0, S),
    ("ms", 1e-3, S),
    ("us", 1e-6, S),
    ("ns", 1e-9, S),
    ("minute", 60.0, S),
    ("min", 60.0, S),
    ("hour", 3600.0, S),
    ("hr", 3600.0, S),
    ("day", 86400.0, S),
    ("da", 86400.0, S),
    ("week", 604800.0, S),
    ("coul", 1.0, C),
    ("coulomb", 1.0, C),
    ("C", 1.0, C),
    ("e", ELEMENTARY_CHARGE, C),
    ("faraday", FARADAY, C),
    ("K", 1.0, K),
    ("kelvin", 1.0, K),
    ("degC", 1.0, K),
    ("degF", 5.0 / 9.0, K),
    ("pi", std::f64::consts::PI, NONE),
    ("fuzz", 1.0, NONE),
    ("two", 2.0, NONE),
    ("mole", AVOGADRO, NONE),
    ("mol", AVOGADRO, NONE),
    ("avogadro", AVOGADRO, NONE),
    ("percent", 0.01, NONE),
    ("radian", 1.0, NONE),
    ("degree", std::f64::consts::PI / 180.0, NONE),
    ("steradian", 1.0, NONE),
    ("sr", 1.0, NONE),
    ("k", BOLTZMANN, d(2, 1, -2, 0, -1)),
    ("boltzmann", BOLTZMANN, d(2, 1, -2, 0, -1)),
    ("R", GAS_CONSTANT, d(2, 1, -2, 0, -1)),
    ("gasconstant", GAS_CONSTANT, d(2, 1, -2, 0, -1)),
    ("planck", 6.62607015e-34, d(2, 1, -1, 0, 0)),
    ("c", 299792458.0, d(1, 0, -1, 0, 0)),
    ("liter", 1e-3, VOLUME),
    ("litre", 1e-3, VOLUME),
    ("L", 1e-3, VOLUME),
    ("l", 1e-3, VOLUME),
    ("cc", 1e-6, VOLUME),
    ("ml", 1e-6, VOLUME),
    ("molar", AVOGADRO * 1e3, d(-3, 0, 0, 0, 0)),
    ("M", AVOGADRO * 1e3, d(-3, 0, 0, 0, 0)),
    ("newton", 1.0, d(1, 1, -2, 0, 0)),
    ("nt", 1.0, d(1, 1, -2, 0, 0)),
    ("N", 1.0, d(1, 1, -2, 0, 0)),
    ("dyne", 1e-5, d(1, 1, -2, 0, 0)),
    ("joule", 1.0, JOULE),
    ("J", 1.0, JOULE),
    ("erg", 1e-7, JOULE),
    ("cal", 4.1868, JOULE),
    ("calorie", 4.1868, JOULE),
    ("kcal", 4186.8, JOULE),
    ("electronvolt", ELEMENTARY_CHARGE, JOULE),
    ("eV", ELEMENTARY_CHARGE, JOULE),
    ("ev", ELEMENTARY_CHARGE, JOULE),
    ("watt", 1.0, d(2, 1, -3, 0, 0)),
    ("W", 1.0, d(2, 1, -3, 0, 0)),
    ("ampere", 1.0, AMP),
    ("amp", 1.0, AMP),
    ("A", 1.0, AMP),
    ("volt", 1.0, VOLT),
    ("V", 1.0, VOLT),
    ("ohm", 1.0, OHM),
    ("kilohm", 1e3, OHM),
    ("megohm", 1e6, OHM),
    ("mho", 1.0, SIEMENS),
    ("siemens", 1.0, SIEMENS),
    ("S", 1.0, SIEMENS),
    ("farad", 1.0, FARAD),
    ("F", 1.0, FARAD),
    ("henry", 1.0, d(2, 1, 0, -2, 0)),
    ("weber", 1.0, d(2, 1, -1, -1, 0)),
    ("tesla", 1.0, d(0, 1, -1, -1, 0)),
    ("gauss", 1e-4, d(0, 1, -1, -1, 0)),
    ("hertz", 1.0, d(0, 0, -1, 0, 0)),
    ("Hz", 1.0, d(0, 0, -1, 0, 0)),
    ("hz", 1.0, d(0, 0, -1, 0, 0)),
    ("pascal", 1.0, PRESSURE),
    ("Pa", 1.0, PRESSURE),
    ("bar", 1e5, PRESSURE),
    ("atmosphere", 101325.0, PRESSURE),
    ("atm", 101325.0, PRESSURE),
    ("torr", 101325.0 / 760.0, PRESSURE),
    ("mmHg", 133.322387415, PRESSURE),
    ("curie", 3.7e10, d(0, 0, -1, 0, 0)),
    ("dalton", 1.66053906660e-27, KG),
];

/// Names the library defines explicitly (not through a prefix): redefining one in a UNITS block is an
/// error in nocmodl ("Units redefinition"), even when the definition is identical. Only the names a .mod
/// file might plausibly redefine are listed; `mV`, `mA`, `mM`, `um`, `S`, `uS`, `molar`, … are not
/// library names and may be defined.
const EXPLICIT: &[&str] = &[
    "m",
    "kg",
    "sec",
    "coul",
    "K",
    "pi",
    "c",
    "g",
    "mole",
    "e",
    "radian",
    "degree",
    "second",
    "s",
    "minute",
    "min",
    "hour",
    "hr",
    "day",
    "da",
    "week",
    "ms",
    "us",
    "ns",
    "gram",
    "gm",
    "mg",
    "meter",
    "cm",
    "mm",
    "km",
    "nm",
    "micron",
    "angstrom",
    "inch",
    "in",
    "foot",
    "feet",
    "ft",
    "cc",
    "liter",
    "ml",
    "newton",
    "nt",
    "N",
    "joule",
    "cal",
    "calorie",
    "kcal",
    "coulomb",
    "C",
    "ampere",
    "amp",
    "watt",
    "volt",
    "V",
    "ohm",
    "mho",
    "farad",
    "henry",
    "weber",
    "tesla",
    "gauss",
    "hertz",
    "Hz",
    "hz",
    "boltzmann",
    "k",
    "gasconstant",
    "R",
    "siemens",
    "degC",
    "kelvin",
    "degF",
    "eV",
    "electronvolt",
    "ev",
    "erg",
    "dyne",
    "atm",
    "atmosphere",
    "bar",
    "torr",
    "pascal",
    "percent",
    "kilohm",
    "megohm",
    "metre",
    "litre",
    "gramme",
    "faraday",
    "planck",
    "fuzz",
    "two",
    "sr",
    "steradian",
    "curie",
    "dalton",
];

/// Long and short prefixes with their factors. Longest match wins.
const PREFIXES: &[(&str, f64)] = &[
    ("yotta", 1e24),
    ("zetta", 1e21),
    ("exa", 1e18),
    ("peta", 1e15),
    ("tera", 1e12),
    ("giga", 1e9),
    ("mega", 1e6),
    ("myria", 1e4),
    ("kilo", 1e3),
    ("hecto", 1e2),
    ("deka", 1e1),
    ("deci", 1e-1),
    ("centi", 1e-2),
    ("milli", 1e-3),
    ("micro", 1e-6),
    ("nano", 1e-9),
    ("pico", 1e-12),
    ("femto", 1e-15),
    ("atto", 1e-18),
    ("zepto", 1e-21),
    ("yocto", 1e-24),
    ("semi", 0.5),
    ("demi", 0.5),
    ("da", 1e1),
    ("Y", 1e24),
    ("Z", 1e21),
    ("E", 1e18),
    ("P", 1e15),
    ("T", 1e12),
    ("G", 1e9),
    ("M", 1e6),
    ("k", 1e3),
    ("h", 1e2),
    ("d", 1e-1),
    ("c", 1e-2),
    ("m", 1e-3),
    ("u", 1e-6),
    ("µ", 1e-6),
    ("μ", 1e-6),
    ("n", 1e-9),
    ("p", 1e-12),
    ("f", 1e-15),
    ("a", 1e-18),
    ("z", 1e-21),
    ("y", 1e-24),
];

/// Whether the unit library defines `name` explicitly (so a UNITS block may not redefine it).
pub fn is_library_name(name: &str) -> bool {
    EXPLICIT.contains(&name)
}

/// The unit environment of one file: the library plus the UNITS block's aliases, in order.
#[derive(Clone, Debug, Default)]
pub struct UnitEnv {
    user: HashMap<String, UnitValue>,
}

impl UnitEnv {
    pub fn new() -> UnitEnv {
        UnitEnv::default()
    }

    /// Whether the UNITS block already defined `name`.
    pub fn is_user_defined(&self, name: &str) -> bool {
        self.user.contains_key(name)
    }

    /// Defines `(name) = (definition)`; returns the definition's value.
    pub fn define(&mut self, name: &str, definition: &str) -> Result<UnitValue, UnitError> {
        let value = self.parse(definition)?;
        self.user.insert(name.trim().to_string(), value);
        Ok(value)
    }

    /// The value of `NAME = (value) (unit)`: how many `unit` make one `value` (`(faraday) (coulomb)` →
    /// 96485.33212…). Like nocmodl, the ratio of the factors is used even if the dimensions differ; the
    /// second element says whether they conform.
    pub fn constant(&self, value: &str, unit: &str) -> Result<(f64, bool), UnitError> {
        let v = self.parse(value)?;
        let u = self.parse(unit)?;
        Ok((v.factor / u.factor, v.conforms(&u)))
    }

    fn lookup_exact(&self, name: &str) -> Option<UnitValue> {
        if let Some(v) = self.user.get(name) {
            return Some(*v);
        }
        LIBRARY
            .iter()
            .find(|(n, _, _)| *n == name)
            .map(|&(_, f, dims)| UnitValue::new(f, dims))
    }

    fn lookup_unprefixed(&self, name: &str) -> Option<UnitValue> {
        if let Some(v) = self.lookup_exact(name) {
            return Some(v);
        }
        if name.len() > 2
            && let Some(stem) = name.strip_suffix('s')
            && let Some(v) = self.lookup_exact(stem)
        {
            return Some(v);
        }
        None
    }

    /// Looks up a name: as written, without a plural `s`, or as prefix + name; a prefix alone is a number.
    pub fn lookup(&self, name: &str) -> Option<UnitValue> {
        if let Some(v) = self.lookup_unprefixed(name) {
            return Some(v);
        }
        let mut best: Option<UnitValue> = None;
        let mut best_len = 0;
        for &(p, f) in PREFIXES {
            if let Some(rest) = name.strip_prefix(p) {
                if rest.is_empty() {
                    if p.len() > 1 && p.len() > best_len {
                        best = Some(UnitValue::number(f));
                        best_len = p.len();
                    }
                } else if p.len() > best_len
                    && let Some(v) = self.lookup_unprefixed(rest)
                {
                    best = Some(UnitValue::number(f).mul(v));
                    best_len = p.len();
                }
            }
        }
        best
    }

    /// Parses a unit expression (`mA/cm2`, `/mM-ms`, `k-mole`, `1e-3`, `um^2`).
    pub fn parse(&self, text: &str) -> Result<UnitValue, UnitError> {
        let chars: Vec<char> = text.chars().collect();
        let mut i = 0;
        let mut value = UnitValue::number(1.0);
        let mut denominator = false;
        let syntax = || UnitError::Syntax(text.trim().to_string());
        while i < chars.len() {
            let ch = chars[i];
            if ch.is_whitespace()
                || ch == '-'
                || ch == '*'
                || ch == '.' && !next_is_digit(&chars, i)
            {
                i += 1;
                continue;
            }
            if ch == '/' {
                denominator = true;
                i += 1;
                continue;
            }
            let factor = if ch.is_ascii_digit() || ch == '.' {
                let start = i;
                while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                    i += 1;
                }
                if i < chars.len()
                    && (chars[i] == 'e' || chars[i] == 'E')
                    && (next_is_digit(&chars, i)
                        || (i + 2 < chars.len()
                            && (chars[i + 1] == '-' || chars[i + 1] == '+')
                            && chars[i + 2].is_ascii_digit()))
                {
                    i += 2;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
                let s: String = chars[start..i].iter().collect();
                let mut n: f64 = s.parse().map_err(|_| syntax())?;
                // `1|60`: a fraction.
                if i < chars.len() && chars[i] == '|' {
                    i += 1;
                    let start = i;
                    while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                        i += 1;
                    }
                    let s: String = chars[start..i].iter().collect();
                    let den: f64 = s.parse().map_err(|_| syntax())?;
                    if den == 0.0 {
                        return Err(syntax());
                    }
                    n /= den;
                }
                UnitValue::number(n)
            } else if is_name_char(ch) {
                let start = i;
                while i < chars.len() && is_name_char(chars[i]) {
                    i += 1;
                }
                let name: String = chars[start..i].iter().collect();
                let mut v = self.lookup(&name).ok_or(UnitError::Unknown(name))?;
                let pstart = i;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
                if i > pstart {
                    let p: String = chars[pstart..i].iter().collect();
                    v = v.powi(p.parse::<i32>().map_err(|_| syntax())?);
                }
                v
            } else {
                return Err(syntax());
            };
            let mut factor = factor;
            // `^n` / `^-n` power.
            if i < chars.len() && chars[i] == '^' {
                i += 1;
                let start = i;
                if i < chars.len() && (chars[i] == '-' || chars[i] == '+') {
                    i += 1;
                }
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
                let p: String = chars[start..i].iter().collect();
                factor = factor.powi(p.parse::<i32>().map_err(|_| syntax())?);
            }
            value = if denominator {
                value.div(factor)
            } else {
                value.mul(factor)
            };
        }
        if !value.factor.is_finite() {
            return Err(syntax());
        }
        Ok(value)
    }
}

fn next_is_digit(chars: &[char], i: usize) -> bool {
    chars.get(i + 1).is_some_and(|c| c.is_ascii_digit())
}

fn is_name_char(c: char) -> bool {
    c.is_alphabetic() || c == '_' || c == '%' || c == '$' || c == '°'
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    }

    #[test]
    fn constants() {
        let env = UnitEnv::new();
        let (f, ok) = env.constant("faraday", "coulomb").unwrap();
        assert!(ok && close(f, 96485.33212331001));
        let (r, ok) = env.constant("k-mole", "joule/degC").unwrap();
        assert!(ok && close(r, 8.314462618153241));
        let (e, _) = env.constant("e", "coulomb").unwrap();
        assert!(close(e, 1.602176634e-19));
        let (pi, _) = env.constant("pi", "1").unwrap();
        assert!(close(pi, std::f64::consts::PI));
        let (kf, _) = env.constant("faraday", "kilocoulombs").unwrap();
        assert!(close(kf, 96.48533212331001));
    }

    #[test]
    fn algebra() {
        let mut env = UnitEnv::new();
        let mv = env.parse("mV").unwrap();
        assert!(close(mv.factor, 1e-3) && mv.dims == VOLT);
        let g = env.parse("S/cm2").unwrap();
        assert!(close(g.factor, 1e4) && g.dims == d(-4, -1, 1, 2, 0));
        let i = env.parse("mA/cm2").unwrap();
        assert!(g.mul(mv).conforms(&i) && close(g.mul(mv).factor, i.factor * 1e-3 * 1e3));
        assert!(
            env.parse("/ms")
                .unwrap()
                .conforms(&env.parse("1/ms").unwrap())
        );
        let r = env.parse("/mM-ms").unwrap();
        assert_eq!(r.dims, d(3, 0, -1, 0, 0));
        assert!(close(env.parse("um2").unwrap().factor, 1e-12));
        assert!(close(env.parse("µm").unwrap().factor, 1e-6));
        assert!(close(env.parse("1e-3").unwrap().factor, 1e-3));
        assert!(close(env.parse("micron").unwrap().factor, 1e-6));
        assert!(close(env.parse("coulombs").unwrap().factor, 1.0));
        assert!(env.parse("mho/cm2").unwrap().conforms(&g));
        assert_eq!(env.parse("blorf"), Err(UnitError::Unknown("blorf".into())));
        env.define("mM", "milli/liter").unwrap();
        assert!(close(env.parse("mM").unwrap().factor, 1.0));
        assert!(is_library_name("mm") && !is_library_name("mV"));
        assert_eq!(env.parse("cm^2").unwrap().dims, d(2, 0, 0, 0, 0));
        assert!(env.parse("((").is_err());
    }
}
