TITLE Purvis-Butera (2005) hypoglossal motoneuron: delayed-rectifier potassium current I_K

COMMENT
I_K = gbar n^4 (v - e); sinew docs/paper-mechanisms.md, 1.3.
Whole-cell 1.3 uS -> 0.0325 S/cm2 on the 4000 um2 compartment. Own reversal potential (-80 mV).
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX pb_kdr
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, i
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
}

PARAMETER {
    gbar = 0.0325 (S/cm2)
    e = -80 (mV)
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
    ninf (1)
    ntau (ms)
}

STATE {
    n
}

INITIAL {
    rates(v)
    n = ninf
}

BREAKPOINT {
    SOLVE gates METHOD cnexp
    i = gbar * n * n * n * n * (v - e)
}

DERIVATIVE gates {
    rates(v)
    n' = (ninf - n) / ntau
}

PROCEDURE rates(v (mV)) {
    UNITSOFF
    ninf = 1 / (1 + exp(-(v + 30) / 25))
    ntau = 2.5 / (exp((v + 30) / 40) + exp(-(v + 30) / 50)) + 0.01
    UNITSON
}
