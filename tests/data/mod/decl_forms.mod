: Test file for the sinew parser: declaration forms in the order nocmodl wants them.
NEURON { SUFFIX declforms USEION cl READ cli WRITE icl VALENCE -1 }
UNITS {
    (mM) = (milli/liter)
    FARADAY = 96485.309 (coul)
    R = (k-mole) (joule/degC)
}
CONSTANT { zcl = -1 (1) }
PARAMETER {
    gcl = 1e-4 (S/cm2) <0, 1e9>
    w[3] (mV) <0, 1>
}
ASSIGNED { v (mV) cli (mM) icl (mA/cm2) }
STATE {
    x FROM 0 TO 1 START 0 (mM) <1e-3>
    y[2] (mM) <1e-4>
    z START 0.5
}
BREAKPOINT { SOLVE st METHOD derivimplicit icl = gcl*(v + 70)*x }
DERIVATIVE st { x' = (1 - x)/10 y'[0] = -y[0] y'[1] = -y[1] z' = -z }
