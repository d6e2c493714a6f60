: A parameter that INITIAL copies: shows whether a value played at t = 0 is in place before
: INITIAL (NEURON delivers the play events due at t = 0 before it), and one BREAKPOINT copies
: every step.
NEURON {
    SUFFIX pinit
    RANGE p, p_initial, p_step
}

PARAMETER {
    p = 1
}

ASSIGNED {
    p_initial
    p_step
}

INITIAL {
    p_initial = p
}

BREAKPOINT {
    p_step = p
}
