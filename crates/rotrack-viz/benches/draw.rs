//! Drawing speed at 640x480: one frame's annotations painted (five tracks with points, a mask, tails
//! of 30 frames), the PNG encoding of a drawn frame, and the GIF quantisation of one.
//!
//! `cargo bench -p rotrack-viz --bench draw`

use divan::Bencher;
use rotrack_core::{BBox, ColorImage, PointSource, TargetPoint, TrackMask, TrackOutput};
use rotrack_viz::{scenes, FrameScene, GifWriter, Painter, Style};

fn main() {
    divan::main();
}

/// A textured 640x480 frame.
fn frame() -> ColorImage {
    let (w, h) = (640u32, 480u32);
    let mut data = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let v = ((x * 7 + y * 13) ^ (x * y / 17)) as u8;
            data.extend_from_slice(&[v, v.wrapping_add(40), 255 - v]);
        }
    }
    ColorImage::new(w, h, data).unwrap()
}

/// Frame 40 of a run of five walking tracks with points (one held) and a mask on frame 40.
fn scene() -> FrameScene {
    let mut tracks = Vec::new();
    for f in 1..=40u32 {
        for id in 1..=5u64 {
            let x = 40.0 + id as f64 * 110.0 + f as f64 * 0.8;
            let bbox = BBox::new(x, 120.0, x + 70.0, 330.0);
            let source = if id == 3 {
                PointSource::Held
            } else {
                PointSource::Center
            };
            tracks.push(TrackOutput {
                frame: f,
                id,
                bbox,
                score: 0.9,
                class_id: 0,
                det_index: None,
                point: Some(TargetPoint {
                    pixel: bbox.center(),
                    depth_m: 3.0,
                    xyz: [0.5, -0.2, 3.0],
                    source,
                    sigma_m: 0.0,
                }),
            });
        }
    }
    let mask = TrackMask {
        frame: 40,
        id: 2,
        x: 290,
        y: 130,
        width: 60,
        height: 190,
        data: (0..60 * 190)
            .map(|i| u8::from((i % 60) > 8 && (i % 60) < 52))
            .collect(),
        background: Vec::new(),
    };
    scenes(40, &tracks, &[mask], 30).pop().unwrap()
}

#[divan::bench]
fn paint_640x480(b: Bencher) {
    let painter = Painter::new(Style::default());
    let scene = scene();
    let base = frame();
    b.with_inputs(|| base.clone())
        .bench_local_refs(|img| painter.paint(img, &scene));
}

#[divan::bench]
fn png_encode_640x480(b: Bencher) {
    let painter = Painter::new(Style::default());
    let mut img = frame();
    painter.paint(&mut img, &scene());
    let dir = std::env::temp_dir().join(format!("rotrack-viz-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("f.png");
    b.bench_local(|| rotrack_viz::draw::save_png(&path, &img).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

#[divan::bench]
fn gif_frame_640x480_half(b: Bencher) {
    let img = frame();
    let dir = std::env::temp_dir().join(format!("rotrack-viz-gif-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut w = GifWriter::create(&dir.join("a.gif"), 640, 480, 2, 30.0).unwrap();
    b.bench_local(|| w.push(&img).unwrap());
    drop(w);
    let _ = std::fs::remove_dir_all(&dir);
}

#[divan::bench]
fn font_rasterise_once() -> Painter {
    Painter::new(Style::default())
}

/// A folder sequence of `n` 640x480 PNG frames with five tracks on each, in a temporary folder.
fn sequence(n: u32) -> (std::path::PathBuf, Vec<TrackOutput>) {
    let dir = std::env::temp_dir().join(format!("rotrack-viz-seq-{}-{n}", std::process::id()));
    std::fs::create_dir_all(dir.join("img1")).unwrap();
    std::fs::write(
        dir.join("seqinfo.ini"),
        format!(
            "[Sequence]\nname=bench\nimDir=img1\nframeRate=30\nseqLength={n}\nimWidth=640\nimHeight=480\nimExt=.png\n"
        ),
    )
    .unwrap();
    let img = frame();
    for f in 1..=n {
        rotrack_viz::draw::save_png(&dir.join(format!("img1/{f:06}.png")), &img).unwrap();
    }
    let scene = scene();
    let tracks = (1..=n)
        .flat_map(|f| {
            scene
                .tracks
                .iter()
                .map(move |t| TrackOutput { frame: f, ..*t })
        })
        .collect();
    (dir, tracks)
}

/// `rotrack draw`'s work on 64 frames: read each PNG, paint, write the PNG, and append to the GIF
/// (frames per second = 64 / time).
#[divan::bench(args = [true, false])]
fn draw_sequence_64_frames(b: Bencher, gif: bool) {
    let (seq, tracks) = sequence(64);
    let out = seq.join("out");
    let opts = rotrack_viz::DrawOptions {
        gif: gif.then(|| out.join("a.gif")),
        ..Default::default()
    };
    b.bench_local(|| rotrack_viz::draw_sequence(&seq, &tracks, &[], &out, &opts).unwrap());
    let _ = std::fs::remove_dir_all(&seq);
}
