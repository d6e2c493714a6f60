: nocmodl 9.0.2 rejects (exit 1): Error: net_send allowed only in INITIAL and NET_RECEIVE blocks
: expect: error
NEURON { POINT_PROCESS t1 }
BREAKPOINT { net_send(0, 1) }
NET_RECEIVE(w) { }
