//! Pictures of what a tracker did, for people choosing or debugging one.
//!
//! - [`annotate`]: one frame's tracks drawn over its colour image: boxes coloured by id, `id score`
//!   labels in a real font (DejaVu Sans Mono through `ab_glyph`), the tracking point marked by its
//!   source (centre, kept offset, new mask, held, ...), mask outlines where segmentation ran, a
//!   trajectory tail and the camera-frame XYZ.
//! - [`draw`]: a whole run over its sequence: PNG frames (drawn in parallel) and an animated GIF
//!   ([`anim`]); what `rotrack draw` and `rotrack demo` write.
//! - [`foxglove`]: a run as an MCAP file of JSON-encoded Foxglove messages (images, 2D annotations,
//!   3D scene entities, transform, per-frame warp); what `rotrack run --viz` writes.
//!
//! Drawing primitives ([`canvas`]) and the glyph cache ([`font`]) are public for other pictures.

pub mod anim;
pub mod annotate;
pub mod canvas;
pub mod draw;
pub mod font;
pub mod foxglove;

pub use anim::GifWriter;
pub use annotate::{id_color, scenes, FrameScene, Painter, Style};
pub use draw::{
    draw_sequence, draw_sequence_with_progress, read_run, DrawOptions, DrawSummary, PngFrames,
};
pub use foxglove::{write_run, FoxgloveWriter, VizCounts};
