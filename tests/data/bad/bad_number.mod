: nocmodl 9.0.2 rejects (exit 1): Error: name = number
: expect: error
NEURON { SUFFIX t1 }
PARAMETER { g = 1.2.3 }
