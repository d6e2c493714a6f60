: nocmodl 9.0.2 rejects (exit 134): nocmodl: /project/src/nocmodl/nocpout.cpp:3338: void set_inside_func(Symbol*): Assertion `funcs.count(s) == 0' failed.
: expect: error
NEURON { SUFFIX t1 }
FUNCTION f() { f = 1 }
FUNCTION f() { f = 2 }
