: nocmodl 9.0.2 accepts (WARNING: m (a STATE) is assigned a value in a DERIVATIVE block.)
: expect: ok
NEURON { SUFFIX t1 }
STATE { m }
BREAKPOINT { SOLVE states METHOD cnexp }
DERIVATIVE states {
    m = 0
    m' = -m
}
