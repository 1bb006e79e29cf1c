//! Reading speed of recordings against the folder reader: 30 frames of the simulator's `walk`
//! scenario (640x480 colour + aligned 16-bit depth + 200 Hz IMU), read whole (colour and depth of
//! every frame) from the RGB-D + IMU folder (PNG files), ROS 2 MCAPs with raw `rgb8` colour in
//! uncompressed, LZ4 and zstd chunks, a ROS 2 MCAP with JPEG colour (quality 90, LZ4 chunks), and
//! a ROS 1 bag with raw colour (uncompressed).
//!
//! `cargo bench -p rotrack-tests --bench bench_recording`; frames/s = 30 / the time.
//! The open (index pass) is part of each iteration.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use rotrack::io::recording::{
    write_recording, ChunkCompression, RecordingFormat, SourceOptions, WriteOptions,
};
use rotrack::io::{open_sequence, open_sequence_with, FrameSource};

const FRAMES: u32 = 30;

fn main() {
    divan::main();
    if let Some(f) = FILES.get() {
        if let Some(dir) = f.folder.parent() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

static FILES: OnceLock<Files> = OnceLock::new();

struct Files {
    folder: PathBuf,
    mcap_raw: PathBuf,
    mcap_lz4: PathBuf,
    mcap_zstd: PathBuf,
    mcap_jpeg: PathBuf,
    bag_raw: PathBuf,
}

fn files() -> &'static Files {
    FILES.get_or_init(|| {
        let dir =
            std::env::temp_dir().join(format!("rotrack-bench-recording-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch folder");
        let folder =
            rotrack_tests::sim_sequence(&dir, rotrack_sim::embedded::WALK, "WALK", 1, FRAMES)
                .expect("simulated sequence");
        let write = |name: &str, format, jpeg_quality, compression| {
            let out = dir.join(name);
            let mut src = open_sequence(&folder).expect("folder");
            write_recording(
                src.as_mut(),
                &out,
                &WriteOptions {
                    format,
                    jpeg_quality,
                    compression,
                },
                &mut |_| {},
            )
            .expect("recording");
            out
        };
        Files {
            mcap_raw: write(
                "raw.mcap",
                RecordingFormat::Mcap,
                None,
                ChunkCompression::None,
            ),
            mcap_lz4: write(
                "lz4.mcap",
                RecordingFormat::Mcap,
                None,
                ChunkCompression::Lz4,
            ),
            mcap_zstd: write(
                "zstd.mcap",
                RecordingFormat::Mcap,
                None,
                ChunkCompression::Zstd,
            ),
            mcap_jpeg: write(
                "jpeg.mcap",
                RecordingFormat::Mcap,
                Some(90),
                ChunkCompression::Lz4,
            ),
            bag_raw: write(
                "raw.bag",
                RecordingFormat::Bag,
                None,
                ChunkCompression::None,
            ),
            folder,
        }
    })
}

fn read_all(path: &Path) -> usize {
    let mut src: Box<dyn FrameSource> =
        open_sequence_with(path, &SourceOptions::default()).expect("opens");
    let mut bytes = 0;
    while let Some(f) = src.next_frame(true) {
        let f = f.expect("frame");
        bytes += f.color.map_or(0, |c| c.data.len()) + f.depth.map_or(0, |d| d.data.len());
    }
    bytes
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn folder_png() -> usize {
    read_all(&files().folder)
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn mcap_raw() -> usize {
    read_all(&files().mcap_raw)
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn mcap_lz4() -> usize {
    read_all(&files().mcap_lz4)
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn mcap_zstd() -> usize {
    read_all(&files().mcap_zstd)
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn mcap_jpeg() -> usize {
    read_all(&files().mcap_jpeg)
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn bag_raw() -> usize {
    read_all(&files().bag_raw)
}
