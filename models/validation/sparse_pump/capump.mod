TITLE capump: a calcium shell with two buffers and a membrane pump, solved by METHOD sparse

COMMENT
Written for sinew's validation suite. Exercises what real-world buffering models (cdp-style
calcium pools) rely on and what a plain Newton loop does not reproduce:
- the reactions are nonlinear (ca + B <-> CaB), so NEURON's sparse iteration stops on the summed
  absolute change (1e-6), clamps negative states to 0, and runs the block once more at the answer
  (`cai = ca` below sees the final ca);
- the pump occupancy has its own COMPARTMENT (a membrane area) and a CONSERVE whose total is
  written in that compartment's units: nocmodl weights each CONSERVE term by its state's volume;
- CaB2 is in no COMPARTMENT (volume 1), and the shell lists B twice, as real files do;
- the influx comes through a `<<` flux from ica, and ipump uses f_flux - b_flux.
ENDCOMMENT

NEURON {
    SUFFIX capump
    USEION ca READ ica, cai WRITE cai
    RANGE ipump, Btot, pumpdens
}

UNITS {
    (molar) = (1/liter)
    (mM) = (millimolar)
    (mA) = (milliamp)
    (mol) = (1)
    FARADAY = (faraday) (10000 coulomb)
    PI = (pi) (1)
}

PARAMETER {
    Btot = 0.2 (mM)
    kon = 5 (/ms mM)
    koff = 0.05 (/ms)
    kon2 = 1 (/ms mM)
    koff2 = 0.3 (/ms)
    kbind = 2e-3 (/mM-ms)
    kunbind = 2e-5 (/ms)
    kout = 8e-5 (/ms)
    pumpdens = 2e-9 (mol/cm2)
    shell = 0.25 (1)
    ca0 = 5e-5 (mM)
}

ASSIGNED {
    diam (um)
    ica (mA/cm2)
    cai (mM)
    ipump (mA/cm2)
    area_pump (um)
}

STATE {
    ca (mM) <1e-7>
    B (mM)
    CaB (mM)
    CaB2 (mM)
    pump (mol/cm2) <1e-15>
    capmp (mol/cm2) <1e-15>
}

BREAKPOINT {
    SOLVE shellkin METHOD sparse
}

INITIAL {
    area_pump = PI*diam
    ca = ca0
    B = Btot/(1 + kon*ca0/koff)
    CaB = Btot - B
    CaB2 = 0
    pump = pumpdens
    capmp = 0
    cai = ca
}

KINETIC shellkin {
    COMPARTMENT diam*diam*shell {ca B CaB B}
    COMPARTMENT (1e10)*area_pump {pump capmp}
    ~ ca + pump <-> capmp (kbind*area_pump*(1e10), kunbind*area_pump*(1e10))
    ~ capmp <-> pump (kout*area_pump*(1e10), 0)
    CONSERVE pump + capmp = pumpdens*area_pump*(1e10)
    ipump = 2*FARADAY*(f_flux - b_flux)/area_pump
    ~ ca << (-ica*PI*diam/(2*FARADAY))
    ~ ca + B <-> CaB (kon*diam*diam*shell, koff*diam*diam*shell)
    ~ ca + CaB <-> CaB2 (kon2*diam*diam*shell, koff2*diam*diam*shell)
    cai = ca
}
