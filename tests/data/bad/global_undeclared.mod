: nocmodl 9.0.2 rejects (exit 1): Error: tau does not have a proper declaration
: expect: error
NEURON { SUFFIX t1 GLOBAL tau }
