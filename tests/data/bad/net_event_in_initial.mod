: nocmodl 9.0.2 rejects (exit 1): Error: net_eventonly allowed in NET_RECEIVE block
: expect: error
NEURON { POINT_PROCESS t1 }
INITIAL { net_event(t) }
NET_RECEIVE(w) { }
