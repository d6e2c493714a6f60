TITLE Purvis-Butera (2005) hypoglossal motoneuron: hyperpolarisation-activated current I_h

COMMENT
I_h = gbar m (v - e); sinew docs/paper-mechanisms.md, 1.3.
Whole-cell 0.005 uS -> 1.25e-4 S/cm2 on the 4000 um2 compartment. Own reversal potential (-38.8 mV).
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX pb_h
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, i
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
}

PARAMETER {
    gbar = 1.25e-4 (S/cm2)
    e = -38.8 (mV)
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
    minf (1)
    mtau (ms)
}

STATE {
    m
}

INITIAL {
    rates(v)
    m = minf
}

BREAKPOINT {
    SOLVE gates METHOD cnexp
    i = gbar * m * (v - e)
}

DERIVATIVE gates {
    rates(v)
    m' = (minf - m) / mtau
}

PROCEDURE rates(v (mV)) {
    UNITSOFF
    minf = 1 / (1 + exp((v + 79.8) / 5.3))
    mtau = 475 / (exp((v + 70) / 11) + exp(-(v + 70) / 11)) + 50
    UNITSON
}
