COMMENT
A second density mechanism with a RANDOM variable, inserted after ranrec in the model file (and
so numbered after it by NEURON, though its name sorts first): negexp draws with a mean, uniform
draws on an interval, and ipick's raw 32-bit words.
ENDCOMMENT

NEURON {
    SUFFIX aran
    RANGE e, w, k
    RANDOM q
}

ASSIGNED {
    e
    w
    k
}

BREAKPOINT {
    e = random_negexp(q, 2.5)
    w = random_uniform(q, -3, 7)
    k = random_ipick(q)
}
