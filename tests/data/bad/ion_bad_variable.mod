: nocmodl 9.0.2 rejects (exit 1): Error: ina is not a valid ionic variable for ca
: expect: error
NEURON { SUFFIX t1 USEION ca READ ina }
ASSIGNED { ina }
