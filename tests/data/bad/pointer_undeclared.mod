: nocmodl 9.0.2 rejects (exit 1): Error: p does not have a proper declaration
: expect: error
NEURON { SUFFIX t1 POINTER p }
