//! LONGITUDINAL_DIFFUSION: a STATE diffusing between the segments of the cell, applied after the
//! State kernels and before AFTER SOLVE, as NEURON's `long_difus_solve` does (docs/neuron-semantics.md
//! §2.2 step 6).
//!
//! What NEURON does (its fixed-step "stagger" method), which this module reproduces:
//!
//! - The instances of the mechanism form a tree over the cell's tree. An instance's neighbour
//!   towards the root is the instance at its node's parent; when that node has none (a zero-area
//!   section end, or the root node), the parent's parent; when that has none either, the first
//!   segment of the parent section. Instances without such a neighbour are roots.
//! - For an instance in a section with segment length `dxc` whose neighbour lies in a section with
//!   segment length `dxp`: `af = 2 / dxp / (dxc + dxp)` and `bf = 2 / dxc / (dxc + dxp)`, i.e. the
//!   distance between the centres is `(dxc + dxp) / 2` and the flux is divided by the length of the
//!   receiving segment. (NEURON multiplies `af` by the section's `rallbranch` for a first segment,
//!   which sinew does not have, so it is 1.)
//! - Per step, for every element of every diffusing STATE: the coefficient `dc` (the
//!   LONGITUDINAL_DIFFUSION expression, D × cross-section area, µm⁴/ms) and the volume `vol` (the
//!   COMPARTMENT expression, per unit length; 1 without one) of each instance come from the
//!   `LongitudinalDiffusion` kernel. Between an instance and its neighbour the coefficient is the
//!   mean of the two. One backward-Euler step of
//!   `dc_i/dt = Σ_neighbours dc · (c_n − c_i) · f / vol_i` (with `f = bf` seen from the child and
//!   `af` from the parent) is solved exactly as a tree system: diagonal `1/dt + Σ couplings`,
//!   right-hand side `c/dt`, leaf-to-root elimination and root-to-leaf substitution.
//!
//! Only density mechanisms diffuse (a point process has no segment neighbours). A model without
//! LONGITUDINAL_DIFFUSION pays one branch per step.

use super::cable::{Cable, NO_PARENT};
use super::step::Call;
use super::{MechSet, SimError, Simulation};
use crate::mech::ir::{IonField, KernelKind, MechanismKind};

/// One diffusing STATE (all its elements) of one mechanism.
#[derive(Debug, Clone)]
struct Species {
    /// First column of the STATE, of `_ldiff_<x>` and of `_ldvol_<x>`; `len` elements each.
    state: usize,
    coef: usize,
    vol: usize,
    len: usize,
    /// The ion slot and field when the STATE is an ion concentration (`cai`), which must then be
    /// written to the ion too (NEURON diffuses the ion's own variable).
    ion: Option<(usize, IonField)>,
}

/// The instance tree and the coupling factors of one mechanism, and its species.
#[derive(Debug, Clone)]
struct Tree {
    mech: u32,
    /// Instances in node order (parents before children).
    order: Vec<u32>,
    /// Position in `order` of each position's neighbour towards the root, or `None`.
    parent: Vec<Option<usize>>,
    /// Coupling factors (1/µm²) as seen by the parent (`af`) and by the child (`bf`).
    af: Vec<f64>,
    bf: Vec<f64>,
    species: Vec<Species>,
    // Scratch for the solve, one entry per position.
    a: Vec<f64>,
    b: Vec<f64>,
    d: Vec<f64>,
    rhs: Vec<f64>,
    dc: Vec<f64>,
    volume: Vec<f64>,
}

/// Everything the diffusion step needs, worked out when the model is built.
#[derive(Debug, Clone, Default)]
pub(crate) struct Diffusion {
    trees: Vec<Tree>,
}

impl Diffusion {
    pub(crate) fn new(cable: &Cable, mechs: &[MechSet]) -> Diffusion {
        let mut trees = Vec::new();
        for (m, set) in mechs.iter().enumerate() {
            let ir = set.exe.ir();
            if set.kind() != MechanismKind::Density
                || set.count == 0
                || !set.exe.has(KernelKind::LongitudinalDiffusion)
            {
                continue;
            }
            let mut species = Vec::new();
            for (c, col) in ir.columns.iter().enumerate() {
                let Some(name) = col.name.strip_prefix("_ldiff_") else {
                    continue;
                };
                let (Some(state), Some(vol)) =
                    (ir.column(name), ir.column(&format!("_ldvol_{name}")))
                else {
                    continue;
                };
                let mut ion = None;
                for (slot, u) in ir.ions.iter().enumerate() {
                    if name == format!("{}i", u.ion) {
                        ion = Some((slot, IonField::Ci));
                    } else if name == format!("{}o", u.ion) {
                        ion = Some((slot, IonField::Co));
                    }
                }
                species.push(Species {
                    state: state as usize,
                    coef: c,
                    vol: vol as usize,
                    len: col.array_len.max(1) as usize,
                    ion,
                });
            }
            if species.is_empty() {
                continue;
            }
            trees.push(Tree::new(m as u32, cable, set, species));
        }
        Diffusion { trees }
    }

    /// Whether any mechanism diffuses (checked once per step).
    pub(crate) fn used(&self) -> bool {
        !self.trees.is_empty()
    }
}

impl Tree {
    fn new(mech: u32, cable: &Cable, set: &MechSet, species: Vec<Species>) -> Tree {
        let mut order: Vec<u32> = (0..set.count as u32).collect();
        order.sort_by_key(|&i| set.node_index[i as usize]);
        // Position of the instance at each node.
        let mut at_node = vec![usize::MAX; cable.len()];
        for (pos, &i) in order.iter().enumerate() {
            at_node[set.node_index[i as usize] as usize] = pos;
        }
        let instance_at = |node: u32| -> Option<usize> {
            (node != NO_PARENT)
                .then(|| at_node[node as usize])
                .filter(|&p| p != usize::MAX)
        };
        let segment_length = |section: u32| {
            let s = &cable.sections[section as usize];
            s.length / s.nseg as f64
        };
        let n = order.len();
        let mut parent = vec![None; n];
        let (mut af, mut bf) = (vec![0.0; n], vec![0.0; n]);
        for pos in 0..n {
            let node = set.node_index[order[pos] as usize];
            let section = cable.section_of[node as usize];
            let first_of_parent_section = || {
                cable.sections[section as usize]
                    .parent
                    .and_then(|(ps, _)| instance_at(cable.sections[ps].first_segment_node))
            };
            let up = cable.parent[node as usize];
            let found = match instance_at(up) {
                Some(p) => Some(p),
                None if up != NO_PARENT && cable.parent[up as usize] != NO_PARENT => {
                    instance_at(cable.parent[up as usize]).or_else(first_of_parent_section)
                }
                None => first_of_parent_section(),
            };
            // A neighbour must come earlier for the elimination order (it always does in a tree).
            let Some(p) = found.filter(|&p| p < pos) else {
                continue;
            };
            parent[pos] = Some(p);
            let pnode = set.node_index[order[p] as usize];
            let dxc = segment_length(section);
            let dxp = segment_length(cable.section_of[pnode as usize]);
            af[pos] = 2.0 / dxp / (dxc + dxp);
            bf[pos] = 2.0 / dxc / (dxc + dxp);
        }
        Tree {
            mech,
            order,
            parent,
            af,
            bf,
            species,
            a: vec![0.0; n],
            b: vec![0.0; n],
            d: vec![0.0; n],
            rhs: vec![0.0; n],
            dc: vec![0.0; n],
            volume: vec![0.0; n],
        }
    }

    /// One backward-Euler diffusion step of every element of every species.
    fn solve(&mut self, set: &mut MechSet, ions: &mut [super::ions::Ion], dt: f64) {
        let n = self.order.len();
        for s in 0..self.species.len() {
            let sp = self.species[s].clone();
            for k in 0..sp.len {
                for pos in 0..n {
                    let i = self.order[pos] as usize;
                    self.dc[pos] = set.columns[sp.coef + k][i];
                    self.volume[pos] = set.columns[sp.vol + k][i];
                }
                for pos in 0..n {
                    self.d[pos] = 0.0;
                    if let Some(p) = self.parent[pos] {
                        let dc = (self.dc[pos] + self.dc[p]) / 2.0;
                        self.a[pos] = -self.af[pos] * dc / self.volume[p];
                        self.b[pos] = -self.bf[pos] * dc / self.volume[pos];
                    }
                }
                let column = sp.state + k;
                for pos in 0..n {
                    let i = self.order[pos] as usize;
                    self.d[pos] += 1.0 / dt;
                    self.rhs[pos] = set.columns[column][i] / dt;
                    if let Some(p) = self.parent[pos] {
                        self.d[pos] -= self.b[pos];
                        self.d[p] -= self.a[pos];
                    }
                }
                // Leaves to root, then root to leaves.
                for pos in (0..n).rev() {
                    if let Some(p) = self.parent[pos] {
                        let f = self.a[pos] / self.d[pos];
                        self.d[p] -= f * self.b[pos];
                        self.rhs[p] -= f * self.rhs[pos];
                    }
                }
                for pos in 0..n {
                    if let Some(p) = self.parent[pos] {
                        self.rhs[pos] -= self.b[pos] * self.rhs[p];
                    }
                    self.rhs[pos] /= self.d[pos];
                }
                for pos in 0..n {
                    let i = self.order[pos] as usize;
                    set.columns[column][i] = self.rhs[pos];
                }
                if let Some((slot, field)) = sp.ion {
                    // Only the first element is the ion's concentration (`cai` of an array is
                    // not an ion variable), and scalars have one element.
                    if k == 0 {
                        let ion = &mut ions[set.ion_of_slot[slot] as usize];
                        for pos in 0..n {
                            let i = self.order[pos] as usize;
                            let entry = set.ion_index[slot][i] as usize;
                            ion.fields[field as usize][entry] = self.rhs[pos];
                        }
                    }
                }
            }
        }
    }
}

impl Simulation {
    /// The LongitudinalDiffusion kernels (coefficients and volumes), then one diffusion step of
    /// every diffusing STATE. Called after the State kernels at the new t.
    pub(super) fn longitudinal_diffusion(&mut self, t: f64) -> Result<(), SimError> {
        let start = self.counters.start();
        let mut trees = std::mem::take(&mut self.diffusion.trees);
        let mut result = Ok(());
        for tree in &mut trees {
            let m = tree.mech as usize;
            result = self.kernel(
                m,
                Call::looping(KernelKind::LongitudinalDiffusion, t, self.dt),
            );
            if result.is_err() {
                break;
            }
            tree.solve(&mut self.mechs[m], &mut self.ions, self.dt);
        }
        self.diffusion.trees = trees;
        self.counters
            .add_kernel_time(KernelKind::LongitudinalDiffusion, start);
        result
    }
}
