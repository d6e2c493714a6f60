TITLE selfgate: a gate whose rates depend on its own state through LOCALs, solved by derivimplicit

COMMENT
Written for sinew's validation suite. The steady state and time constant of q are computed into
LOCALs (and an ASSIGNED, inside an if/else) from q itself before q' is written, so the derivative
depends on q through them and not only through the q that q' reads directly. NEURON's Jacobian (a
central difference over the whole block) sees that dependence; sinew's symbolic Jacobian must too,
or its Newton iteration stops on a different iterate.
ENDCOMMENT

NEURON {
    SUFFIX selfgate
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, sat
}

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

PARAMETER {
    gbar = 0.002 (S/cm2)
    e = -80 (mV)
}

STATE {
    q
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
    sat (1)
}

INITIAL {
    q = 0.1
}

BREAKPOINT {
    SOLVE gate METHOD derivimplicit
    i = gbar*q*(v - e)
}

DERIVATIVE gate {
    LOCAL qinf, qtau
    qinf = 1/(1 + exp(-(v + 40 + 30*q)/4))
    qtau = 0.2 + 3*q*q
    if (q > 0.3) {
        sat = 1 + 2*(q - 0.3)
    } else {
        sat = 1
    }
    q' = sat*(qinf - q)/qtau
}
