TITLE qif: a quadratic integrate-and-fire point process that resets the membrane in NET_RECEIVE

COMMENT
Written for sinew's validation suite. The point process adds a quadratic current to the section
it sits on; WATCH arms a threshold crossing, and its NET_RECEIVE (flag 2) emits a spike and resets
the node's membrane potential with `v = vreset` (NEURON writes v back to the node at the end of
NET_RECEIVE). Input events (flag 0) kick v up by the weight. An adaptation variable w uses
derivimplicit.
ENDCOMMENT

NEURON {
    POINT_PROCESS qif
    RANGE vreset, vpeak, vt, k, c, a, b, jump, w
    NONSPECIFIC_CURRENT i
}

UNITS {
    (mV) = (millivolt)
    (nA) = (nanoamp)
}

PARAMETER {
    vreset = -70 (mV)
    vpeak = 20 (mV)
    vt = -55 (mV)
    k = 0.0004 (nA/mV2)
    a = 0.05 (/ms)
    b = 0.002 (nA/mV)
    jump = 0.05 (nA)
}

ASSIGNED {
    v (mV)
    i (nA)
}

STATE {
    w (nA)
}

INITIAL {
    w = 0
    net_send(0, 1)
}

BREAKPOINT {
    SOLVE adapt METHOD derivimplicit
    i = -k*(v - vreset)*(v - vt) + w
}

DERIVATIVE adapt {
    w' = a*(b*(v - vreset) - w)
}

NET_RECEIVE (kick (mV)) {
    if (flag == 1) {
        WATCH (v > vpeak) 2
    } else if (flag == 2) {
        net_event(t)
        v = vreset
        w = w + jump
    } else {
        v = v + kick
    }
}
