TITLE stdpsyn: an exponential synapse that strengthens all its inputs on every event

COMMENT
Written for sinew's validation suite. On each event g jumps by the delivering NetCon's weight,
then FOR_NETCONS adds dw to the weight of every NetCon targeting this synapse and counts the
visits in the NetCon's second argument.
ENDCOMMENT

NEURON {
    POINT_PROCESS stdpsyn
    RANGE tau, e, i, dw
    NONSPECIFIC_CURRENT i
}

UNITS {
    (nA) = (nanoamp)
    (mV) = (millivolt)
    (uS) = (microsiemens)
}

PARAMETER {
    tau = 3 (ms)
    e = 0 (mV)
    dw = 0.0005 (uS)
}

ASSIGNED {
    v (mV)
    i (nA)
}

STATE {
    g (uS)
}

INITIAL {
    g = 0
}

BREAKPOINT {
    SOLVE state METHOD cnexp
    i = g * (v - e)
}

DERIVATIVE state {
    g' = -g / tau
}

NET_RECEIVE(w (uS), visits) {
    g = g + w
    FOR_NETCONS(w1 (uS), n1) {
        w1 = w1 + dw
        n1 = n1 + 1
    }
}
