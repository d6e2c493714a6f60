: Test file for sinew check: where LOCAL may stand. nocmodl 9.0.2 accepts (exit 0).
: One LOCAL statement, first in its `{ }` list (comments before it are fine), also in nested blocks.
NEURON { SUFFIX localplace NONSPECIFIC_CURRENT i RANGE g }
PARAMETER { g = 0.001 (S/cm2) }
ASSIGNED { v (mV) i (mA/cm2) }
STATE { n }
BREAKPOINT {
    LOCAL gn
    SOLVE states METHOD cnexp
    gn = g*n
    i = gn*(v + 70)
}
INITIAL { n = 0 }
DERIVATIVE states {
    : a comment before LOCAL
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
FUNCTION scale(x) {
    LOCAL y, z[2]
COMMENT
a COMMENT block after LOCAL (one before it would count as a statement for nocmodl)
ENDCOMMENT
    y = x*2
    z[0] = y
    scale = z[0]
}
