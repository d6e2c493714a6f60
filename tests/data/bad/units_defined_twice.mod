: nocmodl 9.0.2 rejects (exit 1): Error: Units redefinition
: expect: error
NEURON { SUFFIX t1 }
UNITS {
    (mA) = (milliamp)
    (mA) = (milliamp)
}
