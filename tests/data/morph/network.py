# A small network for tests/neuron_export.rs: point processes, artificial cells, NetCons and a changed
# GLOBAL, all to be exported by scripts/neuron-export.py and run by sinew as NEURON runs them.
#   cell a: hh soma with a passive dendrite, driven by an IClamp; its soma voltage is the source of
#           a NetCon (threshold -20 mV) onto cell b's Exp2Syn.
#   cell b: hh soma and a passive dendrite (nseg 3) with an ExpSyn at x = 0.3 (the middle segment's
#           node) and another at its 1 end; a NetStim drives the ExpSyn and the Exp2Syn with delays.
#   an IntFire1 driven by the NetStim drives cell b's ExpSyn; a noisy NetStim drives the end ExpSyn.
#   cell c: hh soma under an SEClamp; cell d: a passive soma under a VClamp (dur/amp arrays).
#   NetCons without a target record spikes of cell a, cell b and the IntFire1.
def cell(name, dend_nseg):
    soma = h.Section(name=name + "_soma")
    soma.L = soma.diam = 20
    soma.insert("hh")
    dend = h.Section(name=name + "_dend")
    dend.connect(soma(1))
    dend.L, dend.diam, dend.nseg = 200, 2, dend_nseg
    dend.insert("pas")
    dend.g_pas = 2e-4
    return soma, dend


a_soma, a_dend = cell("a", 5)
b_soma, b_dend = cell("b", 3)
c_soma = h.Section(name="c_soma")
c_soma.L = c_soma.diam = 15
c_soma.insert("hh")
d_soma = h.Section(name="d_soma")
d_soma.L = d_soma.diam = 10
d_soma.insert("pas")

stim = h.IClamp(a_soma(0.5))
stim.delay, stim.dur, stim.amp = 2, 1.5, 0.6
stim2 = h.IClamp(a_soma(0.5))
stim2.delay, stim2.dur, stim2.amp = 20, 2, 0.7

esyn = h.ExpSyn(b_dend(0.3))
esyn.tau, esyn.e = 3, 0
end_syn = h.ExpSyn(b_dend(1))
end_syn.tau = 1.5
e2syn = h.Exp2Syn(b_soma(0.5))
e2syn.tau1, e2syn.tau2 = 0.5, 4

ns = h.NetStim()
ns.start, ns.interval, ns.number, ns.noise = 5, 7, 5, 0
noisy = h.NetStim()
noisy.start, noisy.interval, noisy.number, noisy.noise = 1, 4, 20, 0.7
fire = h.IntFire1()
fire.tau, fire.refrac = 8, 2

netcons = []


def connect(source, target, delay, weight, threshold=None, sec=None):
    nc = h.NetCon(source, target, sec=sec) if sec is not None else h.NetCon(source, target)
    nc.delay = delay
    nc.weight[0] = weight
    if threshold is not None:
        nc.threshold = threshold
    netcons.append(nc)
    return nc


connect(ns, esyn, 2, 0.002)
connect(ns, e2syn, 1.5, 0.003)
connect(a_soma(0.5)._ref_v, e2syn, 3, 0.01, threshold=-20, sec=a_soma)
connect(ns, fire, 0.5, 0.6)
connect(fire, esyn, 0.5, 0.004)
connect(noisy, end_syn, 1, 0.001)
connect(a_soma(0.5)._ref_v, None, 1, 0, sec=a_soma)
connect(b_soma(0.5)._ref_v, None, 1, 0, threshold=0, sec=b_soma)
connect(fire, None, 1, 0)

se = h.SEClamp(c_soma(0.5))
se.dur1, se.amp1, se.dur2, se.amp2, se.dur3, se.amp3, se.rs = 5, -65, 10, -20, 8, -70, 0.5
vc = h.VClamp(d_soma(0.5))
vc.dur[0], vc.dur[1], vc.dur[2] = 3, 6, 4
vc.amp[0], vc.amp[1], vc.amp[2] = -65, -30, -60

h.usetable_hh = 0
h.tstop = 40
h.dt = 0.025
