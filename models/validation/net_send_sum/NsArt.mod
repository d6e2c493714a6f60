TITLE NsArt: an artificial cell that re-sends itself a self-event with a sum for its delay

COMMENT
Written for sinew's validation suite. nocmodl writes net_send's time as the text `t + <delay>`,
so C++ sums net_send(a + b, 1) as (t + a) + b and net_send(a - b + c, 1) as ((t + a) - b) + c,
while net_send((a + b), 1) keeps its parentheses: t + (a + b). The values in model.toml make the
two roundings differ at many of the events; `low` is the lowest 10 bits of the last event time's
mantissa, so a one-ulp difference shows as a difference of at least 1 in its trace.
ENDCOMMENT

NEURON {
    ARTIFICIAL_CELL NsArt
    RANGE a, b, c, form, n, low
}

PARAMETER {
    a = 0.1 (ms)
    b = 0.2 (ms)
    c = 0 (ms)
    form = 1
}

ASSIGNED {
    n
    low
}

INITIAL {
    n = 0
    low = 0
    if (form == 1) {
        net_send(a + b, 1)
    } else if (form == 2) {
        net_send(a - b + c, 1)
    } else {
        net_send((a + b), 1)
    }
}

NET_RECEIVE(w) {
    n = n + 1
    low = lowbits(t)
    net_event(t)
    if (form == 1) {
        net_send(a + b, 1)
    } else if (form == 2) {
        net_send(a - b + c, 1)
    } else {
        net_send((a + b), 1)
    }
}

FUNCTION lowbits(x) {
    LOCAL e
    e = pow(2, floor(log(x) / log(2)))
    lowbits = fmod(x / e * 4503599627370496, 1024)
}
