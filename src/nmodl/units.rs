//! Unit library (CODATA 2018) and the opt-in unit check. (In progress.)
