TITLE lagfb: a delayed feedback current through LAG

COMMENT
Written for sinew's validation suite. The current is driven by the membrane potential as it was tau
ms ago (LAG in BREAKPOINT, so the history is recorded by the current evaluation, twice per step at
the same t, as NEURON's nrn_cur calls it).
ENDCOMMENT

NEURON {
    SUFFIX lagfb
    NONSPECIFIC_CURRENT i
    RANGE g, e, tau, vd
}

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
}

PARAMETER {
    g = 0.0005 (S/cm2)
    e = -65 (mV)
    tau = 1.3 (ms)
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
    vd (mV)
    vnow (mV)
}

BREAKPOINT {
    vnow = v
    LAG vnow BY tau
    vd = lag_vnow_tau
    i = g * (vd - e)
}
