//! Sections, segments and nodes in tree order; NEURON's discretisation (docs/neuron-semantics.md §2.1),
//! the Hines matrix and its solve (§2.2 steps 3–4).

/// Parent of a root node.
pub const NO_PARENT: u32 = u32::MAX;

/// One section's place in the node arrays.
#[derive(Debug, Clone)]
pub struct SectionNodes {
    pub name: String,
    pub nseg: u32,
    pub length: f64,
    pub diam: f64,
    /// The node at x = 0: the parent's node at the connection point, or this root section's own.
    pub start_node: u32,
    /// Node of segment j is `first_segment_node + j`.
    pub first_segment_node: u32,
    /// The zero-area node at x = 1.
    pub end_node: u32,
    pub parent: Option<(usize, f64)>,
}

impl SectionNodes {
    /// The node NEURON means by `sec(x)` for a voltage or a point process: the x = 0 / x = 1 ends are
    /// their own nodes, any other x is the centre of the segment containing it.
    pub fn node_at(&self, x: f64) -> u32 {
        if x <= 0.0 {
            self.start_node
        } else if x >= 1.0 {
            self.end_node
        } else {
            self.segment_node(x)
        }
    }

    /// The segment node containing x, for density mechanisms (the ends belong to the first and last
    /// segment, as they have no mechanisms of their own).
    pub fn segment_node(&self, x: f64) -> u32 {
        let j = ((x * self.nseg as f64) as u32).min(self.nseg - 1);
        self.first_segment_node + j
    }

    pub fn segment_nodes(&self) -> std::ops::Range<u32> {
        self.first_segment_node..self.first_segment_node + self.nseg
    }
}

/// The node arrays (structure of arrays, parent before child) and the Hines matrix.
#[derive(Debug, Clone, Default)]
pub struct Cable {
    pub sections: Vec<SectionNodes>,
    /// Parent node, or `NO_PARENT` for root nodes (which come first).
    pub parent: Vec<u32>,
    pub v: Vec<f64>,
    pub rhs: Vec<f64>,
    pub d: Vec<f64>,
    /// Effect of node i on its parent's row (`NODEA`), S/cm².
    pub a: Vec<f64>,
    /// Effect of the parent on node i's row (`NODEB`), S/cm².
    pub b: Vec<f64>,
    /// µm²; 100 for the zero-area nodes at section ends.
    pub area: Vec<f64>,
    pub diam: Vec<f64>,
    /// µF/cm²; 0 where there is no membrane.
    pub cm: Vec<f64>,
    /// Segment centres have membrane (mechanisms, capacitance); section-end nodes do not.
    pub membrane: Vec<bool>,
    /// The number of root nodes: nodes `0..roots` have no parent, every later node has one (so
    /// the matrix loops need no test for a parent).
    pub roots: usize,
    /// Section index of each node (the ends of a section belong to it; a child's start node is its
    /// parent's).
    pub section_of: Vec<u32>,
}

/// What `Cable::build` needs of a section.
#[derive(Debug, Clone)]
pub struct SectionGeometry {
    pub name: String,
    pub length: f64,
    pub diam: f64,
    pub nseg: u32,
    pub ra: f64,
    pub cm: f64,
    /// Parent section index and connection x.
    pub parent: Option<(usize, f64)>,
}

impl Cable {
    /// Lays out nodes: all root nodes first, then sections in breadth-first order from the roots,
    /// each section's segment nodes from x = 0 to 1 followed by its x = 1 node. Fails with the
    /// section index when the parent links form a cycle.
    pub fn build(geometry: &[SectionGeometry]) -> Result<Cable, usize> {
        let n = geometry.len();
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut roots = Vec::new();
        for (i, g) in geometry.iter().enumerate() {
            match g.parent {
                Some((p, _)) => children[p].push(i),
                None => roots.push(i),
            }
        }
        let mut order = roots.clone();
        let mut k = 0;
        while k < order.len() {
            let s = order[k];
            order.extend(children[s].iter().copied());
            k += 1;
        }
        if order.len() != n {
            let placed: std::collections::BTreeSet<usize> = order.iter().copied().collect();
            return Err((0..n).find(|i| !placed.contains(i)).unwrap_or(0));
        }
        let mut cable = Cable::default();
        let mut sections: Vec<Option<SectionNodes>> = vec![None; n];
        let push = |c: &mut Cable,
                    parent: u32,
                    area: f64,
                    diam: f64,
                    cm: f64,
                    membrane: bool,
                    sec: usize| {
            c.parent.push(parent);
            c.area.push(area);
            c.diam.push(diam);
            c.cm.push(cm);
            c.membrane.push(membrane);
            c.section_of.push(sec as u32);
            (c.parent.len() - 1) as u32
        };
        let mut root_node = vec![0u32; n];
        for &r in &roots {
            root_node[r] = push(
                &mut cable,
                NO_PARENT,
                100.0,
                geometry[r].diam,
                0.0,
                false,
                r,
            );
        }
        // Axial conductance of each node towards its parent (µS), filled as nodes are made.
        let mut rinv: Vec<f64> = vec![0.0; cable.parent.len()];
        for &s in &order {
            let g = &geometry[s];
            let start = match g.parent {
                None => root_node[s],
                Some((p, x)) => sections[p].as_ref().map(|ps| ps.node_at(x)).unwrap_or(0),
            };
            let dx = g.length / g.nseg as f64;
            let seg_area = std::f64::consts::PI * g.diam * dx;
            let r_half = 1e-2 * g.ra * (dx / 2.0) / (std::f64::consts::PI * g.diam * g.diam / 4.0);
            let first = cable.parent.len() as u32;
            let mut prev = start;
            let mut r_right = 0.0;
            for _ in 0..g.nseg {
                let node = push(&mut cable, prev, seg_area, g.diam, g.cm, true, s);
                rinv.push(1.0 / (r_half + r_right));
                r_right = r_half;
                prev = node;
            }
            let end = push(&mut cable, prev, 100.0, g.diam, 0.0, false, s);
            rinv.push(1.0 / r_right);
            sections[s] = Some(SectionNodes {
                name: g.name.clone(),
                nseg: g.nseg,
                length: g.length,
                diam: g.diam,
                start_node: start,
                first_segment_node: first,
                end_node: end,
                parent: g.parent,
            });
        }
        let count = cable.parent.len();
        cable.a = vec![0.0; count];
        cable.b = vec![0.0; count];
        for (i, &r) in rinv.iter().enumerate() {
            let p = cable.parent[i];
            if p != NO_PARENT {
                cable.a[i] = -100.0 * r / cable.area[p as usize];
                cable.b[i] = -100.0 * r / cable.area[i];
            }
        }
        cable.roots = roots.len();
        debug_assert!(
            cable.parent[..cable.roots].iter().all(|&p| p == NO_PARENT)
                && cable.parent[cable.roots..].iter().all(|&p| p != NO_PARENT)
        );
        cable.v = vec![0.0; count];
        cable.rhs = vec![0.0; count];
        cable.d = vec![0.0; count];
        cable.sections = sections
            .into_iter()
            .map(|s| s.expect("every section was placed"))
            .collect();
        Ok(cable)
    }

    pub fn len(&self) -> usize {
        self.parent.len()
    }

    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// Adds capacitance (cm·0.001·cj on membrane nodes) and the axial terms to the matrix, after the
    /// mechanisms' currents were accumulated into rhs and d.
    pub fn add_capacitance_and_axial(&mut self, cj: f64) {
        let n = self.len();
        let (d, cm) = (&mut self.d[..n], &self.cm[..n]);
        // cm is 0 on the nodes without membrane, where this adds +0.0: d there is a sum that started
        // at +0.0, so it is never -0.0 and adding +0.0 leaves it bit for bit unchanged. Without the
        // membrane test the loop vectorises.
        for (d, &cm) in d.iter_mut().zip(cm) {
            *d += cm * 0.001 * cj;
        }
        let (v, rhs, d) = (&self.v[..n], &mut self.rhs[..n], &mut self.d[..n]);
        let (a, b) = (&self.a[..n], &self.b[..n]);
        for i in self.roots..n {
            let p = self.parent[i] as usize;
            let dv = v[p] - v[i];
            rhs[i] -= b[i] * dv;
            rhs[p] += a[i] * dv;
            d[i] -= b[i];
            d[p] -= a[i];
        }
    }

    /// Hines elimination; rhs becomes Δv.
    pub fn solve(&mut self) {
        let n = self.len();
        let (rhs, d) = (&mut self.rhs[..n], &mut self.d[..n]);
        let (a, b, parent) = (&self.a[..n], &self.b[..n], &self.parent[..n]);
        for i in (self.roots..n).rev() {
            let p = parent[i] as usize;
            let f = a[i] / d[i];
            d[p] -= f * b[i];
            rhs[p] -= f * rhs[i];
        }
        for i in 0..self.roots {
            rhs[i] /= d[i];
        }
        for i in self.roots..n {
            let p = parent[i] as usize;
            rhs[i] -= b[i] * rhs[p];
            rhs[i] /= d[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geom(name: &str, nseg: u32, parent: Option<(usize, f64)>) -> SectionGeometry {
        SectionGeometry {
            name: name.into(),
            length: 100.0,
            diam: 2.0,
            nseg,
            ra: 100.0,
            cm: 1.0,
            parent,
        }
    }

    #[test]
    fn tree_order_puts_parents_first() {
        let c = Cable::build(&[geom("dend", 2, Some((1, 1.0))), geom("soma", 1, None)]).unwrap();
        // root node, soma seg, soma end, dend seg 0, dend seg 1, dend end
        assert_eq!(c.parent, vec![NO_PARENT, 0, 1, 2, 3, 4]);
        assert_eq!(c.sections[0].start_node, 2);
        assert_eq!(c.membrane, vec![false, true, false, true, true, false]);
        for i in 0..c.len() {
            assert!(c.parent[i] == NO_PARENT || (c.parent[i] as usize) < i);
        }
        assert!(
            Cable::build(&[geom("a", 1, Some((1, 1.0))), geom("b", 1, Some((0, 1.0)))]).is_err()
        );
    }

    #[test]
    fn hines_solve_matches_dense_solve() {
        let mut c = Cable::build(&[
            geom("soma", 3, None),
            geom("d1", 2, Some((0, 0.5))),
            geom("d2", 1, Some((0, 1.0))),
        ])
        .unwrap();
        let n = c.len();
        for i in 0..n {
            c.v[i] = -65.0 + i as f64;
            c.d[i] = 0.1 + 0.01 * i as f64;
            c.rhs[i] = (i as f64).sin();
        }
        c.add_capacitance_and_axial(40.0);
        let mut dense = vec![0.0; n * n];
        for i in 0..n {
            dense[i * n + i] = c.d[i];
            let p = c.parent[i];
            if p != NO_PARENT {
                dense[i * n + p as usize] = c.b[i];
                dense[p as usize * n + i] = c.a[i];
            }
        }
        let mut x = c.rhs.clone();
        assert!(crate::mech::solve_dense(n, &mut dense, &mut x));
        c.solve();
        for (i, &xi) in x.iter().enumerate() {
            assert!(
                (c.rhs[i] - xi).abs() <= 1e-12 * xi.abs().max(1.0),
                "node {i}: {} vs {}",
                c.rhs[i],
                xi
            );
        }
    }
}
