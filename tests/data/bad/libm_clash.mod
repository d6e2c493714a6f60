: nocmodl 9.0.2 accepts (exit 0), but nrnivmodl fails: error: double j0 redeclared as different kind of entity (and y0 for STATE y)
: expect: ok
NEURON { SUFFIX clash }
STATE { y j }
BREAKPOINT { SOLVE s METHOD cnexp }
DERIVATIVE s { y' = -y  j' = -j }
