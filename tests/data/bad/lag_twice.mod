: nocmodl 9.0.2 rejects (exit 1): Error: lag_x_taualready in use at line 7
: expect: error
NEURON { SUFFIX lagtwice }
PARAMETER { tau = 1 }
ASSIGNED { x }
INITIAL { LAG x BY tau }
BREAKPOINT { LAG x BY tau }
