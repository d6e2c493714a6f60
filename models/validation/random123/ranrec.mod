COMMENT
Records NEURON 9 RANDOM draws: a uniform number from r1 and a normal one from r2 every step
(BREAKPOINT without currents: once per step, in the state update), and one of each at INITIAL.
ENDCOMMENT

NEURON {
    SUFFIX ranrec
    RANGE u, n
    RANDOM r1, r2
}

ASSIGNED {
    u
    n
}

INITIAL {
    u = random_uniform(r1)
    n = random_normal(r2)
}

BREAKPOINT {
    u = random_uniform(r1)
    n = random_normal(r2)
}
