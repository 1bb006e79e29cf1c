//! Text in a real font: DejaVu Sans Mono Bold (the `dejavu` crate embeds it), rasterised once per
//! size by `ab_glyph` into coverage bitmaps of the printable ASCII characters, then blended glyph
//! by glyph, so a label costs a few small copies and no outline work per frame.

use ab_glyph::{Font as _, FontRef, PxScale, ScaleFont as _};

use crate::canvas::Canvas;

/// One character's coverage bitmap and metrics at the font's size.
#[derive(Debug, Clone, Default)]
struct Glyph {
    /// Offset of the bitmap from the pen position: x right, y down from the line's top.
    left: i32,
    top: i32,
    width: u32,
    height: u32,
    /// `width * height` coverage values, 0 (none) to 255 (full).
    coverage: Vec<u8>,
}

/// The printable ASCII characters of DejaVu Sans Mono Bold at one pixel size.
#[derive(Debug, Clone)]
pub struct Font {
    glyphs: Vec<Glyph>,
    /// Horizontal advance (monospace: one for every character), pixels.
    advance: f32,
    /// Line height (ascent - descent), pixels.
    height: u32,
}

/// The first and last characters rasterised; others are drawn as `?`.
const FIRST: u8 = b' ';
const LAST: u8 = b'~';

impl Font {
    /// The font at `px` pixels per em (clamped to 6..=96).
    pub fn new(px: f32) -> Font {
        let px = px.clamp(6.0, 96.0);
        // The bytes are the crate's embedded TTF: parsing them cannot fail.
        let font = FontRef::try_from_slice(dejavu::sans_mono::bold())
            .expect("the embedded DejaVu Sans Mono Bold parses");
        let scaled = font.as_scaled(PxScale::from(px));
        let ascent = scaled.ascent();
        let height = (ascent - scaled.descent()).ceil().max(1.0) as u32;
        let advance = scaled.h_advance(scaled.glyph_id('0'));
        let glyphs = (FIRST..=LAST)
            .map(|c| {
                let glyph = scaled
                    .glyph_id(c as char)
                    .with_scale_and_position(px, ab_glyph::point(0.0, ascent));
                let Some(outline) = font.outline_glyph(glyph) else {
                    return Glyph::default();
                };
                let b = outline.px_bounds();
                let (w, h) = (b.width().max(0.0) as u32, b.height().max(0.0) as u32);
                let mut coverage = vec![0u8; (w * h) as usize];
                outline.draw(|x, y, c| {
                    if x < w && y < h {
                        coverage[(y * w + x) as usize] = (c.clamp(0.0, 1.0) * 255.0).round() as u8;
                    }
                });
                Glyph {
                    left: b.min.x.floor() as i32,
                    top: b.min.y.floor() as i32,
                    width: w,
                    height: h,
                    coverage,
                }
            })
            .collect();
        Font {
            glyphs,
            advance,
            height,
        }
    }

    /// Line height in pixels.
    pub fn line_height(&self) -> u32 {
        self.height
    }

    /// Width in pixels of `text` on one line.
    pub fn width(&self, text: &str) -> u32 {
        (text.chars().count() as f32 * self.advance).ceil() as u32
    }

    /// Draws `text` with the top-left corner of its line box at `(x, y)`; pixels outside the
    /// image are skipped.
    pub fn draw(&self, canvas: &mut Canvas<'_>, x: i64, y: i64, text: &str, color: [u8; 3]) {
        for (i, c) in text.chars().enumerate() {
            let code = if (FIRST as u32..=LAST as u32).contains(&(c as u32)) {
                c as u8
            } else {
                b'?'
            };
            let g = &self.glyphs[(code - FIRST) as usize];
            let gx = x + (i as f32 * self.advance).round() as i64 + g.left as i64;
            let gy = y + g.top as i64;
            for row in 0..g.height {
                let cov = &g.coverage[(row * g.width) as usize..((row + 1) * g.width) as usize];
                for (col, &a) in cov.iter().enumerate() {
                    if a > 0 {
                        canvas.blend(gx + col as i64, gy + row as i64, color, a);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::ColorImage;

    #[test]
    fn digits_have_ink_and_a_monospace_width() {
        let font = Font::new(14.0);
        assert!(font.line_height() >= 12 && font.line_height() <= 20);
        assert_eq!(font.width("0000"), font.width("#1.2"));
        let mut img = ColorImage {
            width: 80,
            height: 30,
            data: vec![0; 80 * 30 * 3],
        };
        font.draw(&mut Canvas::new(&mut img), 2, 2, "12 ok", [255, 255, 255]);
        let lit = img.data.chunks(3).filter(|p| p[0] > 128).count();
        assert!(lit > 40, "{lit} lit pixels");
        // Nothing is drawn right of the text's width.
        let right = 2 + font.width("12 ok") as usize + 1;
        for y in 0..30 {
            for x in right..80 {
                assert_eq!(img.data[(y * 80 + x) * 3], 0, "({x}, {y})");
            }
        }
    }
}
