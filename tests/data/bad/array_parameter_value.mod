: nocmodl 9.0.2 rejects (exit 1): syntax error: name = number
: expect: error
NEURON { SUFFIX t1 RANGE w }
PARAMETER { w[3] = 1 (mV) }
BREAKPOINT { }
