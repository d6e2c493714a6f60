TITLE IntFire1: leaky integrate-and-fire cell driven by events

COMMENT
sinew's version of NEURON's built-in IntFire1, an artificial cell. The state m decays towards 0
with time constant tau between inputs; it is updated analytically only when an event arrives
(so nothing is integrated per step). Each input adds its weight; when m exceeds 1 the cell fires
(net_event), holds m = 2 and ignores inputs for refrac ms, ended by a self-event with flag 1.
ENDCOMMENT

NEURON {
    ARTIFICIAL_CELL IntFire1
    RANGE tau, refrac, m
}

PARAMETER {
    tau = 10 (ms)
    refrac = 5 (ms)
}

ASSIGNED {
    m
    t0 (ms)
    refractory
}

INITIAL {
    m = 0
    t0 = t
    refractory = 0
}

NET_RECEIVE(w) {
    if (refractory == 0) {
        : decay from the last update to now, then add the input
        m = m*exp(-(t - t0)/tau)
        t0 = t
        m = m + w
        if (m > 1) {
            refractory = 1
            m = 2
            net_send(refrac, refractory)
            net_event(t)
        }
    } else if (flag == 1) {
        : end of the refractory period
        t0 = t
        refractory = 0
        m = 0
    }
}

: m as it is now, for display: decayed while integrating; 2 then -1 while refractory.
FUNCTION M() {
    if (refractory == 0) {
        M = m*exp(-(t - t0)/tau)
    } else if (refractory == 1) {
        if (t - t0 < 0.5) {
            M = 2
        } else {
            M = -1
        }
    }
}
