: nocmodl 9.0.2 rejects (exit 1): Error: m is a STATE variable and hence cannot be declared as GLOBAL
: expect: error
NEURON { SUFFIX t1 GLOBAL m }
STATE { m }
