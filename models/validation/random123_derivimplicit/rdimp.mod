TITLE rdimp: draws on every run of a DERIVATIVE block solved by derivimplicit

COMMENT
Written for sinew's validation suite. NEURON's derivimplicit (nrn_newton_thread) builds its
Jacobian by central differences that run the whole block three times per state (at x + h, x - h
and x again), runs it once more after every Newton update and once after the loop, and every one
of those runs draws: the draws line up with NEURON's only if the block runs exactly as often and in
the same order. The noise is tiny (sig) so that the residual can still fall below NEURON's ZERO
(1e-8) although every run draws anew, and x, which the noise drives, is as small as the noise: a
draw used at another run changes it entirely. `calls` counts the runs; u and n keep the last draws.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
}

NEURON {
    SUFFIX rdimp
    RANGE tau, sig, calls, u, n
    RANDOM r
}

PARAMETER {
    tau = 5 (ms)
    sig = 1e-10 (/ms)
}

ASSIGNED {
    v (mV)
    calls
    u
    n
}

STATE {
    x
}

INITIAL {
    x = 0
    calls = 0
}

BREAKPOINT {
    SOLVE st METHOD derivimplicit
}

DERIVATIVE st {
    calls = calls + 1
    n = random_normal(r)
    u = random_uniform(r, -1, 1)
    x' = -x*(1 + 0.01*(v + 65))/tau + sig*(n + u)
}
