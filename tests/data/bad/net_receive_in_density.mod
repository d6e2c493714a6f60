: nocmodl 9.0.2 rejects (exit 1): Error: NET_RECEIVE can only exist in a POINT_PROCESS
: expect: error
NEURON { SUFFIX t1 }
NET_RECEIVE(w) { }
