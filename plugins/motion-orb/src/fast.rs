//! FAST-9 corners (Rosten and Drummond 2006): a pixel is a corner when 9 contiguous pixels of the
//! 16-pixel circle of radius 3 around it are all brighter, or all darker, than it by a threshold.

use rotrack_imgproc::{FeatureMask, GrayImage};

/// Circle of radius 3, clockwise from the top.
const CIRCLE: [(isize, isize); 16] = [
    (0, -3),
    (1, -3),
    (2, -2),
    (3, -1),
    (3, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 3),
    (-1, 3),
    (-2, 2),
    (-3, 1),
    (-3, 0),
    (-3, -1),
    (-2, -2),
    (-1, -3),
];

/// A detected corner: integer position and its strength.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// Column.
    pub x: usize,
    /// Row.
    pub y: usize,
    /// Sum of the circle's differences beyond the threshold (larger is stronger).
    pub score: f32,
}

/// Whether a 16-bit circular mask holds 9 contiguous set bits.
#[inline]
fn has_arc9(bits: u32) -> bool {
    let m = bits | (bits << 16);
    let mut r = m;
    for s in 1..9 {
        r &= m >> s;
    }
    r != 0
}

/// FAST-9 corners of `img` at `threshold`, non-maximum suppressed over 3x3 neighbourhoods, at
/// least `border` pixels from the image edge and where `mask` allows; strongest first, at most
/// `max_corners` (ties in raster order, so the result is deterministic).
pub fn detect(
    img: &GrayImage,
    threshold: f32,
    border: usize,
    mask: Option<&FeatureMask>,
    max_corners: usize,
) -> Vec<Corner> {
    let (w, h) = (img.width, img.height);
    let b = border.max(3);
    if w <= 2 * b + 2 || h <= 2 * b + 2 {
        return Vec::new();
    }
    let offs: Vec<isize> = CIRCLE
        .iter()
        .map(|&(dx, dy)| dy * w as isize + dx)
        .collect();
    let mut score = vec![0.0f32; w * h];
    let d = &img.data;
    for y in b..h - b {
        for x in b..w - b {
            if mask.is_some_and(|m| !m.allows(x, y)) {
                continue;
            }
            let i = y * w + x;
            let p = d[i];
            let (hi, lo) = (p + threshold, p - threshold);
            // Any 9-arc covers at least two of the four compass pixels: reject early.
            let c = [
                d[(i as isize + offs[0]) as usize],
                d[(i as isize + offs[4]) as usize],
                d[(i as isize + offs[8]) as usize],
                d[(i as isize + offs[12]) as usize],
            ];
            let nb = c.iter().filter(|&&v| v > hi).count();
            let nd = c.iter().filter(|&&v| v < lo).count();
            if nb < 2 && nd < 2 {
                continue;
            }
            let (mut bright, mut dark) = (0u32, 0u32);
            let (mut sb, mut sd) = (0.0f32, 0.0f32);
            for (k, &o) in offs.iter().enumerate() {
                let v = d[(i as isize + o) as usize];
                if v > hi {
                    bright |= 1 << k;
                    sb += v - hi;
                } else if v < lo {
                    dark |= 1 << k;
                    sd += lo - v;
                }
            }
            let s = match (has_arc9(bright), has_arc9(dark)) {
                (true, true) => sb.max(sd),
                (true, false) => sb,
                (false, true) => sd,
                (false, false) => continue,
            };
            score[i] = s + 1e-3; // strictly positive for every corner
        }
    }
    let mut out = Vec::new();
    for y in b..h - b {
        for x in b..w - b {
            let i = y * w + x;
            let s = score[i];
            if s <= 0.0 {
                continue;
            }
            // Strict maximum against later neighbours, non-strict against earlier ones: one
            // winner per plateau, chosen by raster order.
            let earlier = [i - w - 1, i - w, i - w + 1, i - 1];
            let later = [i + 1, i + w - 1, i + w, i + w + 1];
            if earlier.iter().all(|&j| s > score[j]) && later.iter().all(|&j| s >= score[j]) {
                out.push(Corner { x, y, score: s });
            }
        }
    }
    out.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then((a.y, a.x).cmp(&(b.y, b.x)))
    });
    out.truncate(max_corners);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_test_needs_nine_contiguous_bits() {
        assert!(has_arc9(0b1_1111_1111));
        assert!(has_arc9(0b1111_0000_0011_1111), "an arc that wraps around");
        assert!(!has_arc9(0b1111_1111));
        assert!(!has_arc9(0b1010_1010_1010_1010));
    }

    #[test]
    fn finds_a_bright_pixel_and_respects_mask_and_border() {
        let img = GrayImage::from_fn(40, 40, |x, y| if x == 20 && y == 20 { 200.0 } else { 10.0 });
        let c = detect(&img, 20.0, 3, None, 100);
        assert_eq!(c.len(), 1, "{c:?}");
        assert_eq!((c[0].x, c[0].y), (20, 20));
        let mut mask = FeatureMask::all(40, 40);
        mask.clear_box(15.0, 15.0, 25.0, 25.0);
        assert!(detect(&img, 20.0, 3, Some(&mask), 100).is_empty());
        assert!(detect(&img, 20.0, 19, None, 100).is_empty());
        assert!(detect(&GrayImage::zeros(40, 40), 20.0, 3, None, 100).is_empty());
    }
}
