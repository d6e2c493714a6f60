: nocmodl 9.0.2 rejects (exit 1): Error: CONSERVEnot allowed in this kind of block
: expect: error
NEURON { SUFFIX t1 }
STATE { a b }
BREAKPOINT { SOLVE states METHOD derivimplicit }
DERIVATIVE states {
    a' = -a
    b' = a
    CONSERVE a + b = 1
}
