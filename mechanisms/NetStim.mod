TITLE NetStim: a train of spike events

COMMENT
sinew's version of NEURON's built-in NetStim, an artificial cell. It emits `number` events, the
first at `start`, then every `interval` ms. With noise = f in (0, 1] each interval is
(1 - f)*interval plus an exponentially distributed part with mean f*interval, and the first
event comes on average at start + f*interval.

The random part draws from the RANDOM variable `ranvar`, a Random123 stream as in NEURON 9:
`random_negexp(ranvar)` gives NEURON's numbers, and INITIAL restarts the stream at sequence 0
(`seed(0)`, as NEURON's NetStim does), so noisy trains are NEURON's spike for spike. The stream's
ids are NEURON's defaults (1, 0, n), n counting the streams in the order NEURON makes them; the
model file's `random = { ranvar = [id1, id2, id3] }` sets them as `noiseFromRandom123(id1, id2,
id3)` does (docs/model-format.md).

Events arriving through a NetCon: a positive weight (re)starts a train that is off, a negative
weight stops the train. Self-events: flag 3 starts the train from INITIAL, flag 1 is a spike.
ENDCOMMENT

NEURON {
    ARTIFICIAL_CELL NetStim
    RANGE interval, number, start, noise
    THREADSAFE
    RANDOM ranvar
}

PARAMETER {
    interval = 10 (ms) <1e-9, 1e9>
    number = 10 <0, 1e9>
    start = 50 (ms)
    noise = 0 <0, 1>
}

ASSIGNED {
    event (ms)
    on
    ispike
}

INITIAL {
    seed(0)
    on = 0
    ispike = 0
    if (noise < 0) {
        noise = 0
    }
    if (noise > 1) {
        noise = 1
    }
    if (start >= 0 && number > 0) {
        on = 1
        : the random part of the first interval makes the mean first time start + noise*interval
        event = start + invl(interval) - interval*(1 - noise)
        if (event < 0) {
            event = 0
        }
        net_send(event, 3)
    }
}

PROCEDURE init_sequence(t (ms)) {
    if (number > 0) {
        on = 1
        event = 0
        ispike = 0
    }
}

: One interval: fixed, or a fixed part plus an exponential part.
FUNCTION invl(mean (ms)) (ms) {
    if (mean <= 0) {
        mean = 0.01
    }
    if (noise == 0) {
        invl = mean
    } else {
        invl = (1 - noise)*mean + noise*mean*erand()
    }
}

: Exponentially distributed with mean 1.
FUNCTION erand() {
    erand = random_negexp(ranvar)
}

PROCEDURE next_invl() {
    if (number > 0) {
        event = invl(interval)
    }
    if (ispike >= number) {
        on = 0
    }
}

NET_RECEIVE(w) {
    if (flag == 0) {
        if (w > 0 && on == 0) {
            init_sequence(t)
            next_invl()
            event = event - interval*(1 - noise)
            net_send(event, 1)
        } else if (w < 0) {
            on = 0
        }
    }
    if (flag == 3) {
        if (on == 1) {
            init_sequence(t)
            net_send(0, 1)
        }
    }
    if (flag == 1 && on == 1) {
        ispike = ispike + 1
        net_event(t)
        next_invl()
        if (on == 1) {
            net_send(event, 1)
        }
    }
}

: Restarts the stream at x = seq * 4 + which (NEURON's seed procedure).
PROCEDURE seed(x) {
    random_setseq(ranvar, x)
}
