COMMENT
Draws from the older random functions every step (BREAKPOINT without currents: once per step, in
the state update) and at INITIAL: a uniform, a normal, an exponential and a Poisson number. Every
instance takes the next numbers of NEURON's one process-wide stream.
ENDCOMMENT

NEURON {
    SUFFIX scoprec
    RANGE u, n, e, k
}

ASSIGNED {
    u
    n
    e
    k
}

INITIAL {
    u = scop_random()
    n = normrand(0, 1)
    e = 0
    k = 0
}

BREAKPOINT {
    u = scop_random()
    n = normrand(1, 0.5)
    e = exprand(2)
    k = poisrand(3)
}
