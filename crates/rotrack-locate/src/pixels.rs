//! Pixel geometry of the tracking point: the box anchor, kept offsets, clipping to the image, and
//! the reported [`TargetPoint`].

use rotrack_core::{BBox, DepthImage, Intrinsics, LocateStats, PointSource, TargetPoint};

use crate::config::LocateConfig;

/// The held point of a hidden target: its depth `z_m` along the anchor's ray.
pub(crate) fn held_point(
    anchor: (f64, f64),
    z_m: f64,
    k: &Intrinsics,
    stats: &mut LocateStats,
) -> TargetPoint {
    stats.held += 1;
    TargetPoint {
        pixel: anchor,
        depth_m: z_m,
        xyz: k.deproject(anchor.0, anchor.1, z_m),
        source: PointSource::Held,
        sigma_m: 0.0,
    }
}

/// The point of a track: read at `pixel`, deprojected there or along the anchor's ray.
pub(crate) fn make_point(
    pixel: (f64, f64),
    anchor: (f64, f64),
    depth_m: Option<f64>,
    source: PointSource,
    cfg: &LocateConfig,
    k: &Intrinsics,
    stats: &mut LocateStats,
) -> TargetPoint {
    let (u, v) = if cfg.deproject_at_anchor {
        anchor
    } else {
        pixel
    };
    match depth_m {
        Some(z) => TargetPoint {
            pixel,
            depth_m: z,
            xyz: k.deproject(u, v, z),
            source,
            sigma_m: 0.0,
        },
        None => {
            stats.no_depth += 1;
            TargetPoint {
                pixel,
                depth_m: 0.0,
                xyz: [0.0; 3],
                source: PointSource::NoDepth,
                sigma_m: 0.0,
            }
        }
    }
}

/// The pixel nearest to `p` inside the image.
pub(crate) fn clamp_pixel((u, v): (f64, f64), depth: &DepthImage) -> (f64, f64) {
    (
        u.clamp(0.0, (depth.width - 1) as f64),
        v.clamp(0.0, (depth.height - 1) as f64),
    )
}

/// The box clipped to the image.
pub(crate) fn clip_box(b: &BBox, depth: &DepthImage) -> BBox {
    let (w, h) = ((depth.width - 1) as f64, (depth.height - 1) as f64);
    BBox::new(
        b.x1.clamp(0.0, w),
        b.y1.clamp(0.0, h),
        b.x2.clamp(0.0, w),
        b.y2.clamp(0.0, h),
    )
}

/// The default tracking point of a box: `anchor` fractions of its size from its top-left corner.
pub(crate) fn anchor_of(b: &BBox, cfg: &LocateConfig) -> (f64, f64) {
    (
        b.x1 + cfg.anchor[0] * b.width(),
        b.y1 + cfg.anchor[1] * b.height(),
    )
}

/// The kept-offset pixel for a box, kept inside the box and the image.
pub(crate) fn offset_pixel(
    b: &BBox,
    dx: f64,
    dy: f64,
    cfg: &LocateConfig,
    depth: &DepthImage,
) -> (f64, f64) {
    let (cx, cy) = anchor_of(b, cfg);
    let (ox, oy) = if cfg.scale_offset {
        (dx * b.width(), dy * b.height())
    } else {
        (dx, dy)
    };
    let u = (cx + ox).clamp(b.x1, b.x2.max(b.x1));
    let v = (cy + oy).clamp(b.y1, b.y2.max(b.y1));
    clamp_pixel((u, v), depth)
}
