//! H.264 byte streams: the length-prefixed NAL units of MP4 samples (ISO/IEC 14496-15) and the
//! start-code (Annex B) stream that decoders and encoders speak.

/// The Annex B start code written before each NAL unit.
pub const START_CODE: [u8; 4] = [0, 0, 0, 1];

/// NAL unit types used here (ITU-T H.264 table 7-1).
pub mod nal {
    /// Coded slice of an IDR picture.
    pub const IDR: u8 = 5;
    /// Sequence parameter set.
    pub const SPS: u8 = 7;
    /// Picture parameter set.
    pub const PPS: u8 = 8;
}

/// The type of a NAL unit (the low 5 bits of its first byte); `None` for an empty unit.
pub fn nal_type(unit: &[u8]) -> Option<u8> {
    unit.first().map(|b| b & 0x1f)
}

/// Appends the NAL units of an MP4 sample (each preceded by its big-endian length of
/// `length_size` bytes: 1, 2 or 4) to `out` as Annex B. A length that runs past the sample is an
/// error saying where; zero-length units are skipped.
pub fn sample_to_annex_b(
    sample: &[u8],
    length_size: usize,
    out: &mut Vec<u8>,
) -> Result<(), String> {
    if !matches!(length_size, 1 | 2 | 4) {
        return Err(format!("NAL length size {length_size} (must be 1, 2 or 4)"));
    }
    let mut at = 0usize;
    while at < sample.len() {
        let Some(prefix) = sample.get(at..at + length_size) else {
            return Err(format!(
                "a NAL length at byte {at} is cut off ({} bytes left)",
                sample.len() - at
            ));
        };
        let len = prefix
            .iter()
            .fold(0usize, |n, &b| (n << 8) | usize::from(b));
        at += length_size;
        let Some(unit) = sample.get(at..at.saturating_add(len)) else {
            return Err(format!(
                "a NAL unit of {len} bytes at byte {at} runs past the sample's {} bytes",
                sample.len()
            ));
        };
        if !unit.is_empty() {
            out.extend_from_slice(&START_CODE);
            out.extend_from_slice(unit);
        }
        at += len;
    }
    Ok(())
}

/// The NAL units of an Annex B stream (start codes of 3 or 4 bytes removed; trailing zero bytes
/// of a unit, which belong to the next start code, trimmed).
pub fn annex_b_units(stream: &[u8]) -> Vec<&[u8]> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i + 3 <= stream.len() {
        if stream[i] == 0 && stream[i + 1] == 0 && stream[i + 2] == 1 {
            starts.push(i + 3);
            i += 3;
        } else {
            i += 1;
        }
    }
    let mut units = Vec::with_capacity(starts.len());
    for (k, &s) in starts.iter().enumerate() {
        let end = starts.get(k + 1).map_or(stream.len(), |&n| n - 3);
        let mut unit = &stream[s..end.max(s)];
        while let [rest @ .., 0] = unit {
            unit = rest;
        }
        if !unit.is_empty() {
            units.push(unit);
        }
    }
    units
}

/// The NAL units as an MP4 sample: each preceded by its 4-byte big-endian length.
pub fn units_to_sample(units: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(units.iter().map(|u| u.len() + 4).sum());
    for u in units {
        out.extend_from_slice(&(u.len() as u32).to_be_bytes());
        out.extend_from_slice(u);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_prefixed_units_become_start_codes_and_back() {
        let units: [&[u8]; 3] = [&[0x67, 1, 2], &[0x68, 3], &[0x65, 0, 0, 1, 9]];
        let sample = units_to_sample(&units);
        let mut annex = Vec::new();
        sample_to_annex_b(&sample, 4, &mut annex).unwrap();
        // The third unit holds 00 00 01 inside it: a real stream escapes it (emulation
        // prevention), so only the first two round-trip through start-code splitting.
        let back = annex_b_units(&annex);
        assert_eq!(back[0], units[0]);
        assert_eq!(back[1], units[1]);
        assert_eq!(nal_type(back[0]), Some(nal::SPS));
        let mut short = Vec::new();
        let e = sample_to_annex_b(&sample[..sample.len() - 1], 4, &mut short).unwrap_err();
        assert!(e.contains("runs past the sample"), "{e}");
        let e = sample_to_annex_b(&[0, 0], 4, &mut short).unwrap_err();
        assert!(e.contains("cut off"), "{e}");
        assert!(sample_to_annex_b(&sample, 3, &mut short).is_err());
    }

    #[test]
    fn two_byte_lengths_and_empty_units() {
        let sample = [0, 0, 0, 2, 0x41, 7];
        let mut annex = Vec::new();
        sample_to_annex_b(&sample, 2, &mut annex).unwrap();
        assert_eq!(annex, [0, 0, 0, 1, 0x41, 7]);
    }
}
