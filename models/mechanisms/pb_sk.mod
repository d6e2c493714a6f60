TITLE Purvis-Butera (2005) hypoglossal motoneuron: calcium-activated potassium current I_SK

COMMENT
I_SK = gbar z^2 (v - e), z' = (zinf([Ca]) - z)/tau_z, zinf = 1/(1 + (kd/[Ca])^2), kd = 0.003 mM,
tau_z = 1 ms (sinew docs/paper-mechanisms.md, 1.3). [Ca] is the pool pbcai of pb_ca (private ion
"pbca", read only). Whole-cell 0.3 uS -> 0.0075 S/cm2 on the 4000 um2 compartment; own e = -80 mV.
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX pb_sk
    USEION pbca READ pbcai VALENCE 2
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, i, kd, ztau
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
    (mM) = (milli/liter)
}

PARAMETER {
    gbar = 0.0075 (S/cm2)
    e = -80 (mV)
    kd = 0.003 (mM)
    ztau = 1 (ms)
}

ASSIGNED {
    v (mV)
    pbcai (mM)
    i (mA/cm2)
    zinf (1)
}

STATE {
    z
}

INITIAL {
    rates(pbcai)
    z = zinf
}

BREAKPOINT {
    SOLVE gates METHOD cnexp
    i = gbar * z * z * (v - e)
}

DERIVATIVE gates {
    rates(pbcai)
    z' = (zinf - z) / ztau
}

PROCEDURE rates(c (mM)) {
    if (c > 0) {
        zinf = 1 / (1 + (kd / c)^2)
    } else {
        zinf = 0
    }
}
