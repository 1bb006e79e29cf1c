//! Test doubles of the segmenter role: the box as the mask, an empty mask, a panic.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use rotrack_core::{Frame, Mask, Prompt, Result, Segmenter};

/// A segmenter that returns the box as the mask, counting calls and prompts.
pub struct BoxSegmenter {
    /// Calls of `segment`.
    pub calls: Arc<AtomicUsize>,
    /// Prompts received, over all calls.
    pub prompts: Arc<AtomicUsize>,
}

impl Segmenter for BoxSegmenter {
    fn segment(&mut self, frame: &Frame, prompts: &[Prompt]) -> Result<Vec<Mask>> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        self.prompts.fetch_add(prompts.len(), Ordering::SeqCst);
        Ok(prompts
            .iter()
            .map(|p| {
                let b = p.bbox.unwrap_or_default();
                let mut data = vec![0u8; (frame.width * frame.height) as usize];
                for y in b.y1 as u32..=b.y2 as u32 {
                    for x in b.x1 as u32..=b.x2 as u32 {
                        data[(y * frame.width + x) as usize] = 1;
                    }
                }
                Mask {
                    width: frame.width,
                    height: frame.height,
                    data,
                    score: 1.0,
                }
            })
            .collect())
    }
    fn needs_color(&self) -> bool {
        false
    }
}

/// A segmenter whose masks are always empty (the target is never found).
pub struct EmptySegmenter(pub Arc<AtomicUsize>);

impl Segmenter for EmptySegmenter {
    fn segment(&mut self, frame: &Frame, prompts: &[Prompt]) -> Result<Vec<Mask>> {
        self.0.fetch_add(1, Ordering::SeqCst);
        Ok(prompts
            .iter()
            .map(|_| Mask {
                width: frame.width,
                height: frame.height,
                data: vec![0; (frame.width * frame.height) as usize],
                score: 0.0,
            })
            .collect())
    }
    fn needs_color(&self) -> bool {
        false
    }
}

/// A segmenter that always panics (for the worker's panic isolation).
pub struct PanicSegmenter;

impl Segmenter for PanicSegmenter {
    fn segment(&mut self, _: &Frame, _: &[Prompt]) -> Result<Vec<Mask>> {
        panic!("this segmenter always panics");
    }
    fn needs_color(&self) -> bool {
        false
    }
}
