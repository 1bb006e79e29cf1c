//! The simulated person detector that writes `det/det.txt`.
//!
//! Recall falls with visibility (a smooth step from `min_visibility` to `full_visibility`); the
//! box of an occluded person moves from the full box toward its visible part (real detectors box
//! what they see); edges jitter with the box size; the score drops with occlusion; false positives
//! are person-shaped boxes at random places with low scores.

use rotrack_core::{BBox, Detection};

use crate::rng::Rng;
use crate::scenario::DetectorConfig;

/// What the detector knows about one person on one frame.
#[derive(Debug, Clone, Copy)]
pub struct Target {
    /// The full (unclipped) ground-truth box.
    pub full: BBox,
    /// The bounds of its visible pixels, when any.
    pub visible: Option<BBox>,
    /// Visible fraction 0..1.
    pub visibility: f64,
}

fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Detections of one frame (`rng` is the frame's own stream; image size for clipping).
pub fn detect(
    cfg: &DetectorConfig,
    targets: &[Target],
    width: f64,
    height: f64,
    rng: &mut Rng,
) -> Vec<Detection> {
    let mut out = Vec::new();
    for t in targets {
        // Draw every random number even for missed targets, so one target's fate does not shift
        // the others' noise.
        let hit = rng.unit();
        let jit: [f64; 4] = [rng.normal(), rng.normal(), rng.normal(), rng.normal()];
        let score_noise = rng.normal();
        let p = cfg.recall * smoothstep(cfg.min_visibility, cfg.full_visibility, t.visibility);
        if hit >= p {
            continue;
        }
        let clip = |b: BBox| {
            BBox::new(
                b.x1.max(0.0),
                b.y1.max(0.0),
                b.x2.min(width),
                b.y2.min(height),
            )
        };
        let full = clip(t.full);
        let b = match t.visible {
            Some(v) if t.visibility < 0.95 => {
                let k = cfg.visible_pull;
                BBox::new(
                    full.x1 + k * (v.x1 - full.x1),
                    full.y1 + k * (v.y1 - full.y1),
                    full.x2 + k * (v.x2 - full.x2),
                    full.y2 + k * (v.y2 - full.y2),
                )
            }
            _ => full,
        };
        let (w, h) = (b.width(), b.height());
        let b = BBox::new(
            b.x1 + cfg.jitter * w * jit[0],
            b.y1 + cfg.jitter * h * jit[1],
            b.x2 + cfg.jitter * w * jit[2],
            b.y2 + cfg.jitter * h * jit[3],
        );
        let b = clip(b);
        if b.width() < 4.0 || b.height() < 8.0 {
            continue;
        }
        let score = (0.5 + 0.45 * t.visibility + cfg.score_noise * score_noise).clamp(0.05, 0.99);
        out.push(Detection::new(round_box(b), (score * 1e4).round() / 1e4));
    }
    for _ in 0..rng.poisson(cfg.false_positives) {
        let h = rng.range(50.0, 0.6 * height);
        let w = h * rng.range(0.3, 0.5);
        let x = rng.range(0.0, (width - w).max(1.0));
        let y = rng.range(0.0, (height - h).max(1.0));
        let score = rng.range(0.1, 0.6);
        out.push(Detection::new(
            round_box(BBox::new(x, y, x + w, y + h)),
            (score * 1e4).round() / 1e4,
        ));
    }
    out
}

/// Rounds to 0.01 px so the text file holds exactly what the tests and trackers see.
pub fn round_box(b: BBox) -> BBox {
    let r = |v: f64| (v * 100.0).round() / 100.0;
    let (l, t) = (r(b.x1), r(b.y1));
    BBox::from_tlwh(l, t, r(b.x2 - l), r(b.y2 - t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recall_falls_with_visibility() {
        let cfg = DetectorConfig {
            false_positives: 0.0,
            ..Default::default()
        };
        let full = BBox::new(100.0, 100.0, 160.0, 260.0);
        let count = |vis: f64| {
            let mut rng = Rng::new(5, "det-test");
            let t = [Target {
                full,
                visible: Some(full),
                visibility: vis,
            }];
            (0..2000)
                .filter(|_| !detect(&cfg, &t, 640.0, 480.0, &mut rng).is_empty())
                .count()
        };
        let (hi, mid, lo) = (count(1.0), count(0.35), count(0.1));
        assert!(hi > 1850, "{hi}");
        assert!(mid > 300 && mid < 1500, "{mid}");
        assert_eq!(lo, 0);
    }
}
