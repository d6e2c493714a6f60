TITLE cdiff: a substance that diffuses along the cell and binds slowly

COMMENT
Written for sinew's validation suite. c starts at cstart (per section), diffuses longitudinally
with coefficient D (um2/ms) through the cross-section (diam^2, the pi/4 cancels against the
COMPARTMENT volume diam^2), and is bound to b at rate kf. No membrane current.
ENDCOMMENT

NEURON {
    SUFFIX cdiff
    RANGE D, kf, kb, cstart
}

UNITS {
    (mM) = (milli/liter)
    (um) = (micron)
}

PARAMETER {
    D = 0.6 (um2/ms)
    kf = 0.01 (/ms)
    kb = 0.002 (/ms)
    cstart = 0 (mM)
}

ASSIGNED {
    diam (um)
}

STATE {
    c (mM)
    b (mM)
}

INITIAL {
    c = cstart
    b = 0
}

BREAKPOINT {
    SOLVE bind METHOD sparse
}

KINETIC bind {
    COMPARTMENT diam*diam {c b}
    LONGITUDINAL_DIFFUSION D*diam*diam {c}
    ~ c <-> b (kf, kb)
}
