: A density current switched on in three steps: array parameters (amp, on) set from model.toml
: as lists of their elements, a per-segment scale, and a GLOBAL array (gain) set under [globals].
NEURON {
    SUFFIX steps
    NONSPECIFIC_CURRENT i
    RANGE amp, on, scale
    GLOBAL gain
}

UNITS {
    (mA) = (milliamp)
}

PARAMETER {
    amp[3] (mA/cm2)
    on[3] (ms)
    scale = 1 (1)
    gain[2] (1)
}

ASSIGNED {
    i (mA/cm2)
}

BREAKPOINT {
    LOCAL k
    i = 0
    FROM k = 0 TO 2 {
        if (t >= on[k]) {
            i = i - scale * amp[k] * (gain[0] + gain[1])
        }
    }
}
