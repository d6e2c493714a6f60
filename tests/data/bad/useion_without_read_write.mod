: nocmodl 9.0.2 rejects (exit 1): Error: Illegal block
: expect: error
NEURON { SUFFIX t1 USEION na }
