"""Writes cell.swc: a synthetic morphology (not a real neuron) for tests/neuron_export.rs.

A NeuroMorpho three-point soma (radius 8 µm), two basal dendrites that each branch once, an apical
dendrite with a branch, and an axon; radii taper along every branch. Run: python make_cell.py
"""

import math

rows = [(1, 1, 0.0, 0.0, 0.0, 8.0, -1), (2, 1, 0.0, -8.0, 0.0, 8.0, 1), (3, 1, 0.0, 8.0, 0.0, 8.0, 1)]


def branch(kind, parent, start, direction, length, r0, r1, n):
    """n points from `start` along `direction` (a unit-free vector), radius r0 -> r1."""
    norm = math.sqrt(sum(c * c for c in direction))
    d = [c / norm for c in direction]
    last = parent
    for k in range(1, n + 1):
        f = k / n
        p = [round(s + c * length * f, 3) for s, c in zip(start, d)]
        # a gentle wiggle so that the branch is not a straight line
        p[2] = round(p[2] + 1.5 * math.sin(3.0 * f), 3)
        r = round(r0 + (r1 - r0) * f, 4)
        rows.append((len(rows) + 1, kind, p[0], p[1], p[2], r, last))
        last = len(rows)
    return last, p


# basal dendrite 1, branching in two
end, p = branch(3, 1, (8.0, 0.0, 0.0), (1.0, 0.3, 0.0), 60.0, 1.6, 1.1, 6)
branch(3, end, p, (1.0, 1.0, 0.2), 80.0, 0.9, 0.4, 8)
branch(3, end, p, (1.0, -0.8, -0.1), 70.0, 0.8, 0.35, 7)
# basal dendrite 2, branching in two
end, p = branch(3, 1, (-8.0, 0.0, 0.0), (-1.0, -0.2, 0.1), 50.0, 1.4, 1.0, 5)
branch(3, end, p, (-1.0, 0.7, 0.0), 90.0, 0.8, 0.3, 9)
branch(3, end, p, (-0.6, -1.0, 0.3), 60.0, 0.7, 0.3, 6)
# apical dendrite with one branch
end, p = branch(4, 1, (0.0, 8.0, 0.0), (0.05, 1.0, 0.0), 120.0, 2.0, 1.2, 10)
branch(4, end, p, (0.3, 1.0, 0.0), 100.0, 1.0, 0.5, 8)
branch(4, end, p, (-0.8, 1.0, 0.2), 80.0, 0.8, 0.4, 6)
# axon
branch(2, 1, (0.0, -8.0, 0.0), (0.0, -1.0, 0.05), 200.0, 0.6, 0.4, 12)

with open("cell.swc", "w") as f:
    f.write("# synthetic test morphology written by make_cell.py (not a real neuron)\n")
    for r in rows:
        f.write(" ".join(str(v) for v in r) + "\n")
