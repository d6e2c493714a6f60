: nocmodl 9.0.2 rejects (exit 1): Error: lag_x_taualready in use at line 6
: expect: error
NEURON { SUFFIX lagdecl RANGE tau }
PARAMETER { tau = 1 lag_x_tau = 3 }
ASSIGNED { x }
BREAKPOINT { x = t LAG x BY tau }
