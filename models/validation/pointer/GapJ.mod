TITLE GapJ: one side of an ohmic gap junction

COMMENT
Written for sinew's validation suite. The potential on the other side is read through the
POINTER vgap, bound to the other cell's v; i = g*(v - vgap) nA. A junction between two cells
is two GapJ instances pointing at each other's potential.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (nA) = (nanoamp)
    (uS) = (microsiemens)
}

NEURON {
    POINT_PROCESS GapJ
    POINTER vgap
    NONSPECIFIC_CURRENT i
    RANGE g, i
}

PARAMETER {
    g = 0.01 (uS)
}

ASSIGNED {
    v (mV)
    vgap (mV)
    i (nA)
}

BREAKPOINT {
    i = g*(v - vgap)
}
