: nocmodl 9.0.2 rejects (exit 1): syntax error: name FROM number TO number START number
: expect: error
NEURON { SUFFIX t1 }
STATE { m (1) START 0.5 }
BREAKPOINT { }
