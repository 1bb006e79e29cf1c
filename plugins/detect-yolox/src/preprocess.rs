//! Letterboxing: the image is scaled by `r = min(H/h, W/w)` with bilinear interpolation (OpenCV's
//! `INTER_LINEAR` sampling: pixel centres at +0.5, edges clamped, values rounded to 8 bits), pasted
//! at the top-left of an `H x W` canvas filled with 114, and written as planar BGR 0-255 floats —
//! exactly what the YOLOX reference demo feeds the network.

use rotrack_core::ColorImage;

/// The canvas value outside the pasted image.
pub const PAD_VALUE: f32 = 114.0;

/// One axis of the bilinear resampling: source index pairs and the weight of the second.
struct Taps {
    lo: Vec<usize>,
    hi: Vec<usize>,
    w: Vec<f32>,
}

fn taps(src_len: usize, dst_len: usize) -> Taps {
    let scale = src_len as f64 / dst_len as f64;
    let mut t = Taps {
        lo: Vec::with_capacity(dst_len),
        hi: Vec::with_capacity(dst_len),
        w: Vec::with_capacity(dst_len),
    };
    for d in 0..dst_len {
        let s = ((d as f64 + 0.5) * scale - 0.5).max(0.0);
        let lo = (s.floor() as usize).min(src_len - 1);
        let hi = (lo + 1).min(src_len - 1);
        t.lo.push(lo);
        t.hi.push(hi);
        t.w.push((s - lo as f64).clamp(0.0, 1.0) as f32);
    }
    t
}

/// Rounds a value in 0..255 to the nearest integer; a truncating cast is much faster than
/// `f32::round` in this loop and equal for non-negative values.
#[inline]
fn round8(v: f32) -> f32 {
    (v + 0.5) as u32 as f32
}

/// The letterbox scale and the size of the pasted image for an image of `w x h` on a canvas of
/// `canvas_w x canvas_h`.
pub fn letterbox_geometry(w: u32, h: u32, canvas_w: usize, canvas_h: usize) -> (f64, usize, usize) {
    // In f64 with truncation, as the reference `int(w * r)` in Python floats: f32 can land just
    // below an integer and lose a column.
    let r = (canvas_h as f64 / h as f64).min(canvas_w as f64 / w as f64);
    let new_w = ((w as f64 * r) as usize).clamp(1, canvas_w);
    let new_h = ((h as f64 * r) as usize).clamp(1, canvas_h);
    (r, new_w, new_h)
}

/// Writes the letterboxed image into `out` (planar BGR, `3 * canvas_h * canvas_w` floats) and returns
/// the scale `r` (divide network boxes by it). `img` must be a valid non-empty RGB image.
pub fn letterbox_bgr(img: &ColorImage, canvas_w: usize, canvas_h: usize, out: &mut [f32]) -> f64 {
    let plane = canvas_w * canvas_h;
    debug_assert_eq!(out.len(), 3 * plane);
    let (r, new_w, new_h) = letterbox_geometry(img.width, img.height, canvas_w, canvas_h);
    let (w, h) = (img.width as usize, img.height as usize);
    let xs = taps(w, new_w);
    let ys = taps(h, new_h);
    let src = &img.data;
    let (b_plane, rest) = out.split_at_mut(plane);
    let (g_plane, r_plane) = rest.split_at_mut(plane);
    // Separable: each needed source row is interpolated horizontally once (consecutive output rows
    // mostly share their two source rows), then output rows blend two such rows.
    let horizontal = |y: usize, buf: &mut Vec<f32>| {
        buf.clear();
        let row = &src[y * w * 3..(y + 1) * w * 3];
        for dx in 0..new_w {
            let (x0, x1, wx) = (xs.lo[dx] * 3, xs.hi[dx] * 3, xs.w[dx]);
            for c in 0..3 {
                let a = row[x0 + c] as f32;
                buf.push(a + (row[x1 + c] as f32 - a) * wx);
            }
        }
    };
    let (mut top, mut bottom) = (Vec::with_capacity(new_w * 3), Vec::with_capacity(new_w * 3));
    let (mut top_y, mut bottom_y) = (usize::MAX, usize::MAX);
    for (dy, ((&y0, &y1), &wy)) in ys.lo.iter().zip(&ys.hi).zip(&ys.w).enumerate() {
        if top_y != y0 {
            if bottom_y == y0 {
                std::mem::swap(&mut top, &mut bottom);
                std::mem::swap(&mut top_y, &mut bottom_y);
            } else {
                horizontal(y0, &mut top);
                top_y = y0;
            }
        }
        if bottom_y != y1 {
            horizontal(y1, &mut bottom);
            bottom_y = y1;
        }
        let o = dy * canvas_w;
        let (b_row, g_row, r_row) = (
            &mut b_plane[o..o + new_w],
            &mut g_plane[o..o + new_w],
            &mut r_plane[o..o + new_w],
        );
        for (dx, (t, b)) in top.chunks_exact(3).zip(bottom.chunks_exact(3)).enumerate() {
            // Rounded to 8 bits like the reference's uint8 resize output.
            r_row[dx] = round8(t[0] + (b[0] - t[0]) * wy);
            g_row[dx] = round8(t[1] + (b[1] - t[1]) * wy);
            b_row[dx] = round8(t[2] + (b[2] - t[2]) * wy);
        }
        for p in [
            &mut b_plane[o + new_w..o + canvas_w],
            &mut g_plane[o + new_w..o + canvas_w],
            &mut r_plane[o + new_w..o + canvas_w],
        ] {
            p.fill(PAD_VALUE);
        }
    }
    for p in [
        &mut b_plane[new_h * canvas_w..],
        &mut g_plane[new_h * canvas_w..],
        &mut r_plane[new_h * canvas_w..],
    ] {
        p.fill(PAD_VALUE);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pastes_top_left_in_bgr_and_pads_with_114() {
        // A 4x2 image, red on the left half, blue on the right, on an 8x8 canvas: r = 2.
        let mut data = Vec::new();
        for _y in 0..2 {
            for x in 0..4 {
                data.extend_from_slice(if x < 2 { &[200, 0, 0] } else { &[0, 0, 50] });
            }
        }
        let img = ColorImage::new(4, 2, data).unwrap();
        let mut out = vec![0.0; 3 * 64];
        let r = letterbox_bgr(&img, 8, 8, &mut out);
        assert_eq!(r, 2.0);
        let at = |c: usize, x: usize, y: usize| out[c * 64 + y * 8 + x];
        // Channel 0 is blue, channel 2 red.
        assert_eq!((at(0, 0, 0), at(2, 0, 0)), (0.0, 200.0));
        assert_eq!((at(0, 7, 3), at(2, 7, 3)), (50.0, 0.0));
        // Rows 4.. are padding.
        assert!(
            (0..3).all(|c| (0..8).all(|x| at(c, x, 4) == PAD_VALUE && at(c, x, 7) == PAD_VALUE))
        );
        // The boundary column blends the two halves.
        assert!(at(2, 3, 0) > 0.0 && at(2, 3, 0) < 200.0);
    }

    #[test]
    fn geometry_matches_the_reference_truncation() {
        assert_eq!(letterbox_geometry(640, 480, 416, 416), (0.65, 416, 312));
        assert_eq!(letterbox_geometry(512, 512, 416, 416), (0.8125, 416, 416));
        // A one-pixel-high strip still yields one row.
        assert_eq!(letterbox_geometry(5000, 1, 416, 416).2, 1);
    }

    #[test]
    fn identity_scale_copies_pixels() {
        let data: Vec<u8> = (0..4 * 4 * 3).map(|i| i as u8).collect();
        let img = ColorImage::new(4, 4, data.clone()).unwrap();
        let mut out = vec![0.0; 3 * 16];
        letterbox_bgr(&img, 4, 4, &mut out);
        for i in 0..16 {
            assert_eq!(out[32 + i], data[i * 3] as f32, "red at {i}");
            assert_eq!(out[i], data[i * 3 + 2] as f32, "blue at {i}");
        }
    }
}
