TITLE bufss: a calcium buffer started at its steady state (nonlinear STEADYSTATE sparse)

COMMENT
Written for sinew's validation suite. ca + B <-> CaB is nonlinear, so NEURON's STEADYSTATE sparse
takes single updates with dt = 1e9, sets states below -1e-6 to 0 and retries (up to 7 times), and
runs the full iteration once every state is above that. The buffer sees a constant influx and a
first-order removal of its own calcium (it does not touch the ion).
ENDCOMMENT

NEURON {
    SUFFIX bufss
    RANGE influx, Btot
}

UNITS {
    (molar) = (1/liter)
    (mM) = (millimolar)
}

PARAMETER {
    influx = 2e-4 (mM/ms)
    kdec = 0.5 (/ms)
    kon = 20 (/ms mM)
    koff = 0.01 (/ms)
    Btot = 0.05 (mM)
}

STATE {
    cab (mM)
    B (mM)
    CaB (mM)
}

BREAKPOINT {
    SOLVE binding METHOD sparse
}

INITIAL {
    cab = 0
    B = Btot
    CaB = 0
    SOLVE binding STEADYSTATE sparse
}

KINETIC binding {
    ~ cab << (influx*(1 + 0.01*(v + 65)))
    ~ cab -> (kdec)
    ~ cab + B <-> CaB (kon, koff)
    CONSERVE B + CaB = Btot
}
