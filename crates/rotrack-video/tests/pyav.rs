//! Against an independent codec: a video that FFmpeg's libx264 encoded into MP4 and into
//! Matroska (through PyAV; High profile with B-frames, so reordered frames and composition
//! offsets) decodes here to the frames
//! FFmpeg's own decoder gives, within the colour conversion's rounding, and to the source frames
//! within the codec's loss. Needs `ROTRACK_PYAV_PYTHON` (scripts/video-venv.sh; scripts/test.sh
//! sets it): without it the test prints `SKIP`, and fails under `ROTRACK_REQUIRE_PYTHON=1` (CI).

use std::path::{Path, PathBuf};
use std::process::Command;

use rotrack_source::FrameSource;
use rotrack_testkit::unique_scratch;
use rotrack_video::VideoFile;

fn codec(py: &Path, args: &[&str]) -> String {
    let out = Command::new(py)
        .arg(rotrack_testkit::pyav_codec_script())
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pyav_codec.py {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Frames with texture, gradients and a square moving 4 pixels a frame (motion for B-frames).
fn source_frame(w: u32, h: u32, k: u32) -> image::RgbImage {
    image::RgbImage::from_fn(w, h, |x, y| {
        let inside = x >= 20 + 4 * k && x < 80 + 4 * k && y >= h / 3 && y < h / 3 + 50;
        if inside {
            image::Rgb([220, 50, 40])
        } else {
            image::Rgb([
                (x * 255 / w) as u8,
                (y * 255 / h) as u8,
                if (x / 16 + y / 16) % 2 == 0 { 70 } else { 170 },
            ])
        }
    })
}

fn psnr(a: &[u8], b: &[u8]) -> f64 {
    let mse = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    10.0 * (255.0f64.powi(2) / mse.max(1e-12)).log10()
}

#[test]
fn a_libx264_mp4_decodes_to_ffmpegs_frames() {
    let Some(py) = rotrack_testkit::pyav_python() else {
        return;
    };
    check_container(&py, "mp4");
}

#[test]
fn a_libx264_mkv_decodes_to_ffmpegs_frames() {
    let Some(py) = rotrack_testkit::pyav_python() else {
        return;
    };
    let mkv = check_container(&py, "mkv");
    // Thousands of mutated Matroska files: frames or errors naming the file, never a panic.
    let base = std::fs::read(&mkv).unwrap();
    let path = mkv.with_file_name("m.mkv");
    let mut rng = rotrack_testkit::Lcg(0x6d6b_7601);
    let (mut opened, mut errors) = (0, 0);
    for _ in 0..1500 {
        let mut bytes = base.clone();
        // Most of the file is frame data: mutate the first 2 KB (headers, track, first
        // cluster) as often as the rest.
        if rng.below(2) == 0 {
            let mut head = bytes[..2048].to_vec();
            rotrack_testkit::mutate_bytes(&mut head, &base[..2048], &mut rng);
            bytes.splice(..2048, head);
        } else {
            rotrack_testkit::mutate_bytes(&mut bytes, &base, &mut rng);
        }
        std::fs::write(&path, &bytes).unwrap();
        match VideoFile::open(&path) {
            Ok(mut v) => {
                opened += 1;
                for _ in 0..3 {
                    match v.next_frame(true) {
                        Some(Ok(_)) => {}
                        Some(Err(_)) => errors += 1,
                        None => break,
                    }
                }
            }
            Err(e) => {
                assert!(e.to_string().contains("m.mkv"), "{e}");
                errors += 1;
            }
        }
    }
    eprintln!("1500 mutated Matroska files: {opened} opened, {errors} errors");
    assert!(errors > 100);
}

/// Encodes the test frames into `clip.<ext>` with libx264 and checks the decode; returns the file.
fn check_container(py: &Path, ext: &str) -> PathBuf {
    let dir = unique_scratch(&format!("video-pyav-{ext}"));
    let (w, h, n) = (320u32, 240u32, 40u32);
    let src = dir.join("src");
    std::fs::create_dir_all(&src).unwrap();
    let sources: Vec<Vec<u8>> = (0..n)
        .map(|k| {
            let img = source_frame(w, h, k);
            img.save(src.join(format!("{:06}.png", k + 1))).unwrap();
            img.into_raw()
        })
        .collect();
    let mp4 = dir.join(format!("clip.{ext}"));
    codec(
        py,
        &[
            "encode",
            src.to_str().unwrap(),
            mp4.to_str().unwrap(),
            "25",
            "18",
        ],
    );
    let raw = dir.join("ffmpeg.rgb");
    let said = codec(
        py,
        &["decode", mp4.to_str().unwrap(), raw.to_str().unwrap()],
    );
    assert_eq!(said.trim(), format!("{n} {w} {h}"));
    let ffmpeg = std::fs::read(&raw).unwrap();
    let frame_len = (w * h * 3) as usize;

    let mut v = VideoFile::open(&mp4).unwrap();
    assert_eq!(v.info().seq_length, n);
    assert_eq!((v.info().im_width, v.info().im_height), (w, h));
    assert!(
        (v.info().frame_rate - 25.0).abs() < 1e-6,
        "{}",
        v.info().frame_rate
    );
    let (mut worst_src, mut worst_ff, mut max_mean_diff) = (f64::INFINITY, f64::INFINITY, 0.0f64);
    let mut worst_ff_src = f64::INFINITY;
    let mut k = 0usize;
    while let Some(f) = v.next_frame(true) {
        let f = f.unwrap();
        assert_eq!(f.index as usize, k + 1);
        assert!(
            (f.timestamp - k as f64 / 25.0).abs() < 1e-6,
            "frame {}: {}",
            k + 1,
            f.timestamp
        );
        let ours = &f.color.unwrap().data;
        let theirs = &ffmpeg[k * frame_len..(k + 1) * frame_len];
        let mean_diff = ours
            .iter()
            .zip(theirs)
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).abs())
            .sum::<f64>()
            / frame_len as f64;
        max_mean_diff = max_mean_diff.max(mean_diff);
        worst_ff = worst_ff.min(psnr(ours, theirs));
        worst_src = worst_src.min(psnr(ours, &sources[k]));
        worst_ff_src = worst_ff_src.min(psnr(theirs, &sources[k]));
        k += 1;
    }
    assert_eq!(k, n as usize);
    eprintln!(
        "{ext}: libx264 crf 18, High with B-frames, {n} frames {w}x{h}: against FFmpeg's decode worst PSNR \
         {worst_ff:.1} dB (mean |difference| at most {max_mean_diff:.2} levels); against the \
         source worst PSNR {worst_src:.1} dB (FFmpeg's decode: {worst_ff_src:.1} dB)"
    );
    // The same bitstream decoded by two decoders: the pictures are bit-exact (H.264 decoding is
    // exactly specified), and both sides convert to RGB with the same BT.601 limited-range
    // formula and repeated chroma, so only rounding (the crate's SIMD path works in fixed point)
    // separates them.
    assert!(max_mean_diff < 1.0, "{max_mean_diff}");
    assert!(worst_ff > 40.0, "{worst_ff}");
    // Against the source, the codec's loss: what FFmpeg's own decode keeps, to 0.1 dB (at crf 18
    // on this texture about 29 dB; 4:2:0 chroma on the red square's sharp edges dominates).
    assert!(
        worst_src > worst_ff_src - 0.1,
        "{worst_src} against {worst_ff_src}"
    );
    assert!(worst_src > 25.0, "{worst_src}");
    mp4
}
