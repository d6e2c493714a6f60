TITLE kmarkov: a four-state potassium channel started at its steady state (STEADYSTATE sparse)

COMMENT
Written for sinew's validation suite. A linear scheme (nocmodl's _linmat 1): NEURON's
STEADYSTATE sparse runs its full sparse iteration once with dt = 1e9, which stops when the summed
absolute change is at most 1e-6, so the starting states carry that iteration's error; the channel
then steps with METHOD sparse (one update per step).
ENDCOMMENT

NEURON {
    SUFFIX kmarkov
    USEION k READ ek WRITE ik
    RANGE gbar
}

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

PARAMETER {
    gbar = 0.01 (S/cm2)
}

ASSIGNED {
    v (mV)
    ek (mV)
    ik (mA/cm2)
    a1 (/ms)
    b1 (/ms)
    a2 (/ms)
    b2 (/ms)
}

STATE {
    c1
    c2
    o
    inact
}

BREAKPOINT {
    SOLVE gating METHOD sparse
    ik = gbar*o*(v - ek)
}

INITIAL {
    SOLVE gating STEADYSTATE sparse
}

PROCEDURE rates(v (mV)) {
    a1 = 0.4*exp((v + 40)/18)
    b1 = 0.12*exp(-(v + 40)/25)
    a2 = 0.9*exp((v + 30)/20)
    b2 = 0.2*exp(-(v + 30)/30)
}

KINETIC gating {
    rates(v)
    ~ c1 <-> c2 (a1, b1)
    ~ c2 <-> o (a2, b2)
    ~ o <-> inact (0.02, 0.005)
    CONSERVE c1 + c2 + o + inact = 1
}
