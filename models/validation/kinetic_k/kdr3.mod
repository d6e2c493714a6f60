TITLE kdr3: delayed-rectifier potassium channel as a three-state Markov scheme

COMMENT
Written for sinew's validation suite. Two identical independent gates give the scheme
    C1 <-> C2 <-> O   with rates (2a, b) and (a, 2b),
so that at steady state the open probability is (a/(a+b))^2. Solved as a KINETIC block with
CONSERVE (the last state's equation is replaced by the sum constraint). The initial state is
the analytic steady state for the initial potential.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

NEURON {
    SUFFIX kdr3
    USEION k READ ek WRITE ik
    RANGE gbar, g
}

PARAMETER {
    gbar = 0.03 (S/cm2)
    a0 = 0.1 (/ms)
    b0 = 0.1 (/ms)
    vhalf = -40 (mV)
    ka = 12 (mV)
    kb = 30 (mV)
}

STATE {
    c1
    c2
    o
}

ASSIGNED {
    v (mV)
    celsius (degC)
    ek (mV)
    ik (mA/cm2)
    g (S/cm2)
    a (/ms)
    b (/ms)
}

BREAKPOINT {
    SOLVE scheme METHOD sparse
    g = gbar*o
    ik = g*(v - ek)
}

INITIAL {
    LOCAL r
    rates(v)
    r = a/b
    c1 = 1/((1 + r)*(1 + r))
    c2 = 2*r/((1 + r)*(1 + r))
    o = r*r/((1 + r)*(1 + r))
}

KINETIC scheme {
    rates(v)
    ~ c1 <-> c2 (2*a, b)
    ~ c2 <-> o (a, 2*b)
    CONSERVE c1 + c2 + o = 1
}

PROCEDURE rates(v (mV)) {
    LOCAL q10
    q10 = 3^((celsius - 6.3)/10)
    a = q10*a0*exp((v - vhalf)/ka)
    b = q10*b0*exp(-(v - vhalf)/kb)
}
