TITLE Kim (2020) skeletal-muscle calcium and cross-bridge dynamics, spike-driven

COMMENT
Spike-driven SR calcium release, SR buffering (calsequestrin), cytosolic buffering, troponin binding
and the cross-bridge activation A of the Kim-Heckman muscle model, as used by the neuromuscular
tutorial of Fietkiewicz et al. (2023) and the NEURON-MuJoCo paper (2025). Equations restated from
sinew docs/paper-mechanisms.md, 1.1.

Usage: one KimCalcium per muscle; a NetCon from the motoneuron's v (threshold -40 mV, delay 1 ms)
delivers the spikes. Every received event is stored (time + axonDelay) in a buffer of 1000 entries;
each step the release R(t) is the sum of one alpha-like transient per stored event. A is read by
KimForce through a POINTER; xm (muscle length, mm) is a parameter the user may change (the
open-loop models keep it at -8 mm, where the length factor phi(xm) of k5 equals 0.99).

All concentrations are molar (M), time in ms. The mechanism writes no current.
ENDCOMMENT

DEFINE NSPIKE 1000

NEURON {
    THREADSAFE
    POINT_PROCESS KimCalcium
    RANGE CaSR, CaSRCS, Ca, CaB, CaT, AM, A, xm, R, nspike, axonDelay
    RANGE k1, k2, k3, k4, k5i, k6i, k, SF_AM, Rmax, Umax, tau1, tau2
    RANGE phi1, phi2, phi3, phi4, CS0, B0, T0, c1, c2, c3, c4, c5, alpha
}

UNITS {
    (M) = (mole/liter)
}

PARAMETER {
    k1 = 3000 (/M-ms)     : SR calcium - calsequestrin binding
    k2 = 3 (/ms)          : unbinding
    k3 = 400 (/M-ms)      : cytosolic calcium - buffer binding
    k4 = 1 (/ms)          : unbinding
    k5i = 4e5 (/M-ms)     : calcium - troponin binding (before the length factor)
    k6i = 150 (/ms)       : unbinding (before the cross-bridge factor)
    k = 850 (/M)          : pump affinity
    SF_AM = 5 (1)         : cross-bridge feedback on troponin unbinding
    Rmax = 10 (/ms)       : maximal release rate per spike
    Umax = 2000 (/M-ms)   : maximal uptake rate
    tau1 = 3 (ms)         : release rise time constant
    tau2 = 25 (ms)        : release decay time constant
    phi1 = 0.03 (/mm)     : length factor of k5, xm <= -8 mm
    phi2 = 1.23 (1)
    phi3 = 0.01 (/mm)     : length factor of k5, xm > -8 mm
    phi4 = 1.08 (1)
    CS0 = 0.03 (M)        : total calsequestrin
    B0 = 0.00043 (M)      : total cytosolic buffer
    T0 = 0.00007 (M)      : total troponin
    c1 = 0.128 (1)        : AM steady-state half point (fraction of T0)
    c2 = 0.093 (1)        : AM steady-state slope
    c3 = 61.206 (ms)      : AM time-constant scale
    c4 = -13.116 (1)
    c5 = 5.095 (1)
    alpha = 2 (1)         : A = AM^alpha
    axonDelay = 0.01 (ms) : added to every event time
    xm = -8 (mm)          : muscle length (Kim's convention; -8 mm = optimal/rest)
}

ASSIGNED {
    R (M/ms)              : total SR release flux
    A (1)                 : cross-bridge activation, read by KimForce
    k5 (/M-ms)
    k6 (/ms)
    AMinf (1)
    tauAM (ms)
    nspike (1)            : number of stored events
    tspike[NSPIKE] (ms)   : stored event times (delivery + axonDelay)
}

STATE {
    CaSR (M)
    CaSRCS (M)
    Ca (M)
    CaB (M)
    CaT (M)
    AM (1)
}

INITIAL {
    CaSR = 0.0025
    CaSRCS = 0
    Ca = 1e-10
    CaB = 0
    CaT = 0
    AM = 0
    A = 0
    R = 0
    nspike = 0
}

BREAKPOINT {
    release()
    SOLVE kinetics METHOD derivimplicit
    A = AM^alpha
}

DERIVATIVE kinetics {
    k5 = phi(xm) * k5i
    k6 = k6i / (1 + SF_AM * AM)
    AMinf = 0.5 * (1 + tanh((CaT / T0 - c1) / c2))
    tauAM = c3 / cosh((CaT / T0 - c4) / (2 * c5))
    CaSR' = -k1 * CS0 * CaSR + (k1 * CaSR + k2) * CaSRCS - R + uptake(Ca)
    CaSRCS' = k1 * CS0 * CaSR - (k1 * CaSR + k2) * CaSRCS
    Ca' = -k5 * T0 * Ca + (k5 * Ca + k6) * CaT - k3 * B0 * Ca + (k3 * Ca + k4) * CaB + R - uptake(Ca)
    CaB' = k3 * B0 * Ca - (k3 * Ca + k4) * CaB
    CaT' = k5 * T0 * Ca - (k5 * Ca + k6) * CaT
    AM' = (AMinf - AM) / tauAM
}

: Sum of the release transients of all stored events up to the current time.
PROCEDURE release() {
    LOCAL i, s
    R = 0
    FROM i = 0 TO nspike - 1 {
        s = t - tspike[i]
        if (s >= 0) {
            R = R + CaSR * Rmax * (1 - exp(-s / tau1)) * exp(-s / tau2)
        }
    }
}

: SR calcium uptake pump (zero for a non-positive cytosolic concentration).
FUNCTION uptake(x (M)) (M/ms) {
    : the source gives Umax in /M-ms although the pump term is a flux (M/ms): unit check off
    UNITSOFF
    if (x >= 0) {
        uptake = Umax * ((x * x * k * k) / (1 + x * k + x * x * k * k))^2
    } else {
        uptake = 0
    }
    UNITSON
}

: Length dependence of troponin binding, k5 = phi(xm) k5i.
FUNCTION phi(x (mm)) (1) {
    if (x <= -8) {
        phi = phi1 * x + phi2
    } else {
        phi = phi3 * x + phi4
    }
}

NET_RECEIVE(weight) {
    if (nspike < NSPIKE) {
        tspike[nspike] = t + axonDelay
        nspike = nspike + 1
    }
}
