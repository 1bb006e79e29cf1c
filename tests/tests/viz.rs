//! Pictures of a run (`rotrack_viz`) on a short simulated sequence: `rotrack draw`'s frames and
//! animation, and the Foxglove MCAP of `rotrack run --viz` read back with the `mcap` crate.

use std::collections::BTreeMap;
use std::path::Path;

use rotrack::core::{PointSource, TrackMask, TrackOutput};
use rotrack::io::recording::ChunkCompression;
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions, RunOutput};
use rotrack_sim::embedded;
use rotrack_viz::foxglove::{
    TOPIC_ANNOTATIONS, TOPIC_CALIBRATION, TOPIC_IMAGE, TOPIC_SCENE, TOPIC_TF, TOPIC_WARP,
};
use rotrack_viz::{draw_sequence, read_run, DrawOptions, PngFrames};

const FRAMES: u32 = 12;

/// A simulated shaky-camera sequence and ROTrack's run on it (with warps), plus one mask on the first
/// track's frame so that an outline is drawn whatever the segmenter did.
fn run(dir: &Path) -> anyhow::Result<(std::path::PathBuf, RunOutput)> {
    rotrack::link();
    let seq = rotrack_tests::sim_sequence(dir, embedded::SHAKY, "sim-shaky", 1, FRAMES)?;
    let cfg = PipelineConfig::from_file(&rotrack_tests::config("rotrack.toml"))?;
    let mut out = run_sequence(
        &cfg,
        &seq,
        &RunOptions {
            keep_warps: true,
            ..RunOptions::default()
        },
    )?;
    let t = *out.tracks.first().expect("the run has tracks");
    let (x, y) = (t.bbox.x1.max(0.0) as u32 + 2, t.bbox.y1.max(0.0) as u32 + 2);
    out.masks.push(TrackMask {
        frame: t.frame,
        id: t.id,
        x,
        y,
        width: 20,
        height: 30,
        data: vec![1; 600],
        background: Vec::new(),
    });
    Ok((seq, out))
}

#[test]
fn draw_writes_every_frame_and_an_animation_of_the_run() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let (seq, out) = run(tmp.path())?;
    assert!(
        out.tracks.iter().any(|t| t.point.is_some()),
        "the run has 3D points"
    );
    // Through the files `rotrack run` writes, as `rotrack draw` reads them.
    let results = tmp.path().join("run.txt");
    let points = tmp.path().join("run.points.csv");
    let masks = tmp.path().join("run.masks.csv");
    rotrack::io::write_results(&results, &out.tracks)?;
    rotrack::locate::write_points_csv(&points, &out.tracks)?;
    rotrack::locate::write_masks_csv(&masks, &out.masks)?;
    let tracks = read_run(&results, Some(&points))?;
    assert_eq!(tracks.len(), out.tracks.len());
    assert_eq!(
        tracks.iter().filter(|t| t.point.is_some()).count(),
        out.tracks.iter().filter(|t| t.point.is_some()).count()
    );
    let masks = rotrack::locate::read_masks_csv(&masks)?;
    assert_eq!(masks, out.masks);

    let frames_dir = tmp.path().join("drawn");
    let gif = frames_dir.join("run.gif");
    let opts = DrawOptions {
        gif: Some(gif.clone()),
        ..DrawOptions::default()
    };
    let s = draw_sequence(&seq, &tracks, &masks, &frames_dir, &opts)?;
    assert_eq!((s.frames, s.png, s.gif_frames), (12, 12, 12));
    let pngs = std::fs::read_dir(&frames_dir)?
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "png"))
        })
        .count();
    assert_eq!(pngs, FRAMES as usize);
    // A drawn frame differs from the source inside a box's label, and has the source's size.
    let m = &masks[0];
    let name = format!("{:06}.png", m.frame);
    let f5 = rotrack::io::images::load_color(&frames_dir.join(&name))?;
    let src = rotrack::io::images::load_color(&seq.join("img1").join(&name))?;
    assert_eq!((f5.width, f5.height), (src.width, src.height));
    let changed = f5
        .data
        .chunks(3)
        .zip(src.data.chunks(3))
        .filter(|(a, b)| a != b)
        .count();
    assert!(changed > 500, "{changed} pixels drawn");
    // The mask's outline is in its track's colour.
    let i = ((m.y * f5.width + m.x) * 3) as usize;
    assert_eq!(f5.data[i..i + 3], rotrack_viz::id_color(m.id));

    let mut d = gif::DecodeOptions::new();
    d.set_color_output(gif::ColorOutput::RGBA);
    let mut r = d.read_info(std::fs::File::open(&gif)?)?;
    let mut n = 0;
    while let Some(f) = r.read_next_frame()? {
        assert_eq!(
            (f.width as u32, f.height as u32),
            (src.width / 2, src.height / 2)
        );
        n += 1;
    }
    assert_eq!(n, FRAMES);

    // Only some frames as PNG, no animation.
    let only = tmp.path().join("only");
    let opts = DrawOptions {
        png: PngFrames::Only(vec![2, 7]),
        ..DrawOptions::default()
    };
    let s = draw_sequence(&seq, &tracks, &masks, &only, &opts)?;
    assert_eq!((s.frames, s.png, s.gif_frames), (2, 2, 0));
    assert!(only.join("000007.png").is_file() && !only.join("000003.png").exists());

    // A track on a frame the sequence does not have is an error naming the frame.
    let mut bad = tracks.clone();
    bad[0].frame = FRAMES + 1;
    let msg = draw_sequence(&seq, &bad, &[], &only, &opts)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("frame 13"), "{msg}");
    Ok(())
}

#[test]
fn the_foxglove_mcap_reads_back_with_its_schemas_and_counts() -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let (seq, out) = run(tmp.path())?;
    let cfg = PipelineConfig::from_file(&rotrack_tests::config("rotrack.toml"))?;
    let path = tmp.path().join("run.mcap");
    let mut source = rotrack::io::open_sequence_with(&seq, &cfg.input)?;
    let counts = rotrack_viz::write_run(
        &path,
        source.as_mut(),
        &out.tracks,
        &out.masks,
        &out.warps,
        ChunkCompression::Lz4,
    )?;
    assert_eq!(counts.frames, FRAMES as u64);

    let bytes = std::fs::read(&path)?;
    let summary = mcap::Summary::read(&bytes)?.expect("a summary section");
    let schemas: BTreeMap<String, (String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("every channel has a schema");
            (
                c.topic.clone(),
                (
                    s.name.clone(),
                    format!("{}/{}", s.encoding, c.message_encoding),
                ),
            )
        })
        .collect();
    let want = [
        (TOPIC_IMAGE, "foxglove.CompressedImage"),
        (TOPIC_ANNOTATIONS, "foxglove.ImageAnnotations"),
        (TOPIC_SCENE, "foxglove.SceneUpdate"),
        (TOPIC_WARP, "rotrack.Warp"),
        (TOPIC_TF, "foxglove.FrameTransform"),
        (TOPIC_CALIBRATION, "foxglove.CameraCalibration"),
    ];
    assert_eq!(schemas.len(), want.len());
    for (topic, name) in want {
        assert_eq!(
            schemas[topic],
            (name.to_string(), "jsonschema/json".to_string()),
            "{topic}"
        );
    }
    // Each schema is a JSON Schema titled by its name.
    for c in summary.channels.values() {
        let s = c.schema.as_ref().unwrap();
        let v: serde_json::Value = serde_json::from_slice(&s.data)?;
        assert_eq!(v["title"], s.name.as_str());
    }

    // Every message: counted per topic, and its JSON checked against the run.
    let mut by_topic: BTreeMap<String, u64> = BTreeMap::new();
    let per_frame = |f: u32| out.tracks.iter().filter(move |t| t.frame == f);
    let mut frame = 0u32;
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        *by_topic.entry(m.channel.topic.clone()).or_default() += 1;
        let v: serde_json::Value = serde_json::from_slice(&m.data)?;
        match m.channel.topic.as_str() {
            TOPIC_IMAGE => {
                frame += 1;
                assert_eq!(v["format"], "jpeg");
                let data = v["data"].as_str().unwrap();
                // base64 of a JPEG starts with the encoded SOI marker FF D8 FF.
                assert!(data.starts_with("/9j/"), "{}", &data[..8]);
            }
            TOPIC_ANNOTATIONS => {
                let tracks: Vec<&TrackOutput> = per_frame(frame).collect();
                let masks = out.masks.iter().filter(|k| k.frame == frame).count();
                let shapes = v["points"].as_array().unwrap();
                assert_eq!(shapes.len(), tracks.len() + masks, "frame {frame}");
                let with_point = tracks.iter().filter(|t| t.point.is_some()).count();
                assert_eq!(v["circles"].as_array().unwrap().len(), with_point);
                for (shape, t) in shapes.iter().zip(&tracks) {
                    assert_eq!(shape["type"], 2);
                    let x = shape["points"][0]["x"].as_f64().unwrap();
                    assert!((x - t.bbox.x1).abs() < 1e-9, "{x} {}", t.bbox.x1);
                }
            }
            TOPIC_SCENE => {
                let located = per_frame(frame)
                    .filter(|t| t.point.is_some_and(|p| p.source != PointSource::NoDepth))
                    .count();
                let entities = v["entities"].as_array().unwrap();
                assert_eq!(entities.len(), located, "frame {frame}");
                let points = per_frame(frame)
                    .filter_map(|t| t.point.filter(|p| p.source != PointSource::NoDepth));
                for (e, p) in entities.iter().zip(points) {
                    assert_eq!(e["frame_id"], rotrack_viz::foxglove::CAMERA_FRAME);
                    assert!(e["spheres"][0]["pose"]["position"]["z"].as_f64().unwrap() > 0.0);
                    // The point's stated depth sigma rides along as metadata.
                    assert_eq!(e["metadata"][1]["key"], "sigma_m");
                    let sigma: f64 = e["metadata"][1]["value"].as_str().unwrap().parse()?;
                    assert!(
                        sigma > 0.0 && (sigma - p.sigma_m).abs() < 1e-3,
                        "{sigma} {p:?}"
                    );
                }
            }
            TOPIC_WARP => assert_eq!(v["matrix"].as_array().unwrap().len(), 9),
            TOPIC_CALIBRATION => {
                // The simulator's camera: fx = fy = 615, principal point at the centre.
                assert_eq!(v["frame_id"], rotrack_viz::foxglove::CAMERA_FRAME);
                let k: Vec<f64> = v["K"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                assert_eq!(k.len(), 9);
                assert!(k[0] > 100.0 && k[4] > 100.0 && k[8] == 1.0, "{k:?}");
                assert_eq!(v["P"].as_array().unwrap().len(), 12);
                assert_eq!(v["width"].as_u64().unwrap() as f64, 2.0 * k[2]);
            }
            _ => {}
        }
    }
    let n = FRAMES as u64;
    let expected: BTreeMap<String, u64> = [
        (TOPIC_IMAGE, n),
        (TOPIC_ANNOTATIONS, n),
        (TOPIC_SCENE, n),
        (TOPIC_WARP, n),
        (TOPIC_TF, 1),
        (TOPIC_CALIBRATION, n),
    ]
    .into_iter()
    .map(|(t, c)| (t.to_string(), c))
    .collect();
    assert_eq!(by_topic, expected);
    assert_eq!(counts.messages, expected);
    // The project's own recording reader opens it too and lists the topics.
    let container = rotrack::io::recording::McapContainer::open(&path)?;
    use rotrack::io::recording::Container as _;
    assert_eq!(container.topics().len(), 6);
    Ok(())
}
