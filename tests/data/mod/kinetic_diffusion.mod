TITLE test: radial calcium diffusion with buffering (sinew parser test)
: Exercises DEFINE, arrays, COMPARTMENT, LONGITUDINAL_DIFFUSION, reactions and loops.

NEURON {
    SUFFIX cadiftest
    USEION ca READ cao, ica, cai WRITE cai VALENCE 2
    RANGE ica_pmp, btot
    GLOBAL vrat
    THREADSAFE
}

DEFINE NSHELL 4

UNITS {
    (molar) = (1/liter)
    (mM) = (millimolar)
    (um) = (micron)
    (mA) = (milliamp)
    FARADAY = (faraday) (10000 coulomb)
    PI = (pi) (1)
}

PARAMETER {
    DCa = 0.6 (um2/ms)
    k1buf = 100 (/mM-ms)
    k2buf = 0.1 (/ms)
    btot = 0.003 (mM) <0, 1e9>
    cath = 0.2e-3 (mM)
    gamma = 8 (um/s)
}

ASSIGNED {
    diam (um)
    ica (mA/cm2)
    cai (mM)
    cao (mM)
    ica_pmp (mA/cm2)
    vrat[NSHELL] (1)
    Kd (/mM)
    B0 (mM)
}

STATE {
    ca[NSHELL] (mM) <1e-10>
    CaBuf[NSHELL] (mM)
    Buf[NSHELL] (mM)
    pump (mol/cm2) pumpca (mol/cm2)
}

LOCAL factors_done, frat[NSHELL]

INITIAL {
    LOCAL total
    if (factors_done == 0) {
        factors_done = 1
        factors()
    }
    Kd = k1buf/k2buf
    B0 = btot/(1 + Kd*cai)
    FROM i = 0 TO NSHELL - 1 {
        ca[i] = cai
        Buf[i] = B0
        CaBuf[i] = btot - B0
    }
    SOLVE state STEADYSTATE sparse
}

BREAKPOINT {
    SOLVE state METHOD sparse
}

PROCEDURE factors() {
    LOCAL r, dr2
    r = 1/2
    dr2 = r/(NSHELL - 1)/2
    vrat[0] = 0
    frat[0] = 2*r
    FROM i = 0 TO NSHELL - 2 BY 1 {
        vrat[i] = vrat[i] + PI*(r - dr2/2)*2*dr2
        r = r - dr2
        frat[i + 1] = 2*PI*r/(2*dr2)
        r = r - dr2
        vrat[i + 1] = PI*(r + dr2/2)*2*dr2
    }
}

LOCAL dsq, dsqvol

KINETIC state {
    COMPARTMENT i, diam*diam*vrat[i] {ca CaBuf Buf}
    COMPARTMENT (1e10)*PI*diam {pump pumpca}
    LONGITUDINAL_DIFFUSION i, DCa*diam*diam*vrat[i] {ca}
    ~ ca[0] + pump <-> pumpca (1e-3*1(um), 0)
    ~ pumpca -> (k2buf)
    CONSERVE pump + pumpca = (1e-10)*PI*diam
    ica_pmp = 2*FARADAY*(f_flux - b_flux)/(PI*diam)
    ~ ca[0] << (-(ica - ica_pmp)*PI*diam/(2*FARADAY))
    FROM i = 0 TO NSHELL - 2 {
        ~ ca[i] <-> ca[i + 1] (DCa*frat[i + 1], DCa*frat[i + 1])
    }
    dsq = diam*diam
    FROM i = 0 TO NSHELL - 1 {
        dsqvol = dsq*vrat[i]
        ~ ca[i] + Buf[i] <-> CaBuf[i] (k1buf*dsqvol, k2buf*dsqvol)
    }
    cai = ca[0]
}

FUNCTION ss() (mM) {
    SOLVE state STEADYSTATE sparse
    ss = cai
}
