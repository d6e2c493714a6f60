TITLE IntFire2: leaky integrate-and-fire cell with a decaying synaptic current

COMMENT
sinew's version of NEURON's built-in IntFire2, an artificial cell. The "membrane potential" m
integrates the total current i with time constant taum,

    taum dm/dt = i - m,        taus di/dt = ib - i,

so i relaxes towards the constant bias ib with time constant taus (taus > taum: the synaptic
current decays slowly compared with m). An input event of weight w makes i jump by w. Between
events both are known in closed form, so nothing is integrated per step: m and i are brought up
to date when an event arrives, and the time at which m will reach 1 is computed from the closed
form and kept as the one outstanding self-event (flag 1). When it arrives the cell fires
(net_event), m is set back to 0 and i goes on decaying (firing does not change it).

With s = i - ib the synaptic part and a = taus/(taus - taum), after a time d

    i(d) = ib + s exp(-d/taus)
    m(d) = ib + (m - ib - a s) exp(-d/taum) + a s exp(-d/taus).

The firing time is the first d > 0 with m(d) = 1: a Newton iteration kept inside a bracket that
holds the root (bisection where a Newton step would leave it), run to the last bits. When m never
gets to 1 the self-event waits 1e9 ms.

M() and I() are m and i as they are at the present time (for display); m and i themselves change
only at events. A taus not above taum is made taum + 0.1 ms in INITIAL, as NEURON's IntFire2 does
(the parameter itself changes).
ENDCOMMENT

NEURON {
    ARTIFICIAL_CELL IntFire2
    RANGE taus, taum, ib, i, m
}

PARAMETER {
    taus = 20 (ms)
    taum = 10 (ms)
    ib = 0
}

ASSIGNED {
    i
    m
    t0 (ms)
}

INITIAL {
    : as NEURON's: the closed form needs taus != taum, and taus > taum is assumed
    if (taus <= taum) {
        taus = taum + 0.1
    }
    t0 = t
    m = 0
    i = ib
    net_send(firetime(), 1)
}

NET_RECEIVE(w) {
    : both states up to date at t
    m = M()
    i = I()
    t0 = t
    if (flag == 1) {
        net_event(t)
        m = 0
        net_send(firetime(), 1)
    } else {
        i = i + w
        net_move(t + firetime())
    }
}

: m at the present time, from its value at t0.
FUNCTION M() {
    LOCAL d, a, s
    d = t - t0
    a = taus/(taus - taum)
    s = i - ib
    M = ib + (m - ib - a*s)*exp(-d/taum) + a*s*exp(-d/taus)
}

: i at the present time, from its value at t0.
FUNCTION I() {
    I = ib + (i - ib)*exp(-(t - t0)/taus)
}

: m(d) - 1 for the states at t0 (a = taus/(taus - taum), s = i - ib).
FUNCTION excess(d, a, s) {
    excess = ib - 1 + (m - ib - a*s)*exp(-d/taum) + a*s*exp(-d/taus)
}

: Time from now (t0) until m reaches 1; 1e9 when it never does.
FUNCTION firetime() (ms) {
    LOCAL a, s, c, lo, hi, x, g, dg, step, k, peak
    a = taus/(taus - taum)
    s = i - ib
    c = m - ib - a*s
    if (m >= 1) {
        firetime = 0
    } else {
        : the bracket [lo, hi]: m(lo) < 1 <= m(hi), or no root
        lo = 0
        hi = -1
        if (ib > 1) {
            : m tends to ib > 1: double a step until m is above 1
            x = taum
            while (excess(x, a, s) < 0 && x < 1e9) {
                lo = x
                x = 2*x
            }
            if (x < 1e9) {
                hi = x
            }
        } else if (c*a*s < 0) {
            : ib <= 1: m has one extremum, at peak; a root only if m there is above 1
            peak = log(-(c*taus)/(a*s*taum))/(1/taum - 1/taus)
            if (peak > 0) {
                if (excess(peak, a, s) >= 0) {
                    hi = peak
                }
            }
        }
        if (hi < 0) {
            firetime = 1e9
        } else {
            x = hi
            k = 0
            while (k < 200 && hi - lo > 0) {
                k = k + 1
                g = excess(x, a, s)
                if (g >= 0) {
                    hi = x
                } else {
                    lo = x
                }
                dg = -c/taum*exp(-x/taum) - a*s/taus*exp(-x/taus)
                step = 0
                if (dg != 0) {
                    step = g/dg
                }
                if (step != 0 && x - step > lo && x - step < hi) {
                    x = x - step
                    if (fabs(step) <= 1e-15*x) {
                        k = 1000
                    }
                } else {
                    x = lo + 0.5*(hi - lo)
                    if (x <= lo || x >= hi) {
                        k = 1000
                    }
                }
            }
            firetime = x
        }
    }
}
