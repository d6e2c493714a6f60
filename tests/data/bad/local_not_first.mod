: nocmodl 9.0.2 rejects (exit 1): syntax error: Illegal statement: Error: Illegal block at line 10
: expect: error
: Seen in pyNN's Arbor mechanisms (pyNN/arbor/nmodl/kdr.mod, na.mod): LOCAL after SOLVE in BREAKPOINT.
NEURON { SUFFIX localfirst NONSPECIFIC_CURRENT i }
PARAMETER { g = 0.001 (S/cm2) }
ASSIGNED { v (mV) i (mA/cm2) }
STATE { n }
BREAKPOINT {
    SOLVE states METHOD cnexp
    LOCAL gn
    gn = g*n
    i = gn*(v + 70)
}
DERIVATIVE states {
    : a comment before LOCAL is fine
    LOCAL tau
    tau = 5
    if (v > 0) {
        LOCAL k
        k = 1
        n' = k*(1 - n)/tau
    } else {
        n' = -n/tau
    }
}
FUNCTION twice(x) {
COMMENT
nocmodl counts a COMMENT block as a statement: the LOCAL below is not first
ENDCOMMENT
    LOCAL y
    y = 2*x
    twice = y
}
