: nocmodl 9.0.2 rejects (exit 1): Error: NET_RECEIVE block must have at least one argument
: expect: error
NEURON { POINT_PROCESS Syn NONSPECIFIC_CURRENT i RANGE g }
PARAMETER { e = 0 }
ASSIGNED { v i g }
BREAKPOINT { i = g*(v - e) }
NET_RECEIVE() { g = g + 1 }
