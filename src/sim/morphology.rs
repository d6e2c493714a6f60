//! A section's shape, segment by segment: its membrane area, mean diameter and the axial resistance
//! of each half segment, from L and one diameter per segment (cylinders) or from 3-D points
//! (NEURON's `pt3dadd`: frusta between the points), as NEURON's `nrn_area_ri` computes them.

use std::f64::consts::PI;

/// One section's segments (x = 0 to 1), each with its area (µm²), mean diameter (µm) and the axial
/// resistance (MΩ) of its half towards x = 0 (`r_left`) and towards x = 1 (`r_right`).
#[derive(Debug, Clone, PartialEq)]
pub struct Segments {
    /// µm: the section's length (the arc length of its 3-D points).
    pub length: f64,
    pub area: Vec<f64>,
    pub diam: Vec<f64>,
    pub r_left: Vec<f64>,
    pub r_right: Vec<f64>,
}

/// A 3-D point of a section: x, y, z and the diameter there (µm), as `pt3dadd(x, y, z, diam)`.
pub type Point3d = [f64; 4];

/// Cylinders of `length` / `diam.len()` each, of axial resistivity `ra` (Ω·cm).
pub fn cylinders(length: f64, diam: &[f64], ra: f64) -> Segments {
    let dx = length / diam.len() as f64;
    let area: Vec<f64> = diam.iter().map(|&d| PI * d * dx).collect();
    let r_half: Vec<f64> = (diam.iter())
        .map(|&d| 1e-2 * ra * (dx / 2.0) / (PI * d * d / 4.0))
        .collect();
    Segments {
        length,
        area,
        diam: diam.to_vec(),
        r_left: r_half.clone(),
        r_right: r_half,
    }
}

/// The points as NEURON keeps them: coordinates and diameter in single precision.
pub fn single_precision(points: &[Point3d]) -> Vec<Point3d> {
    (points.iter())
        .map(|p| p.map(|v| v as f32 as f64))
        .collect()
}

/// The arc length from the first point to each point (µm) of points in single precision,
/// NEURON's way: each coordinate difference is taken in single precision, the rest in double.
pub fn arc_lengths(points: &[Point3d]) -> Vec<f64> {
    let mut arc = vec![0.0; points.len()];
    for i in 1..points.len() {
        let (a, b) = (&points[i - 1], &points[i]);
        let d = |k: usize| (b[k] as f32 - a[k] as f32) as f64;
        let (dx, dy, dz) = (d(0), d(1), d(2));
        arc[i] = arc[i - 1] + (dx * dx + dy * dy + dz * dz).sqrt();
    }
    arc
}

/// `nseg` segments of the polyline through `points` (at least two, diameters ≥ 0; taken in
/// single precision, as NEURON keeps them), each point's diameter varying linearly along the arc
/// to the next: a segment's area is the lateral area of the frusta it covers (a jump of diameter
/// between two points at one place adds its annulus), its diameter their mean along the arc, and
/// a half segment's resistance the sum over its frusta of `4 Ra Δs / (π d1 d2)` (the exact
/// resistance of a linear taper).
///
/// The half segments end where NEURON's `nrn_area_ri` ends them: segment j's middle at
/// `j·ds + ds/2` and its end half a segment later (ds = L/nseg), the next segment starting there.
/// A jump belongs to the first half segment whose end is at or beyond it, so a jump on a boundary
/// goes to the segment that ends there, and one at the 1 end counts only if the last computed end
/// reaches L (rounding can leave it an ulp short, and NEURON then leaves the annulus out).
pub fn frusta(points: &[Point3d], nseg: u32, ra: f64) -> Segments {
    let points = single_precision(points);
    let points = points.as_slice();
    let arc = arc_lengths(points);
    let length = arc[points.len() - 1];
    let ds = length / nseg as f64;
    let mut s = Segments {
        length,
        area: Vec::new(),
        diam: Vec::new(),
        r_left: Vec::new(),
        r_right: Vec::new(),
    };
    let ohm = |sum_ds_over_dd: f64| 1e-2 * ra * 4.0 / PI * sum_ds_over_dd;
    let mut start = 0.0;
    for j in 0..nseg {
        let middle = j as f64 * ds + ds / 2.0;
        let end = middle + ds / 2.0;
        let left = Stretch::of(points, &arc, start, middle, j == 0);
        let right = Stretch::of(points, &arc, middle, end, false);
        s.area.push(left.area + right.area);
        s.diam.push((left.diam_ds + right.diam_ds) / ds);
        s.r_left.push(ohm(left.ds_over_dd));
        s.r_right.push(ohm(right.ds_over_dd));
        start = end;
    }
    s
}

/// What NEURON 9.0.2 takes for ∫ ds / d² over a frustum with a diameter of 0 at one end (1/µm).
const ZERO_DIAMETER_DS_OVER_DD: f64 = 1e15;

/// Sums over the part of the polyline between two arc positions.
struct Stretch {
    /// µm², lateral area of the frusta.
    area: f64,
    /// µm², ∫ d ds.
    diam_ds: f64,
    /// 1/µm, ∫ ds / d² (Δs / (d1 d2) per frustum).
    ds_over_dd: f64,
}

impl Stretch {
    /// The sums over `from..to`; a jump of diameter at `from` counts only in the `first` stretch.
    fn of(points: &[Point3d], arc: &[f64], from: f64, to: f64, first: bool) -> Stretch {
        let mut sum = Stretch {
            area: 0.0,
            diam_ds: 0.0,
            ds_over_dd: 0.0,
        };
        // only the pieces from the first point at or past `from` to the last one before `to` can
        // add anything: a section's cost stays linear in its points
        let begin = arc.partition_point(|&a| a < from).max(1);
        for i in begin..points.len() {
            let (a0, a1) = (arc[i - 1], arc[i]);
            if a0 > to {
                break;
            }
            let (d0, d1) = (points[i - 1][3], points[i][3]);
            if a1 == a0 {
                // two points at one place: the annulus between their diameters
                if a0 <= to && (a0 > from || first) {
                    sum.area += PI * (d0 + d1) / 2.0 * ((d1 - d0) / 2.0).abs();
                }
                continue;
            }
            let (lo, hi) = (a0.max(from), a1.min(to));
            if hi <= lo {
                continue;
            }
            let at = |a: f64| d0 + (d1 - d0) * (a - a0) / (a1 - a0);
            let (dlo, dhi) = (at(lo), at(hi));
            let ds = hi - lo;
            sum.area += PI * (dlo + dhi) / 2.0 * (ds * ds + (dhi - dlo) * (dhi - dlo) / 4.0).sqrt();
            sum.diam_ds += ds * (dlo + dhi) / 2.0;
            // a frustum that ends in a point (diameter 0) has no finite resistance; NEURON counts
            // it as 1e15 (measured: whatever its length)
            sum.ds_over_dd += if dlo * dhi == 0.0 {
                ZERO_DIAMETER_DS_OVER_DD
            } else {
                ds / (dlo * dhi)
            };
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_on_a_line_of_one_diameter_are_cylinders() {
        let points = [[0.0, 0.0, 0.0, 2.0], [30.0, 40.0, 0.0, 2.0]];
        let f = frusta(&points, 5, 100.0);
        let c = cylinders(50.0, &[2.0; 5], 100.0);
        assert_eq!(f.length, 50.0);
        for (a, b) in [
            (&f.area, &c.area),
            (&f.diam, &c.diam),
            (&f.r_left, &c.r_left),
            (&f.r_right, &c.r_right),
        ] {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= 1e-12 * y.abs(), "{x} vs {y}");
            }
        }
    }

    #[test]
    fn a_cone_has_the_lateral_area_and_resistance_of_a_cone() {
        // one segment, diameters 4 → 2 over 10 µm
        let f = frusta(&[[0.0, 0.0, 0.0, 4.0], [10.0, 0.0, 0.0, 2.0]], 1, 100.0);
        let slant = (100.0f64 + 1.0).sqrt();
        assert!((f.area[0] - PI * 3.0 * slant).abs() < 1e-12);
        assert!((f.diam[0] - 3.0).abs() < 1e-15);
        // halves: 4 → 3 and 3 → 2 over 5 µm each
        let r = |d1: f64, d2: f64| 1e-2 * 100.0 * 4.0 / PI * 5.0 / (d1 * d2);
        assert!((f.r_left[0] - r(4.0, 3.0)).abs() < 1e-15);
        assert!((f.r_right[0] - r(3.0, 2.0)).abs() < 1e-15);
    }

    #[test]
    fn a_jump_of_diameter_adds_its_annulus_to_the_segment_it_is_in() {
        let points = [
            [0.0, 0.0, 0.0, 2.0],
            [3.0, 0.0, 0.0, 2.0],
            [3.0, 0.0, 0.0, 4.0],
            [10.0, 0.0, 0.0, 4.0],
        ];
        let f = frusta(&points, 2, 100.0);
        let first = PI * 2.0 * 3.0 + PI * 4.0 * 2.0 + PI * 3.0 * 1.0;
        assert!((f.area[0] - first).abs() < 1e-12, "{}", f.area[0]);
        assert!((f.area[1] - PI * 4.0 * 5.0).abs() < 1e-12);
    }

    #[test]
    fn a_jump_on_a_boundary_goes_to_the_segment_that_ends_there() {
        let points = [
            [0.0, 0.0, 0.0, 1.0],
            [5.0, 0.0, 0.0, 1.0],
            [5.0, 0.0, 0.0, 3.0],
            [10.0, 0.0, 0.0, 3.0],
        ];
        let f = frusta(&points, 2, 100.0);
        assert!((f.area[0] - 7.0 * PI).abs() < 1e-12, "{}", f.area[0]);
        assert!((f.area[1] - 15.0 * PI).abs() < 1e-12, "{}", f.area[1]);
    }

    #[test]
    fn coordinate_differences_are_taken_in_single_precision() {
        let points = [[0.1, 0.2, 0.3, 1.0], [40.7, -3.3, 7.1, 1.0]];
        let p = single_precision(&points);
        let d = |k: usize| (p[1][k] as f32 - p[0][k] as f32) as f64;
        let expected = (d(0) * d(0) + d(1) * d(1) + d(2) * d(2)).sqrt();
        assert_eq!(arc_lengths(&p)[1], expected);
        let exact: f64 = (0..3)
            .map(|k| (p[1][k] - p[0][k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert_ne!(expected, exact, "the case must tell the two apart");
    }
}
