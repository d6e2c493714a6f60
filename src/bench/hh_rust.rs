//! Hodgkin–Huxley written by hand in Rust: the yardstick for the JIT's `hh` kernels.
//!
//! It does the same arithmetic as mechanisms/hh.mod compiled the NEURON way: rates by the formulas or
//! by the 201-point table with linear interpolation (`usetable_hh`), the gates by cnexp (one
//! exponential each), the current at v + 0.001 and at v for the finite-difference conductance, ion
//! currents and conductances accumulated into the ion arrays and the node's rhs/d. It reads the same
//! `Instances` arrays (`crate::jit::harness`) (node and ion indirection included), so the comparison is one of code quality
//! alone. The columns are kept in plain `Vec`s of its own, which is how one would write it by hand.

use crate::jit::harness::Instances;
use crate::mech::ir::{ION_FIELDS, IonField};

/// Steady states and time constants at one potential.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rates {
    pub minf: f64,
    pub mtau: f64,
    pub hinf: f64,
    pub htau: f64,
    pub ninf: f64,
    pub ntau: f64,
}

/// x / (exp(x/y) - 1), with its limit y(1 - x/y/2) near x = 0.
fn vtrap(x: f64, y: f64) -> f64 {
    if (x / y).abs() < 1e-6 {
        y * (1.0 - x / y / 2.0)
    } else {
        x / ((x / y).exp() - 1.0)
    }
}

/// The rate formulas of hh.mod.
pub fn rates(v: f64, celsius: f64) -> Rates {
    let q10 = 3f64.powf((celsius - 6.3) / 10.0);
    let alpha = 0.1 * vtrap(-(v + 40.0), 10.0);
    let beta = 4.0 * (-(v + 65.0) / 18.0).exp();
    let sum = alpha + beta;
    let (mtau, minf) = (1.0 / (q10 * sum), alpha / sum);
    let alpha = 0.07 * (-(v + 65.0) / 20.0).exp();
    let beta = 1.0 / ((-(v + 35.0) / 10.0).exp() + 1.0);
    let sum = alpha + beta;
    let (htau, hinf) = (1.0 / (q10 * sum), alpha / sum);
    let alpha = 0.01 * vtrap(-(v + 55.0), 10.0);
    let beta = 0.125 * (-(v + 65.0) / 80.0).exp();
    let sum = alpha + beta;
    let (ntau, ninf) = (1.0 / (q10 * sum), alpha / sum);
    Rates {
        minf,
        mtau,
        hinf,
        htau,
        ninf,
        ntau,
    }
}

/// The rates tabulated on -100 … 100 mV in 200 intervals, as NMODL's TABLE does.
pub struct RateTable {
    lo: f64,
    mfac: f64,
    n: usize,
    entries: Vec<Rates>,
}

impl RateTable {
    pub fn new(celsius: f64) -> RateTable {
        let (lo, hi, n) = (-100.0, 100.0, 200usize);
        let dx = (hi - lo) / n as f64;
        let mut x = lo;
        let mut entries = Vec::with_capacity(n + 1);
        for _ in 0..=n {
            entries.push(rates(x, celsius));
            x += dx;
        }
        RateTable {
            lo,
            mfac: 1.0 / dx,
            n,
            entries,
        }
    }

    pub fn lookup(&self, v: f64) -> Rates {
        let xi = self.mfac * (v - self.lo);
        if xi.is_nan() {
            return Rates {
                minf: xi,
                mtau: xi,
                hinf: xi,
                htau: xi,
                ninf: xi,
                ntau: xi,
            };
        }
        if xi <= 0.0 {
            return self.entries[0];
        }
        if xi >= self.n as f64 {
            return self.entries[self.n];
        }
        let i = xi.floor();
        let theta = xi - i;
        let (a, b) = (&self.entries[i as usize], &self.entries[i as usize + 1]);
        let mix = |p: f64, q: f64| p + theta * (q - p);
        Rates {
            minf: mix(a.minf, b.minf),
            mtau: mix(a.mtau, b.mtau),
            hinf: mix(a.hinf, b.hinf),
            htau: mix(a.htau, b.htau),
            ninf: mix(a.ninf, b.ninf),
            ntau: mix(a.ntau, b.ntau),
        }
    }
}

/// `count` hh instances in structure-of-arrays form.
pub struct Hh {
    pub gnabar: Vec<f64>,
    pub gkbar: Vec<f64>,
    pub gl: Vec<f64>,
    pub el: Vec<f64>,
    pub gna: Vec<f64>,
    pub gk: Vec<f64>,
    pub ina: Vec<f64>,
    pub ik: Vec<f64>,
    pub il: Vec<f64>,
    pub m: Vec<f64>,
    pub h: Vec<f64>,
    pub n: Vec<f64>,
    /// `Some` when `usetable_hh` is on.
    pub table: Option<RateTable>,
    /// Ion slots of na and k in the `Instances` (the order of hh.mod's USEIONs).
    pub na_slot: usize,
    pub k_slot: usize,
}

impl Hh {
    pub fn new(count: usize, use_table: bool, celsius: f64, na_slot: usize, k_slot: usize) -> Hh {
        let col = |x: f64| vec![x; count];
        Hh {
            gnabar: col(0.12),
            gkbar: col(0.036),
            gl: col(0.0003),
            el: col(-54.3),
            gna: col(0.0),
            gk: col(0.0),
            ina: col(0.0),
            ik: col(0.0),
            il: col(0.0),
            m: col(0.0),
            h: col(0.0),
            n: col(0.0),
            table: use_table.then(|| RateTable::new(celsius)),
            na_slot,
            k_slot,
        }
    }

    fn rates(&self, v: f64, celsius: f64) -> Rates {
        match &self.table {
            Some(t) => t.lookup(v),
            None => rates(v, celsius),
        }
    }

    /// INITIAL: every gate at its steady state.
    pub fn init(&mut self, nodes: &Instances) {
        for i in 0..self.m.len() {
            let v = nodes.node_v[nodes.node_index[i] as usize];
            let r = self.rates(v, nodes.celsius);
            self.m[i] = r.minf;
            self.h[i] = r.hinf;
            self.n[i] = r.ninf;
        }
    }

    /// BREAKPOINT's currents with the conductance by finite difference, accumulated into the node and
    /// the ions.
    pub fn current(&mut self, nodes: &mut Instances) {
        let field = |slot: usize, f: IonField| slot * ION_FIELDS + f as usize;
        let (na_e, na_i, na_g) = (
            field(self.na_slot, IonField::E),
            field(self.na_slot, IonField::I),
            field(self.na_slot, IonField::Didv),
        );
        let (k_e, k_i, k_g) = (
            field(self.k_slot, IonField::E),
            field(self.k_slot, IonField::I),
            field(self.k_slot, IonField::Didv),
        );
        for i in 0..self.m.len() {
            let node = nodes.node_index[i] as usize;
            let na = nodes.ion_index[self.na_slot][i] as usize;
            let k = nodes.ion_index[self.k_slot][i] as usize;
            let (ena, ek) = (nodes.ion_fields[na_e][na], nodes.ion_fields[k_e][k]);
            let v = nodes.node_v[node];
            let gna = self.gnabar[i] * self.m[i] * self.m[i] * self.m[i] * self.h[i];
            let gk = self.gkbar[i] * self.n[i] * self.n[i] * self.n[i] * self.n[i];
            let at = |v: f64| {
                let ina = gna * (v - ena);
                let ik = gk * (v - ek);
                let il = self.gl[i] * (v - self.el[i]);
                (ina, ik, il)
            };
            let (ina1, ik1, il1) = at(v + 0.001);
            let (ina, ik, il) = at(v);
            let g = ((ina1 + ik1 + il1) - (ina + ik + il)) / 0.001;
            self.gna[i] = gna;
            self.gk[i] = gk;
            self.ina[i] = ina;
            self.ik[i] = ik;
            self.il[i] = il;
            nodes.ion_fields[na_g][na] += (ina1 - ina) / 0.001;
            nodes.ion_fields[k_g][k] += (ik1 - ik) / 0.001;
            nodes.ion_fields[na_i][na] += ina;
            nodes.ion_fields[k_i][k] += ik;
            nodes.node_rhs[node] -= ina + ik + il;
            nodes.node_d[node] += g;
        }
    }

    /// The SOLVE: rates at the new v, then each gate by cnexp.
    pub fn state(&mut self, nodes: &Instances) {
        let dt = nodes.dt;
        for i in 0..self.m.len() {
            let v = nodes.node_v[nodes.node_index[i] as usize];
            let r = self.rates(v, nodes.celsius);
            self.m[i] += (1.0 - (-dt / r.mtau).exp()) * (r.minf - self.m[i]);
            self.h[i] += (1.0 - (-dt / r.htau).exp()) * (r.hinf - self.h[i]);
            self.n[i] += (1.0 - (-dt / r.ntau).exp()) * (r.ninf - self.n[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_at_rest_are_the_textbook_values() {
        let r = rates(-65.0, 6.3);
        assert!((r.minf - 0.0529).abs() < 1e-3, "{r:?}");
        assert!((r.hinf - 0.5961).abs() < 1e-3, "{r:?}");
        assert!((r.ninf - 0.3177).abs() < 1e-3, "{r:?}");
    }

    #[test]
    fn the_table_interpolates_between_grid_points() {
        let t = RateTable::new(6.3);
        let on_grid = t.lookup(-65.0);
        assert!((on_grid.minf - rates(-65.0, 6.3).minf).abs() < 1e-12);
        let between = t.lookup(-64.5);
        let mid = 0.5 * (rates(-65.0, 6.3).minf + rates(-64.0, 6.3).minf);
        assert!((between.minf - mid).abs() < 1e-12);
        assert_eq!(t.lookup(-500.0), t.lookup(-100.0));
    }
}
