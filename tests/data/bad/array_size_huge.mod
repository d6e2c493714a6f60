: nocmodl 9.0.2 accepts (exit 0); sinew refuses arrays of more than 1000000 elements (x would be 2e9 doubles per instance)
: expect: error
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e, x }
PARAMETER { g = 0.001 e = -70 }
ASSIGNED { v i x[2000000000] }
BREAKPOINT { LOCAL y[1000001] i = g*(v - e) }
