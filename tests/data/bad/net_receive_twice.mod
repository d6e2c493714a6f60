: nocmodl 9.0.2 rejects (exit 1): Error: Only one NET_RECEIVE block allowed
: expect: error
NEURON { POINT_PROCESS Syn NONSPECIFIC_CURRENT i RANGE g }
PARAMETER { e = 0 }
ASSIGNED { v i g }
BREAKPOINT { i = g*(v - e) }
NET_RECEIVE(w) { g = g + w }
NET_RECEIVE(w) { g = g + 2*w }
