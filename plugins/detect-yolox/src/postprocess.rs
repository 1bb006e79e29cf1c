//! Decoding of YOLOX's raw grid output and class-wise non-maximum suppression.
//!
//! The network predicts, for each cell of the stride-8, -16 and -32 grids (row-major, finest grid
//! first), `[dx, dy, log w, log h, objectness, class scores...]`; objectness and class scores are
//! already sigmoid-ed. A cell `(gx, gy)` of stride `s` decodes to the centre `((dx + gx) s, (dy + gy) s)`
//! and size `(exp(log w) s, exp(log h) s)` in letterboxed pixels; the score of class `c` is
//! `objectness * class[c]`.

use rotrack_core::{BBox, Detection};

/// The strides of the three YOLOX heads.
pub const STRIDES: [usize; 3] = [8, 16, 32];

/// Grid cell `(gx, gy, stride)` of every output row.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    cells: Vec<(f32, f32, f32)>,
}

impl Grid {
    /// The cells for a network input of `width x height` (both multiples of 32).
    pub fn new(width: usize, height: usize) -> Self {
        let mut cells = Vec::new();
        for s in STRIDES {
            for gy in 0..height / s {
                for gx in 0..width / s {
                    cells.push((gx as f32, gy as f32, s as f32));
                }
            }
        }
        Grid { cells }
    }

    /// Number of rows the network outputs.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether the grid is empty (an input smaller than 32 pixels).
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}

/// Score and NMS settings of [`decode`].
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeOptions {
    /// Keep detections whose score (objectness times class score) is above this.
    pub score_thresh: f32,
    /// Suppress a box whose IoU with a higher-scored box of the same class is above this.
    pub nms_thresh: f32,
    /// Which class ids to report (`allowed[c]`); its length is the number of classes.
    pub allowed: Vec<bool>,
}

/// Decodes `output` (`grid.len()` rows of `5 + allowed.len()` values), divides boxes by the letterbox
/// scale `ratio`, applies class-wise NMS and returns detections sorted by descending score.
pub fn decode(output: &[f32], grid: &Grid, ratio: f64, opts: &DecodeOptions) -> Vec<Detection> {
    let classes = opts.allowed.len();
    let row_len = 5 + classes;
    // Candidates per class: (score, box in letterbox pixels).
    let mut per_class: Vec<Vec<(f32, [f32; 4])>> = vec![Vec::new(); classes];
    for (row, &(gx, gy, s)) in output.chunks_exact(row_len).zip(&grid.cells) {
        let objectness = row[4];
        // Class scores are at most 1, so a low objectness rules the whole row out.
        if objectness <= opts.score_thresh {
            continue;
        }
        let mut bbox = None;
        for (c, &p) in row[5..].iter().enumerate() {
            let score = objectness * p;
            if score > opts.score_thresh && opts.allowed[c] {
                let b = *bbox.get_or_insert_with(|| {
                    let (cx, cy) = ((row[0] + gx) * s, (row[1] + gy) * s);
                    let (w, h) = (row[2].exp() * s, row[3].exp() * s);
                    [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0]
                });
                per_class[c].push((score, b));
            }
        }
    }
    let mut out = Vec::new();
    for (c, mut candidates) in per_class.into_iter().enumerate() {
        candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (score, b) in nms(&candidates, opts.nms_thresh) {
            let r = ratio as f32;
            let bbox = BBox::new(
                (b[0] / r) as f64,
                (b[1] / r) as f64,
                (b[2] / r) as f64,
                (b[3] / r) as f64,
            );
            out.push(Detection {
                bbox,
                score: score as f64,
                class_id: c as u32,
            });
        }
    }
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    out
}

/// Greedy NMS over candidates sorted by descending score.
fn nms(sorted: &[(f32, [f32; 4])], thresh: f32) -> Vec<(f32, [f32; 4])> {
    let mut kept: Vec<(f32, [f32; 4])> = Vec::new();
    for cand in sorted {
        if kept.iter().all(|k| iou(&k.1, &cand.1) <= thresh) {
            kept.push(*cand);
        }
    }
    kept
}

/// IoU of two `[x1, y1, x2, y2]` boxes (continuous areas).
fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An output of zeros except the given rows.
    fn output(
        grid: &Grid,
        classes: usize,
        rows: &[(usize, [f32; 4], f32, usize, f32)],
    ) -> Vec<f32> {
        let mut out = vec![0.0; grid.len() * (5 + classes)];
        for &(i, b, obj, c, p) in rows {
            let r = &mut out[i * (5 + classes)..(i + 1) * (5 + classes)];
            r[..4].copy_from_slice(&b);
            r[4] = obj;
            r[5 + c] = p;
        }
        out
    }

    fn opts(classes: usize) -> DecodeOptions {
        DecodeOptions {
            score_thresh: 0.1,
            nms_thresh: 0.45,
            allowed: vec![true; classes],
        }
    }

    #[test]
    fn grid_has_the_yolox_nano_row_count() {
        assert_eq!(Grid::new(416, 416).len(), 3549);
        assert_eq!(Grid::new(640, 480).len(), 80 * 60 + 40 * 30 + 20 * 15);
    }

    #[test]
    fn decodes_cell_offsets_strides_and_ratio() {
        let grid = Grid::new(64, 64); // 8x8 + 4x4 + 2x2 rows
                                      // Row 9 is stride 8, gx = 1, gy = 1; row 64 + 5 is stride 16, gx = 1, gy = 1.
        let out = output(
            &grid,
            2,
            &[
                (9, [0.5, 0.5, 0.0, 0.0], 0.9, 1, 0.5),
                (69, [0.0, 0.0, 1.0f32.ln(), 2.0f32.ln()], 0.8, 0, 1.0),
            ],
        );
        let dets = decode(&out, &grid, 0.5, &opts(2));
        assert_eq!(dets.len(), 2);
        // Highest score first: row 69 (0.8), centre (16, 16), size 16 x 32, divided by 0.5.
        let d = &dets[0];
        assert_eq!(d.class_id, 0);
        assert!((d.score - 0.8).abs() < 1e-6);
        let b = d.bbox;
        assert!(
            (b.x1 - 16.0).abs() < 1e-4
                && (b.y1 - 0.0).abs() < 1e-4
                && (b.x2 - 48.0).abs() < 1e-4
                && (b.y2 - 64.0).abs() < 1e-4,
            "{b:?}"
        );
        // Row 9: centre (12, 12), size 8 x 8 -> [8, 8, 16, 16] / 0.5; score 0.45.
        let b = dets[1].bbox;
        assert_eq!(dets[1].class_id, 1);
        assert!((dets[1].score - 0.45).abs() < 1e-6);
        assert!(
            (b.x1 - 16.0).abs() < 1e-4 && (b.x2 - 32.0).abs() < 1e-4,
            "{b:?}"
        );
    }

    #[test]
    fn nms_is_per_class_and_filters_classes_and_scores() {
        let grid = Grid::new(64, 64);
        let same = [0.0, 0.0, 1.0f32.ln(), 1.0f32.ln()];
        let mut out = output(
            &grid,
            3,
            &[
                (9, [0.0, 0.0, 2.0f32.ln(), 2.0f32.ln()], 0.9, 0, 1.0),
                (64, same, 0.8, 0, 1.0),
            ],
        );
        // Row 64 is stride 16 at (0,0): centre (0,0) size 16 -> [-8,-8,8,8]; row 9 is centre (8,8)
        // size 16 -> [0,0,16,16]: IoU 64 / 448 < 0.45, both kept.
        assert_eq!(decode(&out, &grid, 1.0, &opts(3)).len(), 2);
        // The same box twice in one class: one suppressed; in two classes: both kept.
        out = output(
            &grid,
            3,
            &[
                (9, same, 0.9, 0, 1.0),
                (10, [-1.0, 0.0, 1.0f32.ln(), 1.0f32.ln()], 0.8, 0, 1.0),
            ],
        );
        assert_eq!(decode(&out, &grid, 1.0, &opts(3)).len(), 1);
        out = output(
            &grid,
            3,
            &[
                (9, same, 0.9, 0, 1.0),
                (10, [-1.0, 0.0, 1.0f32.ln(), 1.0f32.ln()], 0.8, 2, 1.0),
            ],
        );
        assert_eq!(decode(&out, &grid, 1.0, &opts(3)).len(), 2);
        // Class filter and score threshold.
        let mut o = opts(3);
        o.allowed = vec![true, false, false];
        assert_eq!(decode(&out, &grid, 1.0, &o).len(), 1);
        o.score_thresh = 0.95;
        assert!(decode(&out, &grid, 1.0, &o).is_empty());
    }

    #[test]
    fn iou_of_known_boxes() {
        assert!((iou(&[0.0, 0.0, 10.0, 10.0], &[5.0, 0.0, 15.0, 10.0]) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(iou(&[0.0, 0.0, 1.0, 1.0], &[2.0, 2.0, 3.0, 3.0]), 0.0);
        assert_eq!(iou(&[0.0, 0.0, 0.0, 0.0], &[0.0, 0.0, 0.0, 0.0]), 0.0);
    }
}
