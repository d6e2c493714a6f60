: nocmodl 9.0.2 rejects (exit 1): Error: COMMENTblock goes to end of file
: expect: error
NEURON { SUFFIX t1 }
COMMENT
this never ends
PARAMETER { g = 1 }
