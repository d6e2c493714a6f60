TITLE kdig: a potassium channel whose PARAMETER defaults carry more than six significant digits

COMMENT
Written for sinew's validation suite. nocmodl writes PARAMETER defaults into the generated C with
%g, so NEURON runs with six significant digits of them: kslope = 12.3456789 is 12.3457 and
vhalf = -31.4159265 is -31.4159 (RANGE and GLOBAL parameters alike). The CONSTANT q10base keeps
every digit. The model file overrides gbar, so that value is exact on both sides.
ENDCOMMENT

NEURON {
    SUFFIX kdig
    USEION k READ ek WRITE ik
    RANGE gbar, vhalf, kslope
    GLOBAL taumax
}

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

CONSTANT {
    q10base = 2.718281828459045
}

PARAMETER {
    gbar = 0.0123456789 (S/cm2)
    vhalf = -31.4159265 (mV)
    kslope = 12.3456789 (mV)
    taumax = 4.44444444 (ms)
    vtau = -40.0000001 (mV)
}

STATE {
    n
}

ASSIGNED {
    v (mV)
    ek (mV)
    ik (mA/cm2)
    ninf
    ntau (ms)
}

BREAKPOINT {
    SOLVE gate METHOD cnexp
    ik = gbar*n*n*n*n*(v - ek)
}

INITIAL {
    rates(v)
    n = ninf
}

DERIVATIVE gate {
    rates(v)
    n' = (ninf - n)/ntau
}

PROCEDURE rates(v (mV)) {
    ninf = 1/(1 + exp(-(v - vhalf)/kslope))
    ntau = taumax/(q10base^((v - vtau)/50) + q10base^(-(v - vtau)/30)) + 0.1
}
