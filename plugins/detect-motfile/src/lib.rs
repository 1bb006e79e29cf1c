//! Detections from a MOTChallenge det.txt

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}
