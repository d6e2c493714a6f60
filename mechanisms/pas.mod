TITLE pas: passive leak

COMMENT
sinew's version of NEURON's built-in passive membrane: a constant conductance g in series with
a reversal potential e. NEURON's defaults are g = 0.001 S/cm2 and e = -70 mV.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

NEURON {
    SUFFIX pas
    NONSPECIFIC_CURRENT i
    RANGE g, e
}

PARAMETER {
    g = 0.001 (S/cm2) <0, 1e9>
    e = -70 (mV)
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
}

BREAKPOINT {
    i = g*(v - e)
}
