TITLE Burster: an artificial cell that answers an input with a burst of events

COMMENT
Written for sinew's validation suite. An input event with positive weight starts a burst of
nspike events spaced isi ms apart, the first isi ms after the input; inputs during a burst are
ignored. The burst is timed entirely by self-events (net_send with flag 1).
ENDCOMMENT

NEURON {
    ARTIFICIAL_CELL Burster
    RANGE nspike, isi, count, busy
}

PARAMETER {
    nspike = 3
    isi = 2 (ms)
}

ASSIGNED {
    count
    busy
}

INITIAL {
    count = 0
    busy = 0
}

NET_RECEIVE(w) {
    if (flag == 0) {
        if (w > 0 && busy == 0) {
            busy = 1
            count = 0
            net_send(isi, 1)
        }
    } else if (flag == 1) {
        count = count + 1
        net_event(t)
        if (count < nspike) {
            net_send(isi, 1)
        } else {
            busy = 0
        }
    }
}
