//! Drawing primitives on a [`ColorImage`]: blended pixels, rectangles, thick lines, point markers
//! and mask outlines. Everything clips at the image border, so shapes partly or wholly outside the
//! image are safe to draw.

use rotrack_core::{ColorImage, TrackMask};

/// A drawing surface over an RGB image.
#[derive(Debug)]
pub struct Canvas<'a> {
    img: &'a mut ColorImage,
}

/// The shape of a point marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// A filled disc.
    Disc,
    /// A ring (a hollow disc).
    Ring,
    /// A filled diamond.
    Diamond,
    /// A filled square.
    Square,
    /// A hollow square.
    HollowSquare,
    /// A hollow diamond.
    HollowDiamond,
    /// A diagonal cross.
    Cross,
}

impl<'a> Canvas<'a> {
    /// A canvas drawing into `img`.
    pub fn new(img: &'a mut ColorImage) -> Self {
        Canvas { img }
    }

    /// Image width.
    pub fn width(&self) -> u32 {
        self.img.width
    }

    /// Image height.
    pub fn height(&self) -> u32 {
        self.img.height
    }

    /// Blends `color` over the pixel `(x, y)` with opacity `alpha` (0-255); outside: nothing.
    #[inline]
    pub fn blend(&mut self, x: i64, y: i64, color: [u8; 3], alpha: u8) {
        if x < 0 || y < 0 || x >= self.img.width as i64 || y >= self.img.height as i64 {
            return;
        }
        let i = (y as usize * self.img.width as usize + x as usize) * 3;
        let px = &mut self.img.data[i..i + 3];
        if alpha == 255 {
            px.copy_from_slice(&color);
        } else {
            let a = alpha as u32;
            for (p, c) in px.iter_mut().zip(color) {
                *p = ((c as u32 * a + *p as u32 * (255 - a) + 127) / 255) as u8;
            }
        }
    }

    /// Fills the rectangle of pixels `x1..=x2`, `y1..=y2` (clipped) with `color` at `alpha`.
    pub fn fill_rect(&mut self, x1: i64, y1: i64, x2: i64, y2: i64, color: [u8; 3], alpha: u8) {
        let (w, h) = (self.img.width as i64, self.img.height as i64);
        let (x1, x2) = (x1.max(0), x2.min(w - 1));
        let (y1, y2) = (y1.max(0), y2.min(h - 1));
        for y in y1..=y2 {
            for x in x1..=x2 {
                self.blend(x, y, color, alpha);
            }
        }
    }

    /// The outline of the rectangle `x1..=x2`, `y1..=y2`, `thickness` pixels wide, inwards.
    pub fn rect(&mut self, x1: i64, y1: i64, x2: i64, y2: i64, color: [u8; 3], thickness: i64) {
        let t = thickness.max(1) - 1;
        self.fill_rect(x1, y1, x2, y1 + t, color, 255);
        self.fill_rect(x1, y2 - t, x2, y2, color, 255);
        self.fill_rect(x1, y1, x1 + t, y2, color, 255);
        self.fill_rect(x2 - t, y1, x2, y2, color, 255);
    }

    /// A line from `(x0, y0)` to `(x1, y1)`, `thickness` pixels wide, at `alpha`.
    pub fn line(&mut self, p0: (f64, f64), p1: (f64, f64), color: [u8; 3], thickness: i64, a: u8) {
        let (dx, dy) = (p1.0 - p0.0, p1.1 - p0.1);
        let steps = dx.abs().max(dy.abs()).ceil().clamp(1.0, 1e5) as i64;
        let r = (thickness.max(1) - 1) / 2;
        let extra = (thickness.max(1) - 1) - r;
        let mut last = (i64::MIN, i64::MIN);
        for s in 0..=steps {
            let f = s as f64 / steps as f64;
            let (x, y) = (
                (p0.0 + dx * f).round() as i64,
                (p0.1 + dy * f).round() as i64,
            );
            if (x, y) == last {
                continue;
            }
            last = (x, y);
            // A square brush: overlapping steps of a translucent line blend twice at corners,
            // which is invisible at trail opacities.
            for oy in -r..=extra {
                for ox in -r..=extra {
                    self.blend(x + ox, y + oy, color, a);
                }
            }
        }
    }

    /// A marker of `shape` centred on `(x, y)`, `r` pixels in radius, in `color` with a dark
    /// one-pixel rim so it shows on any background.
    pub fn marker(&mut self, x: f64, y: f64, r: i64, shape: Marker, color: [u8; 3]) {
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        let rim = [20, 20, 20];
        let r = r.max(2);
        for oy in -(r + 1)..=(r + 1) {
            for ox in -(r + 1)..=(r + 1) {
                let d2 = ox * ox + oy * oy;
                let (inside, on_rim) = match shape {
                    Marker::Disc => (d2 <= r * r, d2 <= (r + 1) * (r + 1)),
                    Marker::Ring => {
                        let ring = d2 <= r * r && d2 >= (r - 2).max(0).pow(2);
                        (ring, d2 <= (r + 1) * (r + 1) && d2 >= (r - 3).max(0).pow(2))
                    }
                    Marker::Diamond => {
                        let m = ox.abs() + oy.abs();
                        (m <= r, m <= r + 1)
                    }
                    Marker::Square => {
                        let m = ox.abs().max(oy.abs());
                        (m < r, m <= r)
                    }
                    Marker::HollowSquare => {
                        let m = ox.abs().max(oy.abs());
                        (m < r && m >= r - 2, m <= r && m >= r - 3)
                    }
                    Marker::HollowDiamond => {
                        let m = ox.abs() + oy.abs();
                        (m <= r && m >= r - 2, m <= r + 1 && m >= r - 3)
                    }
                    Marker::Cross => {
                        let on = (ox - oy).abs() <= 1 || (ox + oy).abs() <= 1;
                        let m = ox.abs().max(oy.abs());
                        (on && m < r, (ox - oy).abs() <= 2 || (ox + oy).abs() <= 2)
                    }
                };
                if inside {
                    self.blend(cx + ox, cy + oy, color, 255);
                } else if on_rim && ox.abs().max(oy.abs()) <= r + 1 {
                    self.blend(cx + ox, cy + oy, rim, 255);
                }
            }
        }
    }

    /// Tints the pixels of `mask` with `color` at `fill` opacity and draws its boundary (mask
    /// pixels with a 4-neighbour outside it) opaque.
    pub fn mask(&mut self, mask: &TrackMask, color: [u8; 3], fill: u8) {
        for cy in 0..mask.height as i64 {
            for cx in 0..mask.width as i64 {
                let (x, y) = (mask.x as i64 + cx, mask.y as i64 + cy);
                if !mask.contains(x, y) {
                    continue;
                }
                let edge = !(mask.contains(x - 1, y)
                    && mask.contains(x + 1, y)
                    && mask.contains(x, y - 1)
                    && mask.contains(x, y + 1));
                if edge {
                    self.blend(x, y, color, 255);
                } else if fill > 0 {
                    self.blend(x, y, color, fill);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn black(w: u32, h: u32) -> ColorImage {
        ColorImage {
            width: w,
            height: h,
            data: vec![0; (w * h * 3) as usize],
        }
    }

    fn at(img: &ColorImage, x: u32, y: u32) -> [u8; 3] {
        let i = ((y * img.width + x) * 3) as usize;
        [img.data[i], img.data[i + 1], img.data[i + 2]]
    }

    #[test]
    fn shapes_outside_the_image_clip_without_panicking() {
        let mut img = black(10, 8);
        let mut c = Canvas::new(&mut img);
        c.rect(-50, -50, 100, 100, [255, 0, 0], 3);
        c.line((-100.0, -5.0), (200.0, 50.0), [0, 255, 0], 3, 255);
        for shape in [
            Marker::Disc,
            Marker::Ring,
            Marker::Diamond,
            Marker::Square,
            Marker::HollowSquare,
            Marker::HollowDiamond,
            Marker::Cross,
        ] {
            c.marker(-3.0, 9.0, 6, shape, [0, 0, 255]);
            c.marker(1e9, -1e9, 6, shape, [0, 0, 255]);
        }
        c.fill_rect(i64::MIN / 2, 3, i64::MAX / 2, 3, [9, 9, 9], 255);
        assert_eq!(at(&img, 5, 3), [9, 9, 9]);
    }

    #[test]
    fn rect_draws_its_border_and_leaves_the_inside() {
        let mut img = black(20, 20);
        Canvas::new(&mut img).rect(2, 3, 12, 15, [255, 255, 0], 2);
        assert_eq!(at(&img, 2, 3), [255, 255, 0]);
        assert_eq!(at(&img, 3, 4), [255, 255, 0]);
        assert_eq!(at(&img, 12, 15), [255, 255, 0]);
        assert_eq!(at(&img, 4, 5), [0, 0, 0]);
        assert_eq!(at(&img, 13, 16), [0, 0, 0]);
    }

    #[test]
    fn blend_mixes_by_alpha() {
        let mut img = black(1, 1);
        Canvas::new(&mut img).blend(0, 0, [200, 100, 0], 128);
        assert_eq!(at(&img, 0, 0), [100, 50, 0]);
    }

    #[test]
    fn mask_boundary_is_opaque_and_inside_is_tinted() {
        let mut img = black(12, 12);
        let mask = TrackMask {
            frame: 1,
            id: 1,
            x: 2,
            y: 2,
            width: 5,
            height: 5,
            data: vec![1; 25],
            background: Vec::new(),
        };
        Canvas::new(&mut img).mask(&mask, [0, 200, 0], 64);
        assert_eq!(at(&img, 2, 4), [0, 200, 0]);
        assert_eq!(at(&img, 4, 4)[1], 50);
        assert_eq!(at(&img, 8, 8), [0, 0, 0]);
    }
}
