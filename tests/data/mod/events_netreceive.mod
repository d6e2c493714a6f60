: Test file for the sinew parser: an event-driven point process with WATCH,
: FOR_NETCONS, INITIAL inside NET_RECEIVE, printf with strings, VERBATIM,
: BEFORE/AFTER blocks, PROTECT and MUTEXLOCK.

NEURON {
    POINT_PROCESS EventTest
    RANGE tau, e, i, thresh, nspike
    GLOBAL total
    NONSPECIFIC_CURRENT i
    THREADSAFE
}

UNITS {
    (nA) = (nanoamp)
    (mV) = (millivolt)
    (uS) = (microsiemens)
}

PARAMETER {
    tau = 0.1 (ms) <1e-9,1e9>
    e = 0 (mV)
    thresh = -20 (mV)
    refrac = 2 (ms)
}

ASSIGNED {
    v (mV)
    i (nA)
    nspike
    total
    tlast (ms)
}

STATE { g (uS) }

INITIAL {
    g = 0
    nspike = 0
    tlast = -1e9
    net_send(0, 1)
}

BEFORE BREAKPOINT {
    if (g < 0) { g = 0 }
}

AFTER SOLVE {
    if (g > 1e3) {
        printf("EventTest: g = %g is very large at t = %g\n", g, t)
    }
}

BREAKPOINT {
    SOLVE state METHOD cnexp
    i = g*(v - e)
}

DERIVATIVE state {
    g' = -g/tau
}

NET_RECEIVE(weight (uS), count, tsyn (ms)) {
    INITIAL {
        count = 0
        tsyn = t
    }
    if (flag == 0) {
        g = g + weight
        count = count + 1
        tsyn = t
        PROTECT total = total + 1
        MUTEXLOCK
        nspike = nspike + 1
        MUTEXUNLOCK
    } else if (flag == 1) {
        WATCH (v > thresh) 2
    } else if (flag == 2) {
        if (t - tlast > refrac) {
            net_event(t)
            tlast = t
        }
        FOR_NETCONS(w, c, ts) {
            c = 0
        }
        net_send(refrac, 3)
    } else {
        WATCH (v > thresh) 2, (v < thresh - 10) 4
    }
}

FUNCTION count_events() {
    count_events = nspike
}

VERBATIM
/* opaque C kept as text: braces { } and colons : are not parsed */
static int helper(double x) { return x > 0 ? 1 : 0; }
ENDVERBATIM

PROCEDURE hello() {
VERBATIM
    printf("hello from VERBATIM\n");
ENDVERBATIM
}
