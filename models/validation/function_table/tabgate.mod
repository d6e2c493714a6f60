TITLE tabgate: a gated leak whose steady state and time constant are FUNCTION_TABLEs

COMMENT
Written for sinew's validation suite. The model file supplies minf(v) as points and tau(v) as
points from a CSV file; scale is a constant table. NEURON users fill them with table_minf_tabgate
and friends.
ENDCOMMENT

NEURON {
    SUFFIX tabgate
    NONSPECIFIC_CURRENT i
    RANGE g, e
}

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
}

PARAMETER {
    g = 0.002 (S/cm2)
    e = -80 (mV)
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
}

STATE {
    m
}

FUNCTION_TABLE minf(v (mV))
FUNCTION_TABLE tau(v (mV)) (ms)
FUNCTION_TABLE scale(v (mV))

INITIAL {
    m = minf(v)
}

BREAKPOINT {
    SOLVE states METHOD cnexp
    i = g * scale(v) * m * (v - e)
}

DERIVATIVE states {
    m' = (minf(v) - m) / tau(v)
}
