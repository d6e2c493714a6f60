TITLE test: TABLE, FUNCTION_TABLE, UNITSOFF and CONSTANT (sinew parser test)

NEURON {
    SUFFIX tabletest
    USEION k READ ek WRITE ik
    RANGE gkbar, ik
    GLOBAL minf, mtau
}

UNITS {
    (mA) = (milliamp)
    (mV) = (millivolt)
    R = (k-mole) (joule/degC)
}

CONSTANT {
    q10 = 3
    Tref = 6.3 (degC)
}

PARAMETER {
    gkbar = .036 (S/cm2) <0,1e9>
    celsius (degC)
    vmin = -100 (mV)
    vmax = 100 (mV)
}

STATE { m }

ASSIGNED {
    v (mV)
    ek (mV)
    ik (mA/cm2)
    minf
    mtau (ms)
}

FUNCTION_TABLE tau1(v(mV)) (ms)
FUNCTION_TABLE tabgrid(x, y)

BREAKPOINT {
    SOLVE states METHOD cnexp
    ik = gkbar*m^4*(v - ek)
}

INITIAL {
    rates(v)
    m = minf
}

DERIVATIVE states {
    rates(v)
    m' = (minf - m)/mtau
}

UNITSOFF
PROCEDURE rates(v(mV)) {
    LOCAL alpha, beta, sum, qt
    TABLE minf, mtau DEPEND celsius FROM -100 TO 100 WITH 200
    qt = q10^((celsius - Tref)/10)
    alpha = .01*vtrap(-(v + 55), 10)
    beta = .125*exp(-(v + 65)/80)
    sum = alpha + beta
    mtau = 1/(qt*sum)
    minf = alpha/sum
}

FUNCTION qfac(x) {
    TABLE DEPEND celsius FROM vmin TO vmax WITH 50
    qfac = q10^((celsius - Tref)/10)*x
}

FUNCTION vtrap(x, y) {
    if (fabs(x/y) < 1e-6) {
        vtrap = y*(1 - x/y/2)
    } else {
        vtrap = x/(exp(x/y) - 1)
    }
}
UNITSON

FUNCTION ghk(v (mV), ci (mM), co (mM)) (.001 coul/cm3) {
    LOCAL z, eci, eco
    z = (1e-3)*2*96480/(R*(celsius + 273.15))*v
    eco = co*efun(z)
    eci = ci*efun(-z)
    ghk = (.001)*2*96480*(eci - eco)
}

FUNCTION efun(z) {
    if (fabs(z) < 1e-4) {
        efun = 1 - z/2
    } else {
        efun = z/(exp(z) - 1)
    }
}
