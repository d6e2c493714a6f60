: nocmodl 9.0.2 rejects (exit 1): Error: Array index must be > 0
: expect: error
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
PARAMETER { g = 0.001 e = -70 }
ASSIGNED { v i x[0] }
BREAKPOINT { i = g*(v - e) }
