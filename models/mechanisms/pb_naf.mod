TITLE Purvis-Butera (2005) hypoglossal motoneuron: fast sodium current I_NaF

COMMENT
I_NaF = gbar m^3 h (v - e), whole-cell model of Purvis & Butera (2005) as restated in sinew
docs/paper-mechanisms.md, 1.3. Densities: whole-cell uS x 0.025 = S/cm2 for the
4000 um2 single compartment (0.7 uS -> 0.0175 S/cm2).
The reversal potential is this mechanism's own parameter (NONSPECIFIC_CURRENT), so NEURON's
na-ion rules never change it.
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX pb_naf
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, i
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
}

PARAMETER {
    gbar = 0.0175 (S/cm2)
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
    i = gbar * m * m * m * h * (v - e)
}

DERIVATIVE gates {
    rates(v)
    m' = (minf - m) / mtau
    h' = (hinf - h) / htau
}

PROCEDURE rates(v (mV)) {
    UNITSOFF
    minf = 1 / (1 + exp(-(v + 36) / 8.5))
    mtau = 0.1
    hinf = 1 / (1 + exp((v + 44.1) / 7))
    htau = 3.5 / (exp((v + 35) / 4) + exp(-(v + 35) / 25)) + 1
    UNITSON
}
