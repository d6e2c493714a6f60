TITLE Purvis-Butera (2005) hypoglossal motoneuron: persistent sodium current I_NaP

COMMENT
I_NaP = gbar m h (v - e); sinew docs/paper-mechanisms.md, 1.3.
Whole-cell 0.05 uS -> 0.00125 S/cm2 on the 4000 um2 compartment. Own reversal potential.
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX pb_nap
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, i
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
}

PARAMETER {
    gbar = 0.00125 (S/cm2)
    e = 60 (mV)
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
    minf (1)
    hinf (1)
    mtau (ms)
    htau (ms)
}

STATE {
    m
    h
}

INITIAL {
    rates(v)
    m = minf
    h = hinf
}

BREAKPOINT {
    SOLVE gates METHOD cnexp
    i = gbar * m * h * (v - e)
}

DERIVATIVE gates {
    rates(v)
    m' = (minf - m) / mtau
    h' = (hinf - h) / htau
}

PROCEDURE rates(v (mV)) {
    UNITSOFF
    minf = 1 / (1 + exp(-(v + 47.1) / 4.1))
    mtau = 0.1
    hinf = 1 / (1 + exp((v + 65) / 5))
    htau = 150
    UNITSON
}
