//! Video files and image folders: a written MP4 reads back frame by frame within the codec's loss,
//! with its times; image folders in natural order; bad files are errors naming them; mutated MP4
//! files never panic.

use std::path::Path;

use rotrack_core::ColorImage;
use rotrack_source::FrameSource;
use rotrack_testkit::{mutate_bytes, unique_scratch, Lcg};
use rotrack_video::{ImageFolder, Mp4Writer, VideoFile};

/// A textured frame with a square moving right by 3 pixels a frame.
fn frame(w: u32, h: u32, k: u32) -> ColorImage {
    let mut data = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let inside = x >= 10 + 3 * k && x < 40 + 3 * k && y >= h / 4 && y < h / 4 + 30;
            let (r, g, b) = if inside {
                (230, 40, 40)
            } else {
                (
                    (x * 255 / w) as u8,
                    (y * 255 / h) as u8,
                    (((x / 8 + y / 8) % 2) * 60 + 80) as u8,
                )
            };
            data.extend_from_slice(&[r, g, b]);
        }
    }
    ColorImage {
        width: w,
        height: h,
        data,
    }
}

/// Peak signal-to-noise ratio of `b` against `a`, dB.
fn psnr(a: &ColorImage, b: &ColorImage) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let mse = a
        .data
        .iter()
        .zip(&b.data)
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum::<f64>()
        / a.data.len() as f64;
    10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10()
}

fn write_video(path: &Path, w: u32, h: u32, n: u32, fps: f64) -> Vec<ColorImage> {
    let frames: Vec<ColorImage> = (0..n).map(|k| frame(w, h, k)).collect();
    let mut out = Mp4Writer::create(path, w, h, fps).unwrap();
    for f in &frames {
        out.write(f).unwrap();
    }
    assert_eq!(out.finish().unwrap(), u64::from(n));
    frames
}

#[test]
fn a_written_video_reads_back_frame_by_frame() {
    let dir = unique_scratch("video-roundtrip");
    let path = dir.join("clip.mp4");
    let frames = write_video(&path, 320, 240, 30, 30.0);
    let mut v = VideoFile::open(&path).unwrap();
    let info = v.info().clone();
    assert_eq!(
        (info.seq_length, info.im_width, info.im_height),
        (30, 320, 240)
    );
    assert!((info.frame_rate - 30.0).abs() < 1e-6, "{}", info.frame_rate);
    assert_eq!(info.name, "clip");
    assert_eq!(v.dir(), dir.join("clip"));
    let mut worst = f64::INFINITY;
    let mut n = 0;
    while let Some(f) = v.next_frame(true) {
        let f = f.unwrap();
        let k = f.index as usize - 1;
        assert!(
            (f.timestamp - k as f64 / 30.0).abs() < 1e-4,
            "{}",
            f.timestamp
        );
        let img = f.color.unwrap();
        let p = psnr(&frames[k], &img);
        // Each frame must be closer to its own source than to its neighbours' (the order holds).
        if k + 1 < frames.len() {
            assert!(p > psnr(&frames[k + 1], &img), "frame {}", k + 1);
        }
        worst = worst.min(p);
        n += 1;
    }
    assert_eq!(n, 30);
    // OpenH264 at 0.2 bits per pixel on this texture: about 36-40 dB; 30 dB is the bound.
    assert!(worst > 30.0, "worst PSNR {worst:.1} dB");
    eprintln!("round trip: worst PSNR {worst:.1} dB over 30 frames");
}

#[test]
fn frames_without_colour_carry_the_times_and_a_late_colour_request_is_an_error() {
    let dir = unique_scratch("video-nocolor");
    let path = dir.join("c.mp4");
    write_video(&path, 64, 48, 5, 25.0);
    let mut v = VideoFile::open(&path).unwrap();
    let f = v.next_frame(false).unwrap().unwrap();
    assert!(f.color.is_none());
    let f = v.next_frame(false).unwrap().unwrap();
    assert!((f.timestamp - 0.04).abs() < 1e-4);
    let e = v.next_frame(true).unwrap().unwrap_err().to_string();
    assert!(e.contains("open the video again"), "{e}");
}

#[test]
fn odd_sizes_lose_the_last_column_and_row() {
    let dir = unique_scratch("video-odd");
    let path = dir.join("odd.mp4");
    let mut out = Mp4Writer::create(&path, 65, 49, 10.0).unwrap();
    assert_eq!(out.size(), (64, 48));
    out.write(&frame(65, 49, 0)).unwrap();
    let e = out.write(&frame(70, 49, 0)).unwrap_err().to_string();
    assert!(e.contains("70x49"), "{e}");
    out.finish().unwrap();
    let v = VideoFile::open(&path).unwrap();
    assert_eq!((v.info().im_width, v.info().im_height), (64, 48));
}

#[test]
fn bad_files_are_errors_naming_them() {
    let dir = unique_scratch("video-bad");
    let text = dir.join("notes.mp4");
    std::fs::write(&text, "not a video at all, just some text").unwrap();
    let e = VideoFile::open(&text).unwrap_err().to_string();
    assert!(
        e.contains("notes.mp4") && e.contains("not an MP4 file"),
        "{e}"
    );
    let path = dir.join("ok.mp4");
    write_video(&path, 64, 48, 3, 30.0);
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() - 40]).unwrap();
    let e = VideoFile::open(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.mp4") && e.contains("runs past"), "{e}");
    let e = Mp4Writer::create(&dir.join("x.mp4"), 8, 8, 30.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("8x8"), "{e}");
    let e = Mp4Writer::create(&dir.join("x.mp4"), 64, 64, f64::NAN)
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame rate"), "{e}");
    let empty = Mp4Writer::create(&dir.join("empty.mp4"), 64, 64, 30.0).unwrap();
    assert!(empty.finish().is_err());
    assert!(!dir.join("empty.mp4").exists());
}

/// Thousands of mutated MP4 files (container and H.264 bytes alike): opening and decoding them
/// gives frames or errors, never a panic.
#[test]
fn mutated_videos_never_panic() {
    let dir = unique_scratch("video-fuzz");
    let seed = dir.join("seed.mp4");
    write_video(&seed, 32, 32, 4, 30.0);
    let base = std::fs::read(&seed).unwrap();
    // The container's index (moov, at the end) is where most parsing happens: mutations are
    // drawn there twice as often as over the whole file.
    let moov = base.windows(4).rposition(|w| w == b"moov").unwrap() - 4;
    let mut rng = Lcg(0x5eed_0001);
    let (mut opened, mut decoded, mut errors) = (0, 0, 0);
    let path = dir.join("m.mp4");
    for i in 0..2000 {
        let mut bytes = base.clone();
        if i % 3 == 0 {
            mutate_bytes(&mut bytes, &base, &mut rng);
        } else {
            let mut tail = bytes.split_off(moov);
            mutate_bytes(&mut tail, &base[moov..], &mut rng);
            bytes.extend_from_slice(&tail);
        }
        std::fs::write(&path, &bytes).unwrap();
        if std::env::var_os("ROTRACK_FUZZ_TRACE").is_some() {
            eprintln!("case {i}");
            std::fs::write(dir.join(format!("case{i}.mp4")), &bytes).unwrap();
        }
        match VideoFile::open(&path) {
            Ok(mut v) => {
                opened += 1;
                let mut failed = false;
                while let Some(f) = v.next_frame(true) {
                    if f.is_err() {
                        failed = true;
                    }
                }
                if failed {
                    errors += 1;
                } else {
                    decoded += 1;
                }
            }
            Err(e) => {
                assert!(e.to_string().contains("m.mp4"), "{e}");
                errors += 1;
            }
        }
    }
    eprintln!(
        "2000 mutated videos: {opened} opened, {decoded} decoded to the end, {errors} errors"
    );
    assert!(errors > 100, "the mutations should break many files");
}

#[test]
fn an_image_folder_is_read_in_natural_order() {
    let dir = unique_scratch("images-natural");
    for k in [1u32, 2, 10, 3] {
        let img = frame(40, 30, k);
        let buf = image::RgbImage::from_raw(40, 30, img.data).unwrap();
        buf.save(dir.join(format!("shot{k}.png"))).unwrap();
    }
    std::fs::write(dir.join("notes.txt"), "ignored").unwrap();
    let mut f = ImageFolder::open(&dir, 15.0).unwrap();
    assert_eq!(f.info().seq_length, 4);
    assert_eq!(f.image_path(3).unwrap(), dir.join("shot3.png"));
    assert_eq!(f.image_path(4).unwrap(), dir.join("shot10.png"));
    let mut got = Vec::new();
    while let Some(fr) = f.next_frame(true) {
        let fr = fr.unwrap();
        got.push((
            fr.index,
            fr.timestamp,
            fr.color.unwrap().data[0..3].to_vec(),
        ));
    }
    assert_eq!(got.len(), 4);
    assert!((got[3].1 - 3.0 / 15.0).abs() < 1e-12);
    // Frame 4 is shot10: its square starts at x = 40, off this 40-pixel frame, so pixel (0, 0)
    // is the background there and in every frame.
    assert_eq!(got[3].2, frame(40, 30, 10).data[0..3].to_vec());
    assert!(rotrack_video::is_image_folder(&dir));
    std::fs::write(dir.join("seqinfo.ini"), "[Sequence]\n").unwrap();
    assert!(!rotrack_video::is_image_folder(&dir));
}

#[test]
fn image_folder_errors_name_the_file_or_folder() {
    let dir = unique_scratch("images-bad");
    let e = ImageFolder::open(&dir, 30.0).unwrap_err().to_string();
    assert!(e.contains("no images"), "{e}");
    let a = frame(40, 30, 0);
    image::RgbImage::from_raw(40, 30, a.data)
        .unwrap()
        .save(dir.join("a1.png"))
        .unwrap();
    let b = frame(20, 30, 0);
    image::RgbImage::from_raw(20, 30, b.data)
        .unwrap()
        .save(dir.join("a2.png"))
        .unwrap();
    std::fs::write(dir.join("a3.jpg"), "corrupt").unwrap();
    let e = ImageFolder::open(&dir, 0.0).unwrap_err().to_string();
    assert!(e.contains("frame rate"), "{e}");
    let mut f = ImageFolder::open(&dir, 30.0).unwrap();
    assert!(f.next_frame(true).unwrap().is_ok());
    let e = f.next_frame(true).unwrap().unwrap_err().to_string();
    assert!(e.contains("a2.png") && e.contains("20x30"), "{e}");
    let e = f.next_frame(true).unwrap().unwrap_err().to_string();
    assert!(e.contains("a3.jpg"), "{e}");
    assert!(f.next_frame(true).is_none());
}
