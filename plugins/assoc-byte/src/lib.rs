//! ByteTrack two-stage IoU association with the BoT-SORT options

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}
