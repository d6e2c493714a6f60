TITLE cahva: high-voltage-activated calcium current driven by the Nernst potential

COMMENT
Written for sinew's validation suite. One activation gate, m^2 kinetics, ohmic with eca. The
channel reads eca (which NEURON derives from cai and cao) and writes ica.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

NEURON {
    SUFFIX cahva
    USEION ca READ eca WRITE ica
    RANGE gbar
}

PARAMETER {
    gbar = 0.002 (S/cm2)
}

STATE {
    m
}

ASSIGNED {
    v (mV)
    eca (mV)
    ica (mA/cm2)
    minf
    mtau (ms)
}

BREAKPOINT {
    SOLVE gate METHOD cnexp
    ica = gbar*m*m*(v - eca)
}

INITIAL {
    rates(v)
    m = minf
}

DERIVATIVE gate {
    rates(v)
    m' = (minf - m)/mtau
}

PROCEDURE rates(v (mV)) {
    minf = 1/(1 + exp(-(v + 20)/6))
    mtau = 0.5 + 2/(exp((v + 30)/15) + exp(-(v + 30)/15))
}
