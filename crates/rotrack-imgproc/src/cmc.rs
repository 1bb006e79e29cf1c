//! The driver shared by the image-based camera motion compensators: [`ImageCmc`] does what every
//! method does around its own feature or alignment step ([`AlignStep`]).
//!
//! Per frame it converts the colour image to grayscale and downscales it ([`frame_gray`]), builds
//! the feature mask (image border and detection boxes) the step asks for, lets the step prepare the
//! frame (features, pyramid, ...), and aligns the previous prepared frame to it. A successful warp is
//! rescaled to full resolution ([`rescale_warp`]); a failed one gives the identity with a
//! `tracing::warn!` and a count in `failures()`. The first frame gives the identity. A frame whose
//! downscaled size differs from the previous one is an error.

use rotrack_core::{Affine2, Detection, Error, MotionCompensator, MotionInput, Result, Warp};

use crate::frame::{frame_gray, rescale_warp};
use crate::gray::GrayImage;
use crate::mask::FeatureMask;

/// Which feature mask the driver builds on the downscaled frame for [`AlignStep::prepare`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaskSpec {
    /// Masked border, fraction of each side (BoT-SORT: 0.02).
    pub border: f64,
    /// Whether the frame's detection boxes are masked too.
    pub detections: bool,
}

/// What the driver knows of the current frame besides its grayscale image.
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    /// The frame's detections, full-resolution pixels.
    pub detections: &'a [Detection],
    /// The downscale factor of the grayscale image.
    pub downscale: usize,
    /// The mask of [`AlignStep::mask_spec`], at the grayscale image's size; `None` when the step
    /// asked for none.
    pub mask: Option<&'a FeatureMask>,
}

impl FrameView<'_> {
    /// A mask of a `width x height` image made from the downscaled frame by a further reduction of
    /// `level_scale` (e.g. `2^l` for pyramid level `l`): the outer `border` fraction and every
    /// detection box masked out.
    pub fn mask_for(
        &self,
        width: usize,
        height: usize,
        border: f64,
        level_scale: f64,
    ) -> FeatureMask {
        FeatureMask::for_frame(
            width,
            height,
            border,
            self.detections,
            self.downscale as f64 * level_scale,
        )
    }
}

/// The per-method half of an image-based motion compensator: its config, how it prepares a frame
/// and how it aligns two prepared frames.
pub trait AlignStep: Sized + Send {
    /// The config the plugin registers (serde, `deny_unknown_fields`).
    type Config;
    /// What the method keeps of a frame to align the next frame to it.
    type Prepared: Send;

    /// The component's name in errors and warnings, e.g. `"motion orb"`.
    const NAME: &'static str;

    /// The step for `cfg`, or why the config is invalid.
    fn new(cfg: Self::Config) -> std::result::Result<Self, String>;

    /// The integer downscale applied before estimation (at least 1).
    fn downscale(&self) -> usize;

    /// The feature mask to build for [`Self::prepare`]; `None` for none.
    fn mask_spec(&self) -> Option<MaskSpec>;

    /// Prepares the current frame's downscaled grayscale image.
    fn prepare(&mut self, gray: GrayImage, view: &FrameView<'_>) -> Self::Prepared;

    /// The warp taking `prev` to `cur`, downscaled pixels, or why there is none (the driver counts a
    /// failure and gives the identity). `last` is the warp estimated for `prev` itself (from the
    /// frame before it), when there was one: a prediction of this frame's motion.
    fn align(
        &mut self,
        prev: &Self::Prepared,
        cur: &Self::Prepared,
        last: Option<&Affine2>,
    ) -> std::result::Result<Affine2, String>;

    /// Takes back a prepared frame that is no longer needed (the one before the current), so
    /// that its buffers can serve the next [`Self::prepare`]; the default drops it.
    fn recycle(&mut self, old: Self::Prepared) {
        drop(old);
    }
}

struct Previous<P> {
    prepared: P,
    size: (usize, usize),
    /// The warp estimated for this frame (downscaled pixels), `None` on a first frame or a failure.
    motion: Option<Affine2>,
}

/// An image-based camera motion compensator: the shared driver around the step `S`.
pub struct ImageCmc<S: AlignStep> {
    step: S,
    previous: Option<Previous<S::Prepared>>,
    failures: u64,
}

impl<S: AlignStep> ImageCmc<S> {
    /// A compensator for `cfg`; an invalid config is a [`Error::Config`] with the step's message.
    pub fn new(cfg: S::Config) -> Result<Self> {
        let step = S::new(cfg).map_err(|message| Error::Config {
            role: String::new(),
            kind: String::new(),
            source_name: String::new(),
            message,
        })?;
        Ok(ImageCmc {
            step,
            previous: None,
            failures: 0,
        })
    }

    /// The method's step.
    pub fn step(&self) -> &S {
        &self.step
    }

    /// The method's step, mutable.
    pub fn step_mut(&mut self) -> &mut S {
        &mut self.step
    }
}

impl<S: AlignStep> MotionCompensator for ImageCmc<S> {
    fn estimate(&mut self, input: &MotionInput<'_>) -> Result<Warp> {
        let ds = self.step.downscale();
        let gray = frame_gray(input, ds, S::NAME)?;
        let size = (gray.width, gray.height);
        let mask = self.step.mask_spec().map(|spec| {
            let dets = if spec.detections {
                input.detections
            } else {
                &[]
            };
            FeatureMask::for_frame(gray.width, gray.height, spec.border, dets, ds as f64)
        });
        let view = FrameView {
            detections: input.detections,
            downscale: ds,
            mask: mask.as_ref(),
        };
        let prepared = self.step.prepare(gray, &view);
        let previous = self.previous.take();
        let mut motion = None;
        let warp = match &previous {
            None => Warp::IDENTITY,
            Some(prev) if prev.size != size => {
                return Err(Error::frame(
                    input.frame.index,
                    format!(
                        "{}: frame size {size:?} differs from the previous {:?}",
                        S::NAME,
                        prev.size
                    ),
                ))
            }
            Some(prev) => {
                match self
                    .step
                    .align(&prev.prepared, &prepared, prev.motion.as_ref())
                {
                    Ok(w) => {
                        motion = Some(w);
                        Warp::Affine(rescale_warp(&w, ds as f64))
                    }
                    Err(why) => {
                        self.failures += 1;
                        tracing::warn!(
                            frame = input.frame.index,
                            "{}: {why}; using the identity",
                            S::NAME
                        );
                        Warp::IDENTITY
                    }
                }
            }
        };
        if let Some(old) = previous {
            self.step.recycle(old.prepared);
        }
        self.previous = Some(Previous {
            prepared,
            size,
            motion,
        });
        Ok(warp)
    }

    fn needs_color(&self) -> bool {
        true
    }

    fn failures(&self) -> u64 {
        self.failures
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use rotrack_core::{BBox, ColorImage, Frame};

    use super::*;

    /// A step that "aligns" by the difference of the frames' mean intensities (as an x shift) and
    /// fails when they are equal; it records what the driver gave it.
    struct MeanShift {
        downscale: usize,
        masked: Vec<usize>,
        lasts: Vec<Option<Affine2>>,
    }

    impl AlignStep for MeanShift {
        type Config = usize;
        type Prepared = f64;
        const NAME: &'static str = "motion test";

        fn new(downscale: usize) -> std::result::Result<Self, String> {
            if downscale == 0 {
                return Err("`downscale` must be at least 1".into());
            }
            Ok(MeanShift {
                downscale,
                masked: Vec::new(),
                lasts: Vec::new(),
            })
        }

        fn downscale(&self) -> usize {
            self.downscale
        }

        fn mask_spec(&self) -> Option<MaskSpec> {
            Some(MaskSpec {
                border: 0.0,
                detections: true,
            })
        }

        fn prepare(&mut self, gray: GrayImage, view: &FrameView<'_>) -> f64 {
            let masked = view
                .mask
                .map_or(0, |m| m.allowed.iter().filter(|a| !**a).count());
            self.masked.push(masked);
            gray.data.iter().map(|&v| v as f64).sum::<f64>() / gray.data.len() as f64
        }

        fn align(
            &mut self,
            prev: &f64,
            cur: &f64,
            last: Option<&Affine2>,
        ) -> std::result::Result<Affine2, String> {
            self.lasts.push(last.copied());
            if prev == cur {
                return Err("no change".into());
            }
            Ok(Affine2::translation(cur - prev, 0.0))
        }
    }

    fn frame(index: u32, width: u32, height: u32, value: u8) -> Frame {
        let data = vec![value; (width * height * 3) as usize];
        Frame {
            index,
            width,
            height,
            color: Some(Arc::new(ColorImage::new(width, height, data).unwrap())),
            ..Default::default()
        }
    }

    #[test]
    fn driver_rescales_counts_failures_and_keeps_the_previous_frame() {
        assert!(matches!(
            ImageCmc::<MeanShift>::new(0),
            Err(Error::Config { .. })
        ));
        let mut cmc = ImageCmc::<MeanShift>::new(2).unwrap();
        assert!(cmc.needs_color());
        let dets = [Detection::new(BBox::new(0.0, 0.0, 4.0, 4.0), 0.9)];
        let mut run = |f: &Frame| {
            cmc.estimate(&MotionInput {
                frame: f,
                detections: &dets,
            })
        };
        let no_colour = Frame {
            index: 5,
            ..Default::default()
        };
        assert!(run(&no_colour).is_err(), "no colour image");
        assert_eq!(run(&frame(1, 8, 8, 10)).unwrap(), Warp::IDENTITY);
        // Mean 10 -> 13 on the downscaled image: a shift of 3 there, 6 at full resolution (the
        // linear part is the identity, so `rescale_warp` only scales the translation).
        let Warp::Affine(w) = run(&frame(2, 8, 8, 13)).unwrap() else {
            panic!("an affine warp");
        };
        assert!((w.m[0][2] - 6.0).abs() < 1e-4 && w.m[1][2] == 0.0, "{w:?}");
        assert_eq!(run(&frame(3, 8, 8, 13)).unwrap(), Warp::IDENTITY);
        assert!(
            run(&frame(4, 6, 8, 13)).is_err(),
            "a size change is an error"
        );
        assert_eq!(cmc.failures(), 1);
        assert!(cmc.step_mut().lasts.len() == 2);
        let step = cmc.step();
        // The 4x4 full-resolution box masks 2x2 pixels of the 4x4 downscaled frame.
        assert_eq!(step.masked, vec![4, 4, 4, 4]);
        // The last warp passed on is the previous frame's own estimate, none after a failure.
        assert_eq!(step.lasts.len(), 2);
        assert!(step.lasts[0].is_none());
        assert!(step.lasts[1].is_some_and(|l| (l.m[0][2] - 3.0).abs() < 1e-4));
    }
}
