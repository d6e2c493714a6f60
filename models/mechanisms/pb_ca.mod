TITLE Purvis-Butera (2005) hypoglossal motoneuron: calcium currents I_T, I_N, I_P and the calcium pool

COMMENT
The three calcium currents of Purvis & Butera (2005) and the intracellular calcium pool they fill
(sinew docs/paper-mechanisms.md, 1.3):

  I_T = gcat mT hT (v - e),  I_N = gcan mN hN (v - e),  I_P = gcap mP (v - e),  e = 40 mV (fixed)
  d[Ca]/dt = k1 I_Ca - k2 [Ca],  I_Ca = I_T + I_N + I_P in nA (inward negative),
  k1 = -0.0005 /(nA ms) (concentration units mM), k2 = 0.04 /ms.

Densities: whole-cell uS x 0.025 = S/cm2 on the 4000 um2 compartment of section 3.6 (T 0.1 uS, N and P
0.05 uS). The whole-cell current is recovered from the density with the segment area:
I_Ca[nA] = i[mA/cm2] x area[um2] x 0.01 (x 40 for 4000 um2).

Why one file for the three currents and the pool: the pool is advanced in the same state update as the
calcium gates, with I_Ca evaluated at the new membrane potential and the gate values of the start of
the step (the pool equation comes first in the DERIVATIVE block, then the gates). A separate pool
mechanism could only see the currents of the current evaluation (old v), which changes the ISI of a
9-spike train by ~0.06 ms each.

Ions: the current is written to, and the pool is the concentration pbcai of, a private ion "pbca"
(valence 2), so pb_sk reads [Ca] without a POINTER and NEURON's real ca ion (cai, eca, ica) is never
touched. epbca is never read, so no Nernst rule can change the fixed e = 40 mV.
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX pb_ca
    USEION pbca WRITE ipbca, pbcai VALENCE 2
    RANGE gcat, gcan, gcap, e, k1, k2, ca0, iT, iN, iP, ICa
}

UNITS {
    (mA) = (milliamp)
    (nA) = (nanoamp)
    (mV) = (millivolt)
    (S) = (siemens)
    (mM) = (milli/liter)
    (um) = (micron)
}

PARAMETER {
    gcat = 0.0025 (S/cm2)      : T type (0.1 uS whole cell)
    gcan = 0.00125 (S/cm2)     : N type (0.05 uS)
    gcap = 0.00125 (S/cm2)     : P type (0.05 uS)
    e = 40 (mV)                : fixed calcium reversal potential
    k1 = -0.0005 (mM/nA-ms)    : current-to-concentration factor
    k2 = 0.04 (/ms)            : removal rate
    ca0 = 1.35436879e-4 (mM)   : equilibrated rest value at zero bias
}

ASSIGNED {
    v (mV)
    area (um2)
    ipbca (mA/cm2)
    iT (mA/cm2)
    iN (mA/cm2)
    iP (mA/cm2)
    ICa (nA)                   : whole-cell calcium current driving the pool
    mTinf (1)
    hTinf (1)
    mNinf (1)
    hNinf (1)
    mPinf (1)
    mTtau (ms)
    hTtau (ms)
    mNtau (ms)
    hNtau (ms)
    mPtau (ms)
}

STATE {
    pbcai (mM)
    mT
    hT
    mN
    hN
    mP
}

INITIAL {
    rates(v)
    mT = mTinf
    hT = hTinf
    mN = mNinf
    hN = hNinf
    mP = mPinf
    pbcai = ca0
}

BREAKPOINT {
    SOLVE states METHOD cnexp
    iT = gcat * mT * hT * (v - e)
    iN = gcan * mN * hN * (v - e)
    iP = gcap * mP * (v - e)
    ipbca = iT + iN + iP
}

DERIVATIVE states {
    rates(v)
    ICa = (0.01) * (gcat * mT * hT + gcan * mN * hN + gcap * mP) * (v - e) * area
    pbcai' = k1 * ICa - k2 * pbcai
    mT' = (mTinf - mT) / mTtau
    hT' = (hTinf - hT) / hTtau
    mN' = (mNinf - mN) / mNtau
    hN' = (hNinf - hN) / hNtau
    mP' = (mPinf - mP) / mPtau
}

PROCEDURE rates(v (mV)) {
    UNITSOFF
    mTinf = 1 / (1 + exp(-(v + 38) / 5))
    mTtau = 5 / (exp((v + 28) / 25) + exp(-(v + 28) / 70)) + 2
    hTinf = 1 / (1 + exp((v + 70.1) / 7))
    hTtau = 20 / (exp((v + 70) / 65) + exp(-(v + 70) / 65)) + 1
    mNinf = 1 / (1 + exp(-(v + 30) / 6))
    mNtau = 5
    hNinf = 1 / (1 + exp((v + 70) / 3))
    hNtau = 25
    mPinf = 1 / (1 + exp(-(v + 17) / 3))
    mPtau = 10
    UNITSON
}
