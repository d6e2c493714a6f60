TITLE kslow: slow potassium current with a nonlinear gate, solved by derivimplicit

COMMENT
Written for sinew's validation suite. The gate's equation
    w' = alpha(v)*(1 - w) - beta(v)*w^2
is not linear in w, so it needs an implicit method that iterates (derivimplicit: backward Euler
solved by Newton's method). The initial w is the positive root of the steady-state quadratic
beta*w^2 + alpha*w - alpha = 0.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

NEURON {
    SUFFIX kslow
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
    SOLVE gate METHOD derivimplicit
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
