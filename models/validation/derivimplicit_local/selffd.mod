TITLE selffd: a gate whose rate PROCEDURE reads the state itself, solved by derivimplicit

COMMENT
Written for sinew's validation suite. rates() reads r from the instance, so the derivative depends
on r through what rates() assigns; this is not an expression sinew writes out, and its Jacobian
column is NEURON's central difference over the whole block.
ENDCOMMENT

NEURON {
    SUFFIX selffd
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, rinf, rtau
}

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

PARAMETER {
    gbar = 0.001 (S/cm2)
    e = -70 (mV)
}

STATE {
    r
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
    rinf (1)
    rtau (ms)
}

INITIAL {
    r = 0.2
}

BREAKPOINT {
    SOLVE gate METHOD derivimplicit
    i = gbar*r*(v - e)
}

DERIVATIVE gate {
    rates()
    r' = (rinf - r)/rtau
}

PROCEDURE rates() {
    rinf = 1/(1 + exp(-(v + 50 + 25*r)/5))
    rtau = 0.1 + 2*r*r
}
