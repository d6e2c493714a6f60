: nocmodl 9.0.2 rejects (exit 1): Error: taunot a CONSTANT or PARAMETER at line 5
: expect: error
NEURON { SUFFIX lagby }
ASSIGNED { x tau }
BREAKPOINT { x = t LAG x BY tau }
