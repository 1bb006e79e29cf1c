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

/// `out[x] = 1` where at least two of the four compass pixels `c[..][x]` are brighter than
/// `p[x] + threshold`, or at least two darker than `p[x] - threshold` (else 0), with AVX2 where the
/// CPU has it (the same comparisons on every path).
fn compass_row(p: &[f32], c: [&[f32]; 4], threshold: f32, out: &mut [u8]) {
    #[inline(always)]
    fn body(p: &[f32], c: [&[f32]; 4], t: f32, out: &mut [u8]) {
        let [a, b, cc, dd] = c;
        for (((((o, &p), &a), &b), &c), &d) in out.iter_mut().zip(p).zip(a).zip(b).zip(cc).zip(dd) {
            let (hi, lo) = (p + t, p - t);
            let nb = (a > hi) as u8 + (b > hi) as u8 + (c > hi) as u8 + (d > hi) as u8;
            let nd = (a < lo) as u8 + (b < lo) as u8 + (c < lo) as u8 + (d < lo) as u8;
            *o = (nb >= 2 || nd >= 2) as u8;
        }
    }
    rotrack_imgproc::avx2_or_portable!(body(p: &[f32], c: [&[f32]; 4], threshold: f32, out: &mut [u8]))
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
    detect_into(img, threshold, border, mask, max_corners, &mut Vec::new())
}

/// [`detect`] with `score` as the per-pixel score buffer: one kept between frames is reused
/// instead of allocated (and page-faulted in) again.
pub fn detect_into(
    img: &GrayImage,
    threshold: f32,
    border: usize,
    mask: Option<&FeatureMask>,
    max_corners: usize,
    score: &mut Vec<f32>,
) -> Vec<Corner> {
    let (w, h) = (img.width, img.height);
    let b = border.max(3);
    if w <= 2 * b + 2 || h <= 2 * b + 2 {
        return Vec::new();
    }
    let offs: [isize; 16] = CIRCLE.map(|(dx, dy)| dy * w as isize + dx);
    score.clear();
    score.resize(w * h, 0.0);
    let d = &img.data;
    let mut cand = vec![0u8; w - 2 * b];
    for y in b..h - b {
        // The mask row once per row: `None` allows everything, an empty row nothing (as
        // `FeatureMask::allows` outside the mask).
        let mask_row: Option<&[bool]> = mask.map(|m| {
            if y < m.height {
                &m.allowed[y * m.width..(y + 1) * m.width]
            } else {
                &[][..]
            }
        });
        // Any 9-arc covers at least two of the four compass pixels: that test first for the whole
        // row, in a loop the compiler vectorises.
        let row = |dy: isize, dx: isize| {
            let start = ((y as isize + dy) * w as isize + dx) as usize + b;
            &d[start..start + (w - 2 * b)]
        };
        compass_row(
            row(0, 0),
            [row(-3, 0), row(0, 3), row(3, 0), row(0, -3)],
            threshold,
            &mut cand,
        );
        for x in b..w - b {
            if cand[x - b] == 0 || mask_row.is_some_and(|r| !r.get(x).copied().unwrap_or(false)) {
                continue;
            }
            let i = y * w + x;
            let p = d[i];
            let (hi, lo) = (p + threshold, p - threshold);
            // Classify the circle first, branch-free (which side a pixel is on is unpredictable
            // on texture, and most pixels have no arc); the sums only for the few with an arc.
            let v: [f32; 16] = offs.map(|o| d[(i as isize + o) as usize]);
            let (mut bright, mut dark) = (0u32, 0u32);
            for (k, &v) in v.iter().enumerate() {
                let is_bright = v > hi;
                bright |= (is_bright as u32) << k;
                dark |= ((!is_bright && v < lo) as u32) << k;
            }
            let (arc_bright, arc_dark) = (has_arc9(bright), has_arc9(dark));
            if !arc_bright && !arc_dark {
                continue;
            }
            let (mut sb, mut sd) = (0.0f32, 0.0f32);
            for (k, &v) in v.iter().enumerate() {
                if bright & (1 << k) != 0 {
                    sb += v - hi;
                } else if dark & (1 << k) != 0 {
                    sd += lo - v;
                }
            }
            let s = match (arc_bright, arc_dark) {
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
