//! The encoder's input: resize the long side to 1024, normalise, pad bottom/right with zeros.

use rotrack_core::ColorImage;
use rotrack_infer::Tensor;

/// The side of the square encoder input.
pub const ENCODER_SIZE: usize = 1024;

/// SAM's per-channel mean (RGB, 0-255 scale).
pub const PIXEL_MEAN: [f32; 3] = [123.675, 116.28, 103.53];

/// SAM's per-channel standard deviation (RGB, 0-255 scale).
pub const PIXEL_STD: [f32; 3] = [58.395, 57.12, 57.375];

/// The factor from image pixels to the resized 1024 frame: `1024 / max(width, height)`.
pub fn resize_scale(width: u32, height: u32) -> f64 {
    ENCODER_SIZE as f64 / width.max(height).max(1) as f64
}

/// The resized size, rounded as SAM does (`int(side * scale + 0.5)`).
fn resized_size(width: u32, height: u32) -> (usize, usize) {
    let s = resize_scale(width, height);
    let r = |v: u32| ((v as f64 * s + 0.5) as usize).clamp(1, ENCODER_SIZE);
    (r(width), r(height))
}

/// Per output index along one axis: the first source index and its weights, for a triangle
/// (bilinear) filter whose support widens when shrinking, like PIL's bilinear resize.
fn axis_weights(src: usize, dst: usize) -> Vec<(usize, Vec<f32>)> {
    let scale = src as f64 / dst as f64;
    let support = scale.max(1.0);
    (0..dst)
        .map(|i| {
            let centre = (i as f64 + 0.5) * scale;
            let lo = ((centre - support).floor().max(0.0)) as usize;
            let hi = ((centre + support).ceil() as usize).min(src);
            let mut w: Vec<f32> = (lo..hi)
                .map(|j| {
                    let x = ((j as f64 + 0.5 - centre) / support).abs();
                    (1.0 - x).max(0.0) as f32
                })
                .collect();
            let sum: f32 = w.iter().sum();
            if sum > 0.0 {
                w.iter_mut().for_each(|v| *v /= sum);
            }
            (lo, w)
        })
        .collect()
}

/// The `[1, 3, 1024, 1024]` encoder input for an RGB image.
pub fn encoder_input(img: &ColorImage) -> Result<Tensor, String> {
    let (w, h) = (img.width as usize, img.height as usize);
    if w == 0 || h == 0 {
        return Err(format!("image is {w}x{h}"));
    }
    if img.data.len() != w * h * 3 {
        return Err(format!(
            "image buffer has {} bytes, expected {}",
            img.data.len(),
            w * h * 3
        ));
    }
    let (nw, nh) = resized_size(img.width, img.height);
    let xs = axis_weights(w, nw);
    let ys = axis_weights(h, nh);
    // Horizontal pass into an f32 buffer (h x nw x 3), then vertical pass with normalisation.
    let mut tmp = vec![0f32; h * nw * 3];
    for y in 0..h {
        let row = &img.data[y * w * 3..(y + 1) * w * 3];
        for (x, (lo, wts)) in xs.iter().enumerate() {
            let mut acc = [0f32; 3];
            for (k, &wt) in wts.iter().enumerate() {
                let p = &row[(lo + k) * 3..(lo + k) * 3 + 3];
                for c in 0..3 {
                    acc[c] += wt * p[c] as f32;
                }
            }
            tmp[(y * nw + x) * 3..(y * nw + x) * 3 + 3].copy_from_slice(&acc);
        }
    }
    let plane = ENCODER_SIZE * ENCODER_SIZE;
    let mut out = vec![0f32; 3 * plane];
    for (y, (lo, wts)) in ys.iter().enumerate() {
        for x in 0..nw {
            let mut acc = [0f32; 3];
            for (k, &wt) in wts.iter().enumerate() {
                let i = ((lo + k) * nw + x) * 3;
                for c in 0..3 {
                    acc[c] += wt * tmp[i + c];
                }
            }
            for c in 0..3 {
                // Round and clamp as an 8-bit resized image would be, then normalise.
                let v = acc[c].round().clamp(0.0, 255.0);
                out[c * plane + y * ENCODER_SIZE + x] = (v - PIXEL_MEAN[c]) / PIXEL_STD[c];
            }
        }
    }
    Tensor::new(vec![1, 3, ENCODER_SIZE, ENCODER_SIZE], out).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resizes_the_long_side_and_pads_with_zeros() {
        let img = ColorImage {
            width: 640,
            height: 480,
            data: vec![200; 640 * 480 * 3],
        };
        let t = encoder_input(&img).unwrap();
        assert_eq!(t.shape, vec![1, 3, 1024, 1024]);
        let plane = 1024 * 1024;
        // Inside: a constant image stays constant after resizing.
        let inside = (200.0 - PIXEL_MEAN[1]) / PIXEL_STD[1];
        assert!((t.data[plane + 767 * 1024 + 1023] - inside).abs() < 1e-5);
        // 480 * 1.6 = 768 rows; below them zero padding.
        assert_eq!(t.data[plane + 768 * 1024], 0.0);
        assert_eq!(resized_size(640, 480), (1024, 768));
        assert_eq!(resized_size(1280, 720), (1024, 576));
    }

    #[test]
    fn upscaling_interpolates_between_neighbours() {
        // Two pixels, black and white, doubled: the inner samples blend, the outer ones do not.
        let w = axis_weights(2, 4);
        assert_eq!(w[0].0, 0);
        let v: Vec<f32> = w
            .iter()
            .map(|(lo, ws)| {
                ws.iter()
                    .enumerate()
                    .map(|(k, wt)| wt * [0.0, 255.0][lo + k])
                    .sum()
            })
            .collect();
        assert!(
            (v[0] - 0.0).abs() < 1e-4 && (v[3] - 255.0).abs() < 1e-4,
            "{v:?}"
        );
        assert!(
            (v[1] - 63.75).abs() < 1e-3 && (v[2] - 191.25).abs() < 1e-3,
            "{v:?}"
        );
    }

    #[test]
    fn rejects_a_bad_buffer() {
        let img = ColorImage {
            width: 4,
            height: 4,
            data: vec![0; 5],
        };
        assert!(encoder_input(&img).unwrap_err().contains("bytes"));
    }
}
