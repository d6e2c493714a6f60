TITLE IClamp: rectangular current pulse

COMMENT
sinew's version of NEURON's built-in current clamp. From t = del for a duration dur it injects
amp nA into the segment; outside that window it injects nothing. The current is an electrode
current: positive amp depolarises.

The at_time calls tell a variable-step integrator about the two discontinuities; with the fixed
step they change nothing (they only return whether the step crosses the time), so the pulse
starts at the first current evaluation whose time t + dt/2 is at or after del.
ENDCOMMENT

UNITS {
    (nA) = (nanoamp)
}

NEURON {
    POINT_PROCESS IClamp
    RANGE del, dur, amp, i
    ELECTRODE_CURRENT i
}

PARAMETER {
    del (ms)
    dur (ms) <0, 1e9>
    amp (nA)
}

ASSIGNED {
    i (nA)
}

INITIAL {
    i = 0
}

BREAKPOINT {
    at_time(del)
    at_time(del + dur)
    if (t < del + dur && t >= del) {
        i = amp
    } else {
        i = 0
    }
}
