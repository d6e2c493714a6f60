TITLE A noisy leak with a RANDOM stream and a STATE

COMMENT
Its RANDOM variable and its STATE make NEURON 9 use up one stream number when it loads the
mechanism (models/validation/random123_state): the streams of every instance come after it.
ENDCOMMENT

NEURON {
    SUFFIX rnoise
    NONSPECIFIC_CURRENT i
    RANGE g, e, amp, q
    RANDOM z
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    (S) = (siemens)
}

PARAMETER {
    g = 1e-4 (S/cm2)
    e = -70 (mV)
    amp = 0.5 (1)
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
    i = g * (1 + amp * q) * s * (v - e)
}

DERIVATIVE decay {
    s' = (1 - s) / 5
}

AFTER SOLVE {
    q = random_uniform(z)
}
