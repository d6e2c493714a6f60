//! Symbol table, NEURON variable classes and semantic checks. (In progress.)
