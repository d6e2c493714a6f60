: nocmodl 9.0.2 rejects (exit 1): Error: Multiple declaration of a
: expect: error
NEURON { SUFFIX t1 }
PARAMETER { a = 1 }
ASSIGNED { a }
