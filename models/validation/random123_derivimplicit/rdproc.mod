TITLE rdproc: a derivimplicit block whose PROCEDURE counts the block's runs

COMMENT
Written for sinew's validation suite. count() reads and writes an ASSIGNED, so what the block
leaves depends on how often it runs: the block cannot be written out as expressions (although its
equation could be), every column of the Jacobian is NEURON's central difference, and the block
runs as often as nrn_newton_thread runs it.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
}

NEURON {
    SUFFIX rdproc
    RANGE calls
}

ASSIGNED {
    v (mV)
    calls
}

STATE {
    x
}

INITIAL {
    x = 1
    calls = 0
}

BREAKPOINT {
    SOLVE st METHOD derivimplicit
}

DERIVATIVE st {
    count()
    x' = (0.02*(v + 65) - x)/5
}

PROCEDURE count() {
    calls = calls + 1
}
