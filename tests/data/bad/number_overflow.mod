: nocmodl 9.0.2 accepts (exit 0): the C++ compiler makes 1e999 infinity
: expect: ok
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
PARAMETER { g = 0.001 e = -70 }
ASSIGNED { v i }
BREAKPOINT { i = g*(v - e) + 1e999 }
