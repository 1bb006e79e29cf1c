//! Decoding and encoding 640x480 H.264 (OpenH264, one thread): a 30-frame clip of a textured
//! scene with a moving square, written by `Mp4Writer` and read back by `VideoFile` (demux,
//! decode, YUV to RGB).
//!
//! Run: `cargo bench -p rotrack-video --bench video`.

use std::path::PathBuf;
use std::sync::LazyLock;

use rotrack_core::ColorImage;
use rotrack_source::FrameSource;
use rotrack_video::{Mp4Writer, VideoFile};

const W: u32 = 640;
const H: u32 = 480;
const N: u32 = 30;

fn frame(k: u32) -> ColorImage {
    let mut data = Vec::with_capacity((W * H * 3) as usize);
    for y in 0..H {
        for x in 0..W {
            let inside = x >= 40 + 5 * k && x < 160 + 5 * k && (150..300).contains(&y);
            let px = if inside {
                [220, 50, 40]
            } else {
                [
                    (x * 255 / W) as u8,
                    (y * 255 / H) as u8,
                    if (x / 16 + y / 16) % 2 == 0 { 70 } else { 170 },
                ]
            };
            data.extend_from_slice(&px);
        }
    }
    ColorImage {
        width: W,
        height: H,
        data,
    }
}

static FRAMES: LazyLock<Vec<ColorImage>> = LazyLock::new(|| (0..N).map(frame).collect());

static CLIP: LazyLock<PathBuf> = LazyLock::new(|| {
    let dir = std::env::temp_dir().join(format!("rotrack-video-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("clip.mp4");
    let mut w = Mp4Writer::create(&path, W, H, 30.0).unwrap();
    for f in FRAMES.iter() {
        w.write(f).unwrap();
    }
    w.finish().unwrap();
    path
});

fn main() {
    let bytes = std::fs::metadata(&*CLIP).unwrap().len();
    eprintln!("clip: {N} frames {W}x{H}, {bytes} bytes");
    divan::main();
}

/// The whole clip decoded to RGB (divide by 30 for a frame).
#[divan::bench(sample_count = 10)]
fn decode_30_frames() -> u32 {
    let mut v = VideoFile::open(&CLIP).unwrap();
    let mut n = 0;
    while let Some(f) = v.next_frame(true) {
        divan::black_box(f.unwrap());
        n += 1;
    }
    n
}

/// The whole clip encoded from RGB (divide by 30 for a frame).
#[divan::bench(sample_count = 10)]
fn encode_30_frames() -> u64 {
    let path = CLIP.with_file_name("out.mp4");
    let mut w = Mp4Writer::create(&path, W, H, 30.0).unwrap();
    for f in FRAMES.iter() {
        w.write(f).unwrap();
    }
    w.finish().unwrap()
}
