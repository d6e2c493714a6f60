//! Sections, segments and nodes in tree order; NEURON's discretisation (docs/neuron-semantics.md §2.1),
//! the Hines matrix and its solve (§2.2 steps 3–4).

use super::morphology::Segments;

/// Parent of a root node.
pub const NO_PARENT: u32 = u32::MAX;

/// One section's place in the node arrays.
#[derive(Debug, Clone)]
pub struct SectionNodes {
    pub name: String,
    pub nseg: u32,
    pub length: f64,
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
    /// The elimination order of the Hines solve when some tree is deep enough to gain from being
    /// eliminated towards its centre (`None`: NEURON's order, leaves to the section-tree root).
    pub elimination: Option<Elimination>,
    /// Per node: whether its parent has other children too (false for roots). Filled by `build`;
    /// left empty, [`Cable::assemble_and_solve`] makes its two steps one after the other.
    pub has_sibling: Vec<bool>,
    /// Whether every tree has a membrane node with cm > 0 (filled by `build`): its matrix then has
    /// finite, non-zero pivots whatever the axial terms. Without, a cell's matrix can be singular
    /// (all cm = 0), its Δv NaN, and [`Cable::at_rest`] must not claim it keeps its v.
    pub capacitive: bool,
    /// Section index by name, for the model file's references (thousands of NetCons and point
    /// processes in a network each name one).
    pub by_name: std::collections::HashMap<String, u32>,
}

/// Trees at least this many nodes deep are eliminated towards their centre by [`Cable::solve`].
pub const REROOT_DEPTH: usize = 64;

/// A Hines elimination over re-rooted trees. The solve's speed on a long unbranched cable is set by
/// the latency of its chain of divisions (forward and back, one node after the other). Eliminating
/// a tree towards its centre instead of its root (for a single cable: from both ends towards the
/// middle) gives two or more independent chains of half the length, which the processor runs side
/// by side. Nodes are listed deepest first (so the chains interleave), siblings in descending index
/// order as in NEURON's loop; a tree that is not re-rooted is therefore eliminated with exactly
/// NEURON's operations, and a re-rooted one differs from NEURON's order only by round-off.
#[derive(Debug, Clone, Default)]
pub struct Elimination {
    /// Node eliminated at position j, and the node it is eliminated into (its parent in the
    /// elimination tree).
    pub node: Vec<u32>,
    pub into: Vec<u32>,
    /// Coefficient of `node[j]` in the row of `into[j]` (NEURON's `a` for an edge kept as it was,
    /// its `b` for a reversed one), and of `into[j]` in the row of `node[j]`.
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    /// The elimination roots, solved last in the forward pass and first in the back pass.
    pub roots: Vec<u32>,
    /// Whether `node[j]` belongs to a tree that kept its root: its back substitution is then
    /// NEURON's own, bit for bit.
    pub neuron_order: Vec<bool>,
    /// Scratch for the solve: `upper[j]` over the eliminated diagonal of `node[j]`.
    pub scaled_upper: Vec<f64>,
}

impl Elimination {
    /// The order for `cable`, or `None` when no tree is at least `min_depth` deep (then NEURON's
    /// own order is used).
    pub fn plan(cable: &Cable, min_depth: usize) -> Option<Elimination> {
        let n = cable.len();
        // Undirected neighbours of every node.
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
        for i in cable.roots..n {
            let p = cable.parent[i] as usize;
            neighbours[i].push(p as u32);
            neighbours[p].push(i as u32);
        }
        // Breadth-first distances from `start` over its tree; returns the visit order.
        let bfs = |start: usize, dist: &mut [u32], from: &mut [u32]| -> Vec<u32> {
            let mut order = vec![start as u32];
            dist[start] = 0;
            from[start] = u32::MAX;
            let mut k = 0;
            while k < order.len() {
                let u = order[k] as usize;
                for &w in &neighbours[u] {
                    if w != from[u] {
                        dist[w as usize] = dist[u] + 1;
                        from[w as usize] = u as u32;
                        order.push(w);
                    }
                }
                k += 1;
            }
            order
        };
        let mut dist = vec![0u32; n];
        let mut from = vec![u32::MAX; n];
        let mut new_roots = Vec::new();
        let mut rerooted = false;
        // Per node: whether its tree keeps its root.
        let mut kept = vec![true; n];
        for r in 0..cable.roots {
            let order = bfs(r, &mut dist, &mut from);
            let deepest = *order
                .iter()
                .max_by_key(|&&u| dist[u as usize])
                .unwrap_or(&(r as u32));
            if (dist[deepest as usize] as usize) < min_depth {
                new_roots.push(r as u32);
                continue;
            }
            // The middle of the tree's longest path (from the node farthest from the root to the
            // node farthest from that one) is the root that makes the tree shallowest.
            let order = bfs(deepest as usize, &mut dist, &mut from);
            let far = *order
                .iter()
                .max_by_key(|&&u| dist[u as usize])
                .unwrap_or(&deepest);
            let mut centre = far;
            for _ in 0..dist[far as usize] / 2 {
                centre = from[centre as usize];
            }
            if centre as usize != r {
                rerooted = true;
                for &u in &order {
                    kept[u as usize] = false;
                }
            }
            new_roots.push(centre);
        }
        if !rerooted {
            return None;
        }
        // Depth and elimination parent of every node in the re-rooted forest.
        let mut depth = vec![0u32; n];
        let mut into = vec![u32::MAX; n];
        for &r in &new_roots {
            bfs(r as usize, &mut depth, &mut into);
        }
        let mut order: Vec<u32> = (0..n as u32)
            .filter(|&i| into[i as usize] != u32::MAX)
            .collect();
        order.sort_by(|&x, &y| depth[y as usize].cmp(&depth[x as usize]).then(y.cmp(&x)));
        let mut e = Elimination {
            roots: new_roots,
            ..Elimination::default()
        };
        for &c in &order {
            let q = into[c as usize];
            let (lower, upper) = if cable.parent[c as usize] == q {
                (cable.a[c as usize], cable.b[c as usize])
            } else {
                // The edge q → c of the section tree, eliminated from c into q.
                (cable.b[q as usize], cable.a[q as usize])
            };
            e.node.push(c);
            e.into.push(q);
            e.lower.push(lower);
            e.upper.push(upper);
            e.neuron_order.push(kept[c as usize]);
        }
        e.scaled_upper = vec![0.0; e.node.len()];
        Some(e)
    }
}

/// What `Cable::build` needs of a section.
#[derive(Debug, Clone)]
pub struct SectionGeometry {
    pub name: String,
    pub nseg: u32,
    /// Area, diameter and half-segment resistances of each segment (x = 0 to 1).
    pub segments: Segments,
    /// µF/cm², one per segment.
    pub cm: Vec<f64>,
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
                geometry[r].segments.diam.first().copied().unwrap_or(0.0),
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
            // NEURON's nrn_area_ri: a node's axial resistance to its parent is its own
            // segment's left half plus the previous segment's right half.
            let seg = &g.segments;
            let first = cable.parent.len() as u32;
            let mut prev = start;
            let mut r_right = 0.0;
            for j in 0..g.nseg as usize {
                let node = push(&mut cable, prev, seg.area[j], seg.diam[j], g.cm[j], true, s);
                rinv.push(1.0 / (seg.r_left[j] + r_right));
                r_right = seg.r_right[j];
                prev = node;
            }
            let last_diam = seg.diam.last().copied().unwrap_or(0.0);
            let end = push(&mut cable, prev, 100.0, last_diam, 0.0, false, s);
            rinv.push(1.0 / r_right);
            sections[s] = Some(SectionNodes {
                name: g.name.clone(),
                nseg: g.nseg,
                length: g.segments.length,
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
        cable.elimination = Elimination::plan(&cable, REROOT_DEPTH);
        cable.capacitive = cable.every_tree_has_capacitance();
        cable.by_name = (cable.sections.iter().enumerate())
            .map(|(i, s)| (s.name.clone(), i as u32))
            .collect();
        let mut children = vec![0u32; count];
        for &p in &cable.parent[cable.roots..] {
            children[p as usize] += 1;
        }
        cable.has_sibling = (0..count)
            .map(|i| i >= cable.roots && children[cable.parent[i] as usize] > 1)
            .collect();
        Ok(cable)
    }

    /// Whether every root's tree has a membrane node with cm > 0 (parents come before children,
    /// so one pass finds each node's root).
    fn every_tree_has_capacitance(&self) -> bool {
        let n = self.len();
        let mut root = vec![0usize; n];
        let mut capacitive = vec![false; n];
        for i in 0..n {
            root[i] = if i < self.roots {
                i
            } else {
                root[self.parent[i] as usize]
            };
            if self.membrane[i] && self.cm[i] > 0.0 {
                capacitive[root[i]] = true;
            }
        }
        capacitive[..self.roots.min(n)].iter().all(|&c| c)
    }

    /// The index of the section called `name`.
    pub fn section_named(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).map(|&i| i as usize)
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
        let (v, rhs, d) = (&self.v[..n], &mut self.rhs[..n], &mut self.d[..n]);
        let (a, b, cm, parent) = (&self.a[..n], &self.b[..n], &self.cm[..n], &self.parent[..n]);
        // NEURON adds the capacitance to every node, then goes through the nodes in order adding
        // each node's own axial term to its row and its term in the parent's row. Node i's d is
        // thus d + capacitance − b[i], then − a[j] for each child j in increasing order (children
        // follow their parent), and rhs likewise. Two passes form every sum in that order: the own
        // terms first, then the parents' terms. (One pass would carry a dependency from node to
        // node through memory: node i's own term and its child's term on the same d, one right
        // after the other.) cm is 0 on the nodes without membrane, where this adds +0.0: d there is
        // a sum that started at +0.0, so it is never -0.0 and adding +0.0 leaves it bit for bit
        // unchanged.
        for i in 0..self.roots {
            d[i] += cm[i] * 0.001 * cj;
        }
        for i in self.roots..n {
            let dv = v[parent[i] as usize] - v[i];
            d[i] = d[i] + cm[i] * 0.001 * cj - b[i];
            rhs[i] -= b[i] * dv;
        }
        for i in self.roots..n {
            let p = parent[i] as usize;
            let dv = v[p] - v[i];
            rhs[p] += a[i] * dv;
            d[p] -= a[i];
        }
    }

    /// [`Cable::add_capacitance_and_axial`] and then [`Cable::solve`], with the same operations in
    /// the same order on every number, in fewer passes over the nodes: a parent with one child
    /// gets that child's axial term right before the child is eliminated into it (NEURON's order
    /// for it: own terms, the child's axial term, the child's elimination), so that the two share
    /// one pass. A parent with several children must have all their axial terms before the first
    /// of them is eliminated into it; those terms get a pass of their own, in node order, first.
    /// A re-rooted elimination runs the two steps one after the other.
    pub fn assemble_and_solve(&mut self, cj: f64) {
        let n = self.len();
        if self.elimination.is_some() || self.has_sibling.len() != n {
            self.add_capacitance_and_axial(cj);
            self.solve();
            return;
        }
        let roots = self.roots.min(n);
        let (v, rhs, d) = (&self.v[..n], &mut self.rhs[..n], &mut self.d[..n]);
        let (a, b, cm, parent) = (&self.a[..n], &self.b[..n], &self.cm[..n], &self.parent[..n]);
        let has_sibling = &self.has_sibling[..n];
        // The nodes' own terms, as in `add_capacitance_and_axial`.
        for i in 0..roots {
            d[i] += cm[i] * 0.001 * cj;
        }
        for i in roots..n {
            let dv = v[parent[i] as usize] - v[i];
            d[i] = d[i] + cm[i] * 0.001 * cj - b[i];
            rhs[i] -= b[i] * dv;
        }
        // The axial terms in the rows of parents with several children.
        for i in roots..n {
            if has_sibling[i] {
                let p = parent[i] as usize;
                let dv = v[p] - v[i];
                rhs[p] += a[i] * dv;
                d[p] -= a[i];
            }
        }
        // The forward elimination, with the axial term of an only child (p ≠ i: p < i).
        for i in (roots..n).rev() {
            let p = parent[i] as usize;
            let (mut dp, mut rhsp) = (d[p], rhs[p]);
            if !has_sibling[i] {
                let dv = v[p] - v[i];
                rhsp += a[i] * dv;
                dp -= a[i];
            }
            let f = a[i] / d[i];
            d[p] = dp - f * b[i];
            rhs[p] = rhsp - f * rhs[i];
        }
        for i in 0..roots {
            rhs[i] /= d[i];
        }
        for i in roots..n {
            let p = parent[i] as usize;
            rhs[i] -= b[i] * rhs[p];
            rhs[i] /= d[i];
        }
    }

    /// Whether the step's matrix would leave every v as it is, given that no membrane current was
    /// added (rhs and d all +0.0 before [`Cable::assemble_and_solve`]): every tree has capacitance
    /// (so every pivot of the elimination is finite and non-zero), every node has its parent's v,
    /// and the roots' v are finite and not ±0. Then every axial term (v_parent − v)·g is ±0, so
    /// every rhs stays +0.0 through the elimination and every Δv is ±0, and v + ±0 is v bit for
    /// bit (not so for v = −0.0, hence the roots' test). The one difference left is in d, which is
    /// never read before the next step zeroes it. Costs one comparison per node.
    pub fn at_rest(&self) -> bool {
        let n = self.len();
        let (v, parent) = (&self.v[..n], &self.parent[..n]);
        let roots = self.roots.min(n);
        let roots_ok = v[..roots].iter().all(|&r| r.is_finite() && r != 0.0);
        // a branch-free pass: the common answer for a model at rest is "yes", checked in full
        let mut differ = 0u32;
        for i in roots..n {
            differ |= u32::from(v[parent[i] as usize] != v[i]);
        }
        self.capacitive && roots_ok && differ == 0
    }

    /// Hines elimination; rhs becomes Δv.
    pub fn solve(&mut self) {
        if let Some(e) = &mut self.elimination {
            Self::solve_in_order(e, &mut self.rhs, &mut self.d);
            return;
        }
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

    /// The Hines elimination in the order of `e`. The forward pass does NEURON's operations per
    /// node. In a re-rooted tree the back pass takes the divisions off its chain: x = (r − u·x_parent)/d
    /// is computed as r/d − (u/d)·x_parent, with r/d and u/d formed in the forward pass, where they
    /// run alongside the chain of eliminations instead of lengthening the chain of substitutions
    /// (a few ulp of difference in Δv); a tree that kept its root gets NEURON's back pass.
    fn solve_in_order(e: &mut Elimination, rhs: &mut [f64], d: &mut [f64]) {
        // One length for rhs and d, so that one comparison checks an index for both.
        let n = rhs.len().min(d.len());
        let (rhs, d) = (&mut rhs[..n], &mut d[..n]);
        let m = e.node.len();
        let (node, into, lower, upper) = (&e.node[..m], &e.into[..m], &e.lower[..m], &e.upper[..m]);
        let (neuron_order, scaled_upper) = (&e.neuron_order[..m], &mut e.scaled_upper[..m]);
        for j in 0..m {
            let (c, q) = (node[j] as usize, into[j] as usize);
            let f = lower[j] / d[c];
            d[q] -= f * upper[j];
            rhs[q] -= f * rhs[c];
            if !neuron_order[j] {
                // Node c's row is final: every node eliminated into it came before.
                scaled_upper[j] = upper[j] / d[c];
                rhs[c] /= d[c];
            }
        }
        for &r in &e.roots {
            rhs[r as usize] /= d[r as usize];
        }
        for j in (0..m).rev() {
            let (c, q) = (node[j] as usize, into[j] as usize);
            if neuron_order[j] {
                rhs[c] -= upper[j] * rhs[q];
                rhs[c] /= d[c];
            } else {
                rhs[c] -= scaled_upper[j] * rhs[q];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::morphology::cylinders;

    fn geom(name: &str, nseg: u32, parent: Option<(usize, f64)>) -> SectionGeometry {
        SectionGeometry {
            name: name.into(),
            nseg,
            segments: cylinders(100.0, &vec![2.0; nseg as usize], 100.0),
            cm: vec![1.0; nseg as usize],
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

    /// Fills the matrix of `c` and checks `solve` against a dense solve of the same system.
    fn check_against_dense(c: &mut Cable) {
        let n = c.len();
        for i in 0..n {
            c.v[i] = -65.0 + (i % 7) as f64;
            c.d[i] = 0.1 + 0.01 * (i % 5) as f64;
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
                (c.rhs[i] - xi).abs() <= 1e-11 * xi.abs().max(1.0),
                "node {i}: {} vs {}",
                c.rhs[i],
                xi
            );
        }
    }

    #[test]
    fn axial_terms_are_summed_in_neurons_order() {
        // NEURON's order: capacitance on every node, then per node in order its own axial term
        // and its term in the parent's row. The two-pass version must give the same bits.
        let mut c = Cable::build(&[
            geom("soma", 3, None),
            geom("d1", 4, Some((0, 0.5))),
            geom("d2", 2, Some((0, 0.5))),
            geom("d3", 1, Some((1, 1.0))),
        ])
        .unwrap();
        let n = c.len();
        for i in 0..n {
            c.v[i] = -65.0 + (i as f64 * 0.37).sin() * 20.0;
            c.d[i] = 0.1 + (i as f64 * 0.11).cos();
            c.rhs[i] = (i as f64).sin();
        }
        let (mut d, mut rhs) = (c.d.clone(), c.rhs.clone());
        let cj = 40.0;
        for (di, cm) in d.iter_mut().zip(&c.cm) {
            *di += cm * 0.001 * cj;
        }
        for i in c.roots..n {
            let p = c.parent[i] as usize;
            let dv = c.v[p] - c.v[i];
            rhs[i] -= c.b[i] * dv;
            rhs[p] += c.a[i] * dv;
            d[i] -= c.b[i];
            d[p] -= c.a[i];
        }
        c.add_capacitance_and_axial(cj);
        for i in 0..n {
            assert_eq!(c.d[i].to_bits(), d[i].to_bits(), "d at node {i}");
            assert_eq!(c.rhs[i].to_bits(), rhs[i].to_bits(), "rhs at node {i}");
        }
    }

    #[test]
    fn assembling_and_solving_in_one_go_gives_the_same_bits() {
        let trees = [
            // Only children: four one-compartment sections.
            vec![
                geom("a", 1, None),
                geom("b", 1, None),
                geom("c", 1, None),
                geom("d", 1, None),
            ],
            // Parents with several children (soma's middle, a root), chains and a second tree.
            vec![
                geom("soma", 3, None),
                geom("d1", 4, Some((0, 0.5))),
                geom("d2", 2, Some((0, 0.5))),
                geom("d3", 1, Some((1, 1.0))),
                geom("d4", 2, Some((1, 1.0))),
                geom("d5", 1, Some((0, 0.0))),
                geom("other", 2, None),
            ],
        ];
        for sections in trees {
            let mut c = Cable::build(&sections).unwrap();
            assert!(c.elimination.is_none());
            let n = c.len();
            for i in 0..n {
                c.v[i] = -65.0 + (i as f64 * 0.37).sin() * 20.0;
                c.d[i] = 0.1 + (i as f64 * 0.11).cos();
                c.rhs[i] = (i as f64).sin();
            }
            let mut apart = c.clone();
            apart.add_capacitance_and_axial(40.0);
            apart.solve();
            c.assemble_and_solve(40.0);
            for i in 0..n {
                assert_eq!(c.d[i].to_bits(), apart.d[i].to_bits(), "d at node {i}");
                assert_eq!(c.rhs[i].to_bits(), apart.rhs[i].to_bits(), "Δv at node {i}");
            }
        }
    }

    #[test]
    fn a_cable_at_rest_keeps_every_v_bit_for_bit_through_the_matrix() {
        let trees = [
            vec![geom("a", 1, None), geom("b", 1, None)],
            vec![
                geom("soma", 3, None),
                geom("d1", 4, Some((0, 0.5))),
                geom("d2", 2, Some((0, 0.5))),
                geom("other", 2, None),
            ],
            // deep enough to be eliminated towards its centre
            vec![geom("axon", 301, None)],
        ];
        for sections in trees {
            for (first, second) in [(-65.0, -65.0), (-65.0, 12.5), (1e-300, -7.0)] {
                // the first tree at `first`, every other tree at `second`
                let mut c = Cable::build(&sections).unwrap();
                let n = c.len();
                for i in 0..n {
                    let mut root = i;
                    while c.parent[root] != NO_PARENT {
                        root = c.parent[root] as usize;
                    }
                    c.v[i] = if root == 0 { first } else { second };
                }
                assert!(c.at_rest());
                let before = c.v.clone();
                c.rhs.fill(0.0);
                c.d.fill(0.0);
                c.assemble_and_solve(40.0);
                // v += Δv, and v += 2Δv under second order
                for (i, v0) in before.iter().enumerate() {
                    for factor in [1.0, 2.0] {
                        let v = c.v[i] + factor * c.rhs[i];
                        assert_eq!(v.to_bits(), v0.to_bits(), "node {i}");
                    }
                }
            }
            let mut c = Cable::build(&sections).unwrap();
            c.v.fill(-65.0);
            assert!(c.at_rest());
            let last = c.len() - 1;
            c.v[last] = -64.0;
            assert!(!c.at_rest(), "one node off its parent's v");
            c.v.fill(0.0);
            assert!(!c.at_rest(), "v = ±0 may change sign");
            c.v.fill(f64::NAN);
            assert!(!c.at_rest(), "NaN");
        }
        // without capacitance the matrix is singular: the full path gives NaN, so no rest
        let mut no_cm = geom("a", 1, None);
        no_cm.cm = vec![0.0];
        let mut c = Cable::build(&[no_cm, geom("b", 2, None)]).unwrap();
        c.v.fill(-65.0);
        assert!(!c.capacitive && !c.at_rest());
    }

    #[test]
    fn hines_solve_matches_dense_solve() {
        let mut c = Cable::build(&[
            geom("soma", 3, None),
            geom("d1", 2, Some((0, 0.5))),
            geom("d2", 1, Some((0, 1.0))),
        ])
        .unwrap();
        assert!(
            c.elimination.is_none(),
            "a shallow tree keeps NEURON's order"
        );
        check_against_dense(&mut c);
    }

    #[test]
    fn deep_trees_are_eliminated_towards_their_centre() {
        // One long cable: eliminated from both ends towards the middle.
        let mut c = Cable::build(&[geom("axon", 301, None)]).unwrap();
        let e = c
            .elimination
            .as_ref()
            .expect("a 303-node chain is re-rooted");
        assert_eq!(e.roots, vec![151]);
        // The two ends come first, side by side.
        assert_eq!(&e.node[..2], &[302, 0]);
        check_against_dense(&mut c);

        // A branched tree with a long branch off the middle, next to a shallow tree that keeps its
        // root (and with it NEURON's operations).
        let mut c = Cable::build(&[
            geom("soma", 5, None),
            geom("long", 120, Some((0, 0.5))),
            geom("short", 3, Some((0, 0.0))),
            geom("twig", 4, Some((1, 0.3))),
            geom("other", 2, None),
        ])
        .unwrap();
        let e = c.elimination.clone().expect("re-rooted");
        assert_eq!(e.roots.len(), 2);
        assert_eq!(e.roots[1], c.sections[4].start_node);
        assert_eq!(e.node.len() + e.roots.len(), c.len());
        check_against_dense(&mut c);

        // The shallow tree's nodes get bit for bit the values of NEURON's order.
        let mut plain = c.clone();
        plain.elimination = None;
        check_against_dense(&mut plain);
        let other = c.sections[4].start_node as usize..c.len();
        let other_nodes: Vec<usize> = other.filter(|&i| c.section_of[i] == 4).collect();
        assert!(!other_nodes.is_empty());
        for i in other_nodes {
            assert_eq!(c.rhs[i].to_bits(), plain.rhs[i].to_bits(), "node {i}");
        }
    }
}
