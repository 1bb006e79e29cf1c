//! IoU cost matrices.

use rotrack_core::{BBox, Detection, IouConvention};

/// Fills `out` (row-major `a.len() x b.len()`) with `1 - IoU(a_i, b_j)`.
pub fn iou_cost_into(a: &[BBox], b: &[BBox], conv: IouConvention, out: &mut Vec<f64>) {
    out.clear();
    out.reserve(a.len() * b.len());
    for x in a {
        for y in b {
            out.push(1.0 - x.iou(y, conv));
        }
    }
}

/// ByteTrack's `fuse_score`: turns an IoU cost into `1 - IoU * score` of the detection in each column.
pub fn fuse_score(cost: &mut [f64], cols: usize, dets: &[&Detection]) {
    debug_assert_eq!(dets.len(), cols);
    if cols == 0 {
        return;
    }
    for row in cost.chunks_exact_mut(cols) {
        for (c, d) in row.iter_mut().zip(dets) {
            *c = 1.0 - (1.0 - *c) * d.score;
        }
    }
}
