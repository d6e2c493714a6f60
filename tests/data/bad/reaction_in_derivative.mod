: nocmodl 9.0.2 rejects (exit 1): Error: Illegal block
: expect: error
NEURON { SUFFIX t1 }
STATE { a b }
BREAKPOINT { SOLVE states METHOD derivimplicit }
DERIVATIVE states {
    a' = -a
    ~ a <-> b (1, 2)
}
