: nocmodl 9.0.2 rejects (exit 1): Error: lag_x_taualready in use at line 7
: expect: error
NEURON { SUFFIX lagread RANGE y }
PARAMETER { tau = 1 }
ASSIGNED { x y }
INITIAL { y = lag_x_tau }
BREAKPOINT { x = t LAG x BY tau }
