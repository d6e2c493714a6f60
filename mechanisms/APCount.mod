TITLE APCount: counts the upward threshold crossings of v

COMMENT
sinew's version of NEURON's built-in APCount. Each time the membrane potential at the point goes
from below thresh to at or above it, n goes up by one and time becomes the present t. firing is 1
from such a crossing until v is below thresh again, so a potential that stays above thresh counts
once. The test runs once per time step after v has advanced (SOLVE ... METHOD after_cvode: in the
fixed step's state update, so time is the t at the end of the step) and once in INITIAL, which
first sets n and firing to 0 (time keeps its value until the first crossing); a v_init at or above
thresh counts at t = 0, as in NEURON.

NEURON's APCount can also append each crossing time to a Vector given with apc.record(vec) (C
code in the .mod file); sinew has no Vectors, so there is no record() here: a model.toml
[[spikes]] record of the segment with threshold = thresh gives the same times (NEURON's spike
times carry an extra 1e-10 ms).
ENDCOMMENT

NEURON {
    POINT_PROCESS APCount
    RANGE n, thresh, time, firing
}

UNITS {
    (mV) = (millivolt)
}

PARAMETER {
    n = 0
    thresh = -20 (mV)
    time (ms)
}

ASSIGNED {
    firing
    v (mV)
}

INITIAL {
    n = 0
    firing = 0
    check()
}

BREAKPOINT {
    SOLVE check METHOD after_cvode
}

PROCEDURE check() {
    if (v >= thresh) {
        if (firing == 0) {
            n = n + 1
            time = t
            firing = 1
        }
    } else {
        firing = 0
    }
}
