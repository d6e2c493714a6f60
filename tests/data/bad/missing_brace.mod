: nocmodl 9.0.2 rejects (exit 1): Error: Illegal block
: expect: error
NEURON { SUFFIX t1 }
PARAMETER { g = 1 }
BREAKPOINT {
    g = 2

