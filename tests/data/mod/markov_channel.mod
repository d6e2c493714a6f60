COMMENT
Test file for the sinew parser: a three-state Markov channel with stoichiometric
coefficients written both as "2 C" and "2C", and a FUNCTION with unit arguments.
ENDCOMMENT

NEURON { SUFFIX markovtest USEION na READ ena WRITE ina RANGE gbar, g }

UNITS { (mV) = (millivolt) (mA) = (milliamp) (S) = (siemens) }

PARAMETER {
    gbar = .12 (S/cm2) <0,1e9>
    a0 = 2 (/ms)
    b0 = 0.5 (1/ms)
    vhalf = -40 (mV)
    k = 5 (mV)
}

ASSIGNED { v (mV) ena (mV) ina (mA/cm2) g (S/cm2) kf (/ms) kb (/ms) }

STATE { C1 C2 O }

BREAKPOINT {
    SOLVE kin METHOD sparse
    g = gbar*O
    ina = g*(v - ena)
}

INITIAL { SOLVE kin STEADYSTATE sparse }

KINETIC kin {
    rates(v)
    ~ C1 <-> C2 (2*kf, kb)
    ~ 2C2 <-> O (kf, 2 * kb)
    ~ O -> (1e-3)
    CONSERVE C1 + C2 + O = 1
}

PROCEDURE rates(v (mV)) {
    UNITSOFF
    kf = a0*exp((v - vhalf)/k)
    kb = b0*exp(-(v - vhalf)/k)
    UNITSON
}

FUNCTION boltz(x (mV), xh (mV), s (mV)) (1) {
    boltz = 1/(1 + exp(-(x - xh)/s))
}
