: nocmodl 9.0.2 rejects (exit 1): Error: multiple uses for same variable
: expect: error
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
PARAMETER { g = 0.001 e = -70 t = 5 }
ASSIGNED { v i }
BREAKPOINT { i = g*(v - e) + 0*t }
