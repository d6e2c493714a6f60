: A density current switched on in three steps: an array parameter (amp, on) set from model.toml
: as a list of its elements, and a per-segment scale.
NEURON {
    SUFFIX steps
    NONSPECIFIC_CURRENT i
    RANGE amp, on, scale
}

UNITS {
    (mA) = (milliamp)
}

PARAMETER {
    amp[3] (mA/cm2)
    on[3] (ms)
    scale = 1 (1)
}

ASSIGNED {
    i (mA/cm2)
}

BREAKPOINT {
    LOCAL k
    i = 0
    FROM k = 0 TO 2 {
        if (t >= on[k]) {
            i = i - scale * amp[k]
        }
    }
}
