: nocmodl 9.0.2 rejects (exit 1): Error: Illegal block
: expect: error
NEURON { SUFFIX t1 }
ASSIGNED { x y[3] }
BREAKPOINT { x = y }
