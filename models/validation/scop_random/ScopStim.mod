COMMENT
A NetStim-like artificial cell on the older random functions: exponential intervals from exprand
(mean `interval`), the first after `start`; a cell with `reseed` > 0 calls set_seed(reseed) at
its fifth event.
ENDCOMMENT

NEURON {
    ARTIFICIAL_CELL ScopStim
    RANGE start, interval, reseed, count
}

PARAMETER {
    start = 1 (ms)
    interval = 5 (ms)
    reseed = 0
}

ASSIGNED {
    count
}

INITIAL {
    count = 0
    net_send(start + exprand(interval), 1)
}

NET_RECEIVE (w) {
    if (flag == 1) {
        count = count + 1
        net_event(t)
        if (reseed > 0 && count == 5) {
            set_seed(reseed)
        }
        net_send(exprand(interval), 1)
    }
}
