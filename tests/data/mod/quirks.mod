TITLE quirks seen in real files (sinew parser test)
COMMENT a COMMENT block may start on a line with text
ENDCOMMENT text after ENDCOMMENT is ignored
NEURON { SUFFIX quirks USEION ca READ cai, eca WRITE ica RANGE gbar, x, y ELECTRODE_CURRENT iel EXTERNAL ext_fn }
INDEPENDENT {t FROM 0 TO 1 WITH 1 (ms)}
UNITS { (mA) = (milliamp) (mV) = (millivolt) (mM) = (milli/liter) }
PARAMETER {
	gbar=.001(mho/cm2)<0,1e9>
	x = -1e-3
	y = 1E+2 (/mV)
	a = 2 (/ms)
	tiny = 1.e-9
	celsius (degC)
	v (mV)
}
ASSIGNED { ica (mA/cm2) cai (mM) eca (mV) iel (nA) z[3] w }
STATE { m h n }
? a question mark starts a comment too
BREAKPOINT {LOCAL q
	SOLVE states METHOD derivimplicit
	COMMENT
	a comment block inside a block
	ENDCOMMENT
	q = -2^2 + !0 - (-x)	: unary minus binds looser than ^
	ica = gbar*m*m*h*(v - eca)*(1e-4)*exp(-.08(/mV)*(v+70))
	iel = 0
	if (q > 1 && q < 2 || !(q == 3)) { w = 1 } else { if (q != 4) { w = 2 } }
	while (q > 10) { q = q/2 }
	w = 2^-x + 2 (ms)/1 (ms)
	z[0] = 1  z[1] = z[0]*2 z[2] = 3 (mV)
}
DERIVATIVE states {
	m' = (1 - m)/2
	h' = -h/a
	n' = -n
}
FUNCTION f(v (mV)) (mV) { f = v*2^3^2/(1 + 2)*(3 - 1) }
PROCEDURE nothing() { }
