//! Ions: per-location storage (structure of arrays, one entry per node where some mechanism uses the
//! ion), NEURON's defaults, the ion-style rules and Nernst (docs/neuron-semantics.md §1.2, §2.4, §2.5).

use crate::mech::ir::IonField;
use std::collections::HashMap;

/// Faraday constant, CODATA 2018 (e·N_A), C/mol.
pub const FARADAY: f64 = 96485.33212331001;
/// Gas constant, CODATA 2018 (k_B·N_A), J/(mol·K).
pub const GAS_CONSTANT: f64 = 8.31446261815324;

/// Nernst potential (mV) for valence z at celsius (°C).
pub fn nernst(ci: f64, co: f64, z: f64, celsius: f64) -> f64 {
    if z == 0.0 {
        return 0.0;
    }
    if ci <= 0.0 {
        return 1e6;
    }
    if co <= 0.0 {
        return -1e6;
    }
    (1000.0 * GAS_CONSTANT * (celsius + 273.15) / FARADAY) / z * (co / ci).ln()
}

/// How the reversal potential of an ion is obtained at one location.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReversalStyle {
    /// A parameter (the default value, the model file's `e`, or written by a mechanism).
    Parameter,
    /// Nernst once at finitialize (concentrations are read, not written).
    NernstAtInit,
    /// Nernst before every current evaluation (a concentration is written).
    NernstEveryStep,
}

/// What the mechanisms at one location do with an ion.
#[derive(Clone, Copy, Debug, Default)]
pub struct IonUsage {
    pub conc_read: bool,
    pub conc_written: bool,
    pub e_read: bool,
    pub e_written: bool,
}

impl IonUsage {
    pub fn add(&mut self, reads: &[IonField], writes: &[IonField]) {
        let conc = |f: &IonField| matches!(f, IonField::Ci | IonField::Co);
        self.conc_read |= reads.iter().any(conc);
        self.conc_written |= writes.iter().any(conc);
        self.e_read |= reads.contains(&IonField::E);
        self.e_written |= writes.contains(&IonField::E);
    }

    /// NEURON's rule: a written concentration with e only read ⇒ Nernst every step; concentrations
    /// only read and e read ⇒ Nernst at initialisation; otherwise e is a parameter.
    pub fn style(&self) -> ReversalStyle {
        if self.e_written {
            ReversalStyle::Parameter
        } else if self.conc_written {
            ReversalStyle::NernstEveryStep
        } else if self.conc_read && self.e_read {
            ReversalStyle::NernstAtInit
        } else {
            ReversalStyle::Parameter
        }
    }
}

/// One ion species over all locations where it exists.
#[derive(Debug, Clone)]
pub struct Ion {
    pub name: String,
    pub valence: f64,
    /// Initial concentrations (mM) and default reversal potential (mV).
    pub ci0: f64,
    pub co0: f64,
    pub e0: f64,
    /// Node of each entry.
    pub node: Vec<u32>,
    /// Field arrays, in `IonField` order: e, ci, co, i, didv.
    pub fields: [Vec<f64>; 5],
    pub style: Vec<ReversalStyle>,
    /// Whether a concentration is written at the entry (then reset to ci0/co0 at finitialize).
    pub conc_written: Vec<bool>,
    pub entry_of_node: HashMap<u32, u32>,
    /// The entries whose style is `NernstEveryStep` (found by `initialize`), so that the step does
    /// not scan every entry's style.
    every_step: Vec<u32>,
}

/// NEURON's defaults: (valence, ci0, co0, e0). `None` for an ion NEURON does not know.
pub fn defaults(name: &str) -> Option<(f64, f64, f64, f64)> {
    match name {
        "na" => Some((1.0, 10.0, 140.0, 50.0)),
        "k" => Some((1.0, 54.4, 2.5, -77.0)),
        // NEURON's default eca is 12.5·ln(cao/cai), independent of celsius.
        "ca" => Some((2.0, 5e-5, 2.0, 12.5 * (2.0f64 / 5e-5).ln())),
        _ => None,
    }
}

impl Ion {
    pub fn new(name: &str, valence: f64, ci0: f64, co0: f64, e0: f64) -> Ion {
        Ion {
            name: name.to_string(),
            valence,
            ci0,
            co0,
            e0,
            node: Vec::new(),
            fields: Default::default(),
            style: Vec::new(),
            conc_written: Vec::new(),
            entry_of_node: HashMap::new(),
            every_step: Vec::new(),
        }
    }

    /// The entry at `node`, created with the defaults when missing.
    pub fn entry(&mut self, node: u32) -> u32 {
        if let Some(&e) = self.entry_of_node.get(&node) {
            return e;
        }
        let e = self.node.len() as u32;
        self.node.push(node);
        let [ee, ci, co, i, didv] = &mut self.fields;
        ee.push(self.e0);
        ci.push(self.ci0);
        co.push(self.co0);
        i.push(0.0);
        didv.push(0.0);
        self.style.push(ReversalStyle::Parameter);
        self.conc_written.push(false);
        self.entry_of_node.insert(node, e);
        e
    }

    pub fn field(&self, f: IonField) -> &[f64] {
        &self.fields[f as usize]
    }

    /// The user-visible name of a field: `ena`, `nai`, `nao`, `ina`.
    pub fn field_name(&self, f: IonField) -> String {
        match f {
            IonField::E => format!("e{}", self.name),
            IonField::Ci => format!("{}i", self.name),
            IonField::Co => format!("{}o", self.name),
            IonField::I => format!("i{}", self.name),
            IonField::Didv => format!("di{}_dv", self.name),
        }
    }

    /// finitialize: written concentrations back to their initial values, then Nernst where the style
    /// computes e.
    pub fn initialize(&mut self, celsius: f64) {
        self.every_step.clear();
        for k in 0..self.node.len() {
            if self.style[k] == ReversalStyle::NernstEveryStep {
                self.every_step.push(k as u32);
            }
        }
        for k in 0..self.node.len() {
            if self.conc_written[k] {
                self.fields[IonField::Ci as usize][k] = self.ci0;
                self.fields[IonField::Co as usize][k] = self.co0;
            }
            if self.style[k] != ReversalStyle::Parameter {
                self.update_reversal(k, celsius);
            }
        }
    }

    /// Before the current kernels: zero the summed currents and recompute e where concentrations
    /// change.
    pub fn before_currents(&mut self, celsius: f64) {
        const _: () = assert!(IonField::I as usize == 3 && IonField::Didv as usize == 4);
        let [_, _, _, i, didv] = &mut self.fields;
        zero_pair(i, didv);
        for j in 0..self.every_step.len() {
            let k = self.every_step[j] as usize;
            self.update_reversal(k, celsius);
        }
    }

    fn update_reversal(&mut self, k: usize, celsius: f64) {
        let ci = self.fields[IonField::Ci as usize][k];
        let co = self.fields[IonField::Co as usize][k];
        self.fields[IonField::E as usize][k] = nernst(ci, co, self.valence, celsius);
    }
}

/// Sets every element of both arrays to +0.0. Short arrays of the same length (small models)
/// get one loop over both: a call to memset would cost more than the stores, and a loop over one
/// array alone is turned back into such a call by the compiler. Long ones get `fill` (memset).
#[inline]
pub(crate) fn zero_pair(a: &mut [f64], b: &mut [f64]) {
    if a.len() == b.len() && a.len() <= 32 {
        for (x, y) in a.iter_mut().zip(b.iter_mut()) {
            *x = 0.0;
            *y = 0.0;
        }
    } else {
        a.fill(0.0);
        b.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nernst_of_potassium_at_6_3_celsius() {
        // NEURON 9.0.2: h.celsius = 6.3; h.nernst(54.4, 2.5, 1) and h.nernst(5e-5, 2, 2).
        assert_eq!(nernst(54.4, 2.5, 1.0, 6.3), -74.1716725122837);
        assert_eq!(nernst(5e-5, 2.0, 2.0, 6.3), 127.58951061761749);
    }

    #[test]
    fn style_rules() {
        let mut reader = IonUsage::default();
        reader.add(&[IonField::E], &[IonField::I]);
        assert_eq!(reader.style(), ReversalStyle::Parameter);
        let mut conc_reader = IonUsage::default();
        conc_reader.add(&[IonField::Ci, IonField::Co, IonField::E], &[]);
        assert_eq!(conc_reader.style(), ReversalStyle::NernstAtInit);
        conc_reader.add(&[], &[IonField::Ci]);
        assert_eq!(conc_reader.style(), ReversalStyle::NernstEveryStep);
    }
}
