TITLE A noisy leak with three RANDOM streams and a STATE

COMMENT
Three RANDOM variables and a STATE: NEURON 9.0.2 uses up one stream number per RANDOM variable
when it loads the mechanism (models/validation/random123_state_vars), so with this mechanism loaded
every instance's streams come after three numbers.
ENDCOMMENT

NEURON {
    SUFFIX rtriple
    NONSPECIFIC_CURRENT i
    RANGE g, e, q
    RANDOM z1, z2, z3
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
}

PARAMETER {
    g = 1e-4 (S/cm2)
    e = -70 (mV)
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
    q (1)
}

STATE {
    s (1)
}

INITIAL {
    s = 1
    q = 0
}

BREAKPOINT {
    SOLVE decay METHOD cnexp
    i = g * (1 + q) * s * (v - e)
}

DERIVATIVE decay {
    s' = (1 - s) / 5
}

AFTER SOLVE {
    q = random_uniform(z1) + 10 * random_uniform(z2) + 100 * random_uniform(z3)
}
