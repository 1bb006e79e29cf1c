//! Warps replayed from a BoT-SORT GMC file

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}
