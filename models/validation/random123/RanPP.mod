COMMENT
A point process with two RANDOM variables: `a` restarted in INITIAL at seq*4 + which = start_seq,
`b` with its ids set by the model file; normal draws with a mean and sd, and a change of ids
during the run (random_setids keeps the block already computed, as NEURON does, then setseq).
ENDCOMMENT

NEURON {
    POINT_PROCESS RanPP
    RANGE x, y, start_seq
    RANDOM a, b
}

PARAMETER {
    start_seq = 0
}

ASSIGNED {
    x
    y
}

INITIAL {
    random_setseq(a, start_seq)
    x = random_dpick(a)
    y = 0
}

BREAKPOINT {
    x = random_normal(a, 1.5, 0.25)
    y = random_uniform(b)
    if (t > 9.99 && t < 10.01) {
        random_setids(b, 17, 4, 9)
    }
    if (t > 14.99 && t < 15.01) {
        random_setseq(b, 6)
    }
}
