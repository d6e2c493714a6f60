TITLE Purvis-Butera (2005) hypoglossal motoneuron: A-type potassium current I_A

COMMENT
I_A = gbar m h (v - e); sinew docs/paper-mechanisms.md, 1.3.
Whole-cell 1.0 uS -> 0.025 S/cm2 on the 4000 um2 compartment. Own reversal potential (-80 mV).
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX pb_ka
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, i
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
}

PARAMETER {
    gbar = 0.025 (S/cm2)
    e = -80 (mV)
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
    minf = 1 / (1 + exp(-(v + 27) / 16))
    mtau = 1 / (exp((v + 40) / 5) + exp(-(v + 74) / 7.5)) + 0.37
    hinf = 1 / (1 + exp((v + 80) / 11))
    htau = 20
    UNITSON
}
