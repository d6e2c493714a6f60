: A calcium pool that writes cai from ica: in its section eca follows Nernst.
NEURON {
    SUFFIX capool
    USEION ca READ ica WRITE cai
    RANGE tau, depth
}

UNITS {
    (mA) = (milliamp)
    (mM) = (milli/liter)
    (um) = (micron)
    FARADAY = (faraday) (coulomb)
}

PARAMETER {
    tau = 20 (ms)
    depth = 0.5 (um)
    cainf = 1e-4 (mM)
}

ASSIGNED {
    ica (mA/cm2)
}

STATE {
    cai (mM)
}

INITIAL {
    cai = cainf
}

BREAKPOINT {
    SOLVE state METHOD cnexp
}

DERIVATIVE state {
    cai' = -ica / (2 * FARADAY * depth) * 1e4 - (cai - cainf) / tau
}
