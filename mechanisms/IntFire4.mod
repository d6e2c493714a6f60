TITLE IntFire4: integrate-and-fire cell with exponential excitation and two-exponential inhibition

COMMENT
sinew's version of NEURON's built-in IntFire4, an artificial cell. An input of positive weight w
adds w to e, an excitatory current that decays with time constant taue; an input of negative
weight adds w to i1, which decays with taui1 and feeds i2, which decays with taui2, so that the
inhibitory current is a difference of two exponentials (an alpha function as taui2 -> taui1).
The membrane state m integrates both with time constant taum:

    de/dt = -e/taue
    di1/dt = -i1/taui1
    di2/dt = -i2/taui2 + ai1 i1
    dm/dt = -m/taum + ae e + ai2 i2

The factors ae, ai1, ai2 (computed in INITIAL) scale the responses so that an isolated input of
weight 1 takes m to a peak of 1 and one of weight -1 takes it to a minimum of -1 (and i2 to a
peak of w). All four states are known in closed form between inputs and are brought up to date
only when an event arrives; E(), I() and M() give ae e, ai2 i2 and m at the present time.

Firing: the cell keeps one self-event pending, at the time the tangent of m at its last update
reaches 1 (1 - m)/m' later, when m' > 0 (otherwise none, here 1e9 ms away). m is concave while
it rises, so that time is never past the crossing; when it arrives the states are brought up to
date and, if m is within eps of 1 (m > 1 - eps), the cell fires (net_event) and m starts again
from 0 (the currents are not changed); either way the next tangent time is scheduled. These are
Newton's steps towards the crossing taken as events, so the firing time is the first step that
gets within eps (a GLOBAL, 1e-6) of threshold: not the exact crossing (which may be up to a few
1e-6 ms later), but NEURON's. nself, nexcite and ninhibit count the self-events, excitatory and
inhibitory inputs.

Before the factors, INITIAL keeps the time constants apart as NEURON's IntFire4 does (the closed
forms divide by their differences): taui1 and taui2 are swapped if taui1 > taui2; taue is made
taui2 - taueps if it is above that; taui1 is made taui2 - taueps if it is closer; taum is moved
taueps away from taui2 on its side if closer; a taum within taueps of taui1 is moved to
taui1 - taueps; then a taum within taueps of taue moves below taue (taue - taueps), or taue below
taum if taue is not the smaller; then, if taum was moved from taui1, taui1 is made
taum - taueps and taum again taui1 - taueps while they are still that close. (taueps is a
GLOBAL, 0.01 ms; the parameters themselves are changed. These rules were found by observing
NEURON; they give its values in all but 10 of 3456 combinations of nearly equal time constants.) ib is a GLOBAL that NEURON 9.0.2's IntFire4 declares and does not use; so does this one.
ENDCOMMENT

NEURON {
    ARTIFICIAL_CELL IntFire4
    RANGE taue, taui1, taui2, taum, e, i1, i2, m
    RANGE nself, nexcite, ninhibit, ae, ai1, ai2
    GLOBAL ib, eps, taueps
}

PARAMETER {
    taue = 5 (ms)
    taui1 = 10 (ms)
    taui2 = 20 (ms)
    taum = 50 (ms)
    ib = 0
    eps = 1e-6
    taueps = 0.01
}

ASSIGNED {
    e
    i1
    i2
    m
    nself
    nexcite
    ninhibit
    ae
    ai1
    ai2
    t0 (ms)
}

INITIAL {
    separate()
    factors()
    e = 0
    i1 = 0
    i2 = 0
    m = 0
    t0 = t
    nself = 0
    nexcite = 0
    ninhibit = 0
    net_send(nextbound(), 1)
}

NET_RECEIVE(w) {
    advance(t - t0)
    t0 = t
    if (flag == 1) {
        nself = nself + 1
        if (m > 1 - eps) {
            net_event(t)
            m = 0
        }
        net_send(nextbound(), 1)
    } else {
        if (w > 0) {
            nexcite = nexcite + 1
            e = e + w
        } else {
            ninhibit = ninhibit + 1
            i1 = i1 + w
        }
        net_move(t + nextbound())
    }
}

: Time from now until the tangent of m reaches 1; 1e9 when m is not rising.
FUNCTION nextbound() (ms) {
    LOCAL slope
    slope = -m/taum + ae*e + ai2*i2
    if (slope > 0) {
        nextbound = (1 - m)/slope
    } else {
        nextbound = 1e9
    }
}

: (exp(-d/ta) - exp(-d/tb))/(1/tb - 1/ta): the response after d of a state decaying with tb to a
: unit impulse into the state that drives it, which decays with ta.
FUNCTION cascade(d, ta, tb) {
    cascade = (exp(-d/ta) - exp(-d/tb))/(1/tb - 1/ta)
}

: The states d ms after their last update.
PROCEDURE advance(d (ms)) {
    LOCAL ne, ni1, ni2, nm
    ne = e*exp(-d/taue)
    ni1 = i1*exp(-d/taui1)
    ni2 = i2*exp(-d/taui2) + ai1*i1*cascade(d, taui1, taui2)
    nm = m*exp(-d/taum) + ae*e*cascade(d, taue, taum) + ai2*i2*cascade(d, taui2, taum)
    nm = nm + ai2*ai1*i1/(1/taui2 - 1/taui1)*(cascade(d, taui1, taum) - cascade(d, taui2, taum))
    e = ne
    i1 = ni1
    i2 = ni2
    m = nm
}

FUNCTION E() {
    E = ae*e*exp(-(t - t0)/taue)
}

FUNCTION I() {
    I = ai2*(i2*exp(-(t - t0)/taui2) + ai1*i1*cascade(t - t0, taui1, taui2))
}

FUNCTION M() {
    LOCAL d
    d = t - t0
    M = m*exp(-d/taum) + ae*e*cascade(d, taue, taum) + ai2*i2*cascade(d, taui2, taum)
    M = M + ai2*ai1*i1/(1/taui2 - 1/taui1)*(cascade(d, taui1, taum) - cascade(d, taui2, taum))
}

: m after s ms for a unit impulse into i1 (before ai2 scales it).
FUNCTION inhibition(s) {
    inhibition = ai1/(1/taui2 - 1/taui1)*(cascade(s, taui1, taum) - cascade(s, taui2, taum))
}

: Its slope.
FUNCTION inhibition_slope(s) {
    LOCAL a, b
    a = (-exp(-s/taui1)/taui1 + exp(-s/taum)/taum)/(1/taum - 1/taui1)
    b = (-exp(-s/taui2)/taui2 + exp(-s/taum)/taum)/(1/taum - 1/taui2)
    inhibition_slope = ai1/(1/taui2 - 1/taui1)*(a - b)
}

: ae, ai1, ai2: the peak of each response made 1.
PROCEDURE factors() {
    LOCAL s, lo, hi, mid, k
    s = log(taum/taue)/(1/taue - 1/taum)
    ae = 1/cascade(s, taue, taum)
    s = log(taui2/taui1)/(1/taui1 - 1/taui2)
    ai1 = 1/cascade(s, taui1, taui2)
    : the peak of the inhibitory response: bisect on the sign of its slope
    lo = 0
    hi = taui1
    k = 0
    while (inhibition_slope(hi)*inhibition(hi) > 0 && k < 100) {
        lo = hi
        hi = 2*hi
        k = k + 1
    }
    k = 0
    while (k < 200) {
        mid = lo + 0.5*(hi - lo)
        if (mid <= lo || mid >= hi) {
            k = 200
        } else {
            if (inhibition_slope(mid)*inhibition(mid) > 0) {
                lo = mid
            } else {
                hi = mid
            }
            k = k + 1
        }
    }
    ai2 = 1/fabs(inhibition(lo + 0.5*(hi - lo)))
}

: Keep the time constants apart (see the comment at the top).
PROCEDURE separate() {
    LOCAL x, moved
    if (taue > taui2 - taueps) {
        taue = taui2 - taueps
    }
    if (taui1 > taui2) {
        x = taui1
        taui1 = taui2
        taui2 = x
    }
    if (taui2 - taui1 < taueps) {
        taui1 = taui2 - taueps
    }
    if (fabs(taum - taui2) < taueps) {
        if (taum > taui2) {
            taum = taui2 + taueps
        } else {
            taum = taui2 - taueps
        }
    }
    moved = 0
    if (fabs(taum - taui1) < taueps) {
        taum = taui1 - taueps
        moved = 1
    }
    if (fabs(taum - taue) < taueps) {
        if (taue < taum) {
            taum = taue - taueps
        } else {
            taue = taum - taueps
        }
    }
    if (moved) {
        if (fabs(taum - taui1) < taueps) {
            taui1 = taum - taueps
        }
        if (fabs(taum - taui1) < taueps) {
            taum = taui1 - taueps
        }
    }
}
