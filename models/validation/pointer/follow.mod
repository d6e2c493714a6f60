TITLE follow: a density mechanism that low-pass filters a variable read through a POINTER

COMMENT
Written for sinew's validation suite. lp relaxes towards the pointed-to variable src with time
constant tau; copy holds src as seen in the state update. No membrane current.
ENDCOMMENT

NEURON {
    SUFFIX follow
    POINTER src
    RANGE tau, lp, copy
}

PARAMETER {
    tau = 2 (ms)
}

ASSIGNED {
    src
    copy
}

STATE {
    lp
}

INITIAL {
    lp = src
    copy = src
}

BREAKPOINT {
    SOLVE relax METHOD cnexp
    copy = src
}

DERIVATIVE relax {
    lp' = (src - lp)/tau
}
