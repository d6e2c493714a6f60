//! mech
