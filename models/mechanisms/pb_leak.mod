TITLE Purvis-Butera (2005) hypoglossal motoneuron: leak current

COMMENT
I_leak = g (v - e); sinew docs/paper-mechanisms.md, 1.3.
Whole-cell 0.005 uS -> 1.25e-4 S/cm2 on the 4000 um2 compartment; e = -50 mV.
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX pb_leak
    NONSPECIFIC_CURRENT i
    RANGE g, e, i
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
}

PARAMETER {
    g = 1.25e-4 (S/cm2)
    e = -50 (mV)
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
}

BREAKPOINT {
    i = g * (v - e)
}
