: nocmodl 9.0.2 rejects (exit 1): Error: START not legal except in  STATE block
: expect: error
NEURON { SUFFIX t1 }
ASSIGNED { a START 2 }
PARAMETER { p FROM 0 TO 1 }
BREAKPOINT { }
