: nocmodl 9.0.2 accepts (exit 0) and silently names the mechanism after the last SUFFIX (leak2)
: expect: error
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
NEURON { SUFFIX leak2 }
PARAMETER { g = 0.001 e = -70 }
ASSIGNED { v i }
BREAKPOINT { i = g*(v - e) }
