TITLE kslow_runge: kslow (../derivimplicit/kslow.mod) integrated by runge (RK4)

COMMENT
Written for sinew's validation suite (secondorder_solvers): the slow potassium gate of
../derivimplicit/kslow.mod, w' = alpha(v)*(1 - w) - beta(v)*w^2, integrated by the classic Runge-Kutta scheme (METHOD runge), so that
NEURON's secondorder = 2 handling of that method (dt halved in nrn_state, then
state += dt*Dstate) is compared with sinew's.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

NEURON {
    SUFFIX kslow_runge
    USEION k READ ek WRITE ik
    RANGE gbar, alpha, beta
}

PARAMETER {
    gbar = 0.004 (S/cm2)
    a0 = 0.01 (/ms)
    b0 = 0.02 (/ms)
}

STATE {
    w
}

ASSIGNED {
    v (mV)
    ek (mV)
    ik (mA/cm2)
    alpha (/ms)
    beta (/ms)
}

BREAKPOINT {
    SOLVE gate METHOD runge
    ik = gbar*w*w*(v - ek)
}

INITIAL {
    rates(v)
    w = (-alpha + sqrt(alpha*alpha + 4*alpha*beta))/(2*beta)
}

DERIVATIVE gate {
    rates(v)
    w' = alpha*(1 - w) - beta*w*w
}

PROCEDURE rates(v (mV)) {
    alpha = a0*exp((v + 50)/10)
    beta = b0*exp(-(v + 50)/20)
}
