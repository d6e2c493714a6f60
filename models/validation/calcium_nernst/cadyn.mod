TITLE cadyn: calcium entry into a thin shell and first-order removal

COMMENT
Written for sinew's validation suite. The calcium current ica fills a shell of the given depth
under the membrane; a pump returns cai to cainf with time constant taur:
    cai' = -ica/(2 F depth) * 1e4 + (cainf - cai)/taur
(1e4 converts mA/cm2 / (C/mol * um) to mM/ms). Because this mechanism WRITEs cai while the
channel only reads eca, NEURON recomputes eca by Nernst every step.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (mM) = (milli/liter)
    (um) = (micron)
    FARADAY = (faraday) (coulomb)
}

NEURON {
    SUFFIX cadyn
    USEION ca READ ica WRITE cai
    RANGE depth, taur, cainf
}

PARAMETER {
    depth = 0.1 (um)
    taur = 20 (ms)
    cainf = 1e-4 (mM)
}

STATE {
    cai (mM)
}

ASSIGNED {
    ica (mA/cm2)
}

INITIAL {
    cai = cainf
}

BREAKPOINT {
    SOLVE shell METHOD cnexp
}

DERIVATIVE shell {
    cai' = -(10000)*ica/(2*FARADAY*depth) + (cainf - cai)/taur
}
