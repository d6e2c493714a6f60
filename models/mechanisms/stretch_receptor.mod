TITLE Length receptor gate of the Yu-Thomas (2021) sensory feedback

COMMENT
f(L) = 1 - 0.5 tanh((L - x10)/Lslope), the "contraction-activated" receptor used in the closed loop
(sinew docs/paper-mechanisms.md, 1.5): f rises as the muscle shortens.
L (length units = mm; 50 at rest) is set from outside before every step (the linking code maps the
MuJoCo tendon length: L = 50 + 1000 (l - l0)). f is read by ml_halfcentre of the contralateral
neuron through a POINTER. f is refreshed in INITIAL and once per step during the state update.
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX stretch_receptor
    RANGE L, f, x10, Lslope
}

PARAMETER {
    L = 50 (1)          : muscle length, written from outside
    x10 = 0 (1)         : receptor half point
    Lslope = 200 (1)    : receptor slope
}

ASSIGNED {
    f (1)
}

INITIAL {
    f = gate(L)
}

BREAKPOINT {
    f = gate(L)
}

FUNCTION gate(x) {
    gate = 1 - 0.5 * tanh((x - x10) / Lslope)
}
