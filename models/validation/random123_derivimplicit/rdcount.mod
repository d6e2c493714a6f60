TITLE rdcount: two coupled nonlinear states solved by derivimplicit, counting the block's runs

COMMENT
Written for sinew's validation suite. The block counts its runs in an ASSIGNED, so it cannot be
written out as expressions: every column of the Jacobian is NEURON's central difference, and the
block must run as often as nrn_newton_thread runs it (3 runs per state for each Jacobian, one after
every update, one after the loop).
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
}

NEURON {
    SUFFIX rdcount
    RANGE tau, calls
}

PARAMETER {
    tau = 5 (ms)
}

ASSIGNED {
    v (mV)
    calls
}

STATE {
    x
    m
}

INITIAL {
    x = 1
    m = 0.5
    calls = 0
}

BREAKPOINT {
    SOLVE st METHOD derivimplicit
}

DERIVATIVE st {
    calls = calls + 1
    x' = (0.02*(v + 65) - x)/tau + 0.1*m*m
    m' = (0.5 + 0.001*x - m*m*m)/tau
}
