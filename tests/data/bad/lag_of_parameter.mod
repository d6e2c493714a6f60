: nocmodl 9.0.2 rejects (exit 1): Error: xnot a STATE or DEPENDENT variable at line 5
: expect: error
NEURON { SUFFIX lagpar }
PARAMETER { tau = 1 x = 2 }
BREAKPOINT { LAG x BY tau }
