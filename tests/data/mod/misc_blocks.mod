: Test file for the sinew parser: the less common blocks and statements.
NEURON {
    SUFFIX miscblocks
    USEION na READ ena WRITE ina REPRESENTS CHEBI:29101
    RANGE gna, lagged
    GLOBAL shared
    EXTERNAL celsius_ext
    THREADSAFE
    RANDOM ran
    REPRESENTS NCIT:C17145
}
PARAMETER { gna = 0.1 (S/cm2) tau = 5 (ms) a0 = 1 b0 = 2 }
ASSIGNED { v (mV) ena (mV) ina (mA/cm2) lagged shared r }
STATE { s q xl yl }
INITIAL {
    s = 0
    q = 0
    SOLVE lin
    SOLVE nonlin
}
BEFORE STEP { shared = shared + 1 }
AFTER INITIAL { lagged = 0 }
BREAKPOINT {
    SOLVE states METHOD derivimplicit
    CONDUCTANCE gna USEION na
    r = random_uniform(ran)
    ina = gna*s*(v - ena)
}
DERIVATIVE states {
    s' = (1 - s)/tau
}
LINEAR lin SOLVEFOR xl, yl {
    ~ xl + yl = a0
    ~ xl - yl = b0
}
NONLINEAR nonlin {
    ~ q*q = 4
}
