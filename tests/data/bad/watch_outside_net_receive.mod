: nocmodl 9.0.2 rejects (exit 1): Error: "WATCH" statement only allowed in NET_RECEIVE block
: expect: error
NEURON { POINT_PROCESS t1 }
ASSIGNED { v }
INITIAL { WATCH (v > 0) 1 }
NET_RECEIVE(w) { }
