: nocmodl 9.0.2 accepts (exit 0); NEURON then reads the membrane potential for v everywhere but INITIAL (where v = v0)
: expect: error
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
PARAMETER { g = 0.001 e = -70 }
STATE { v }
ASSIGNED { i }
BREAKPOINT { i = g*(v - e) }
