//! Figs. 9-10 on a stand-in pipeline (no MobileSAM, well under a second): the variants that differ
//! only in `[locate] background_point` are paired (others are not), each job's masks are kept
//! beside its results (and reused with them), and the report draws `background_point.png` from the
//! frames where the two masks differ most, with their IoUs in `report.md`.

use std::path::{Path, PathBuf};

use rotrack_ablation::background_point::{
    background_point_figure, background_point_image, background_point_pairs, mask_iou,
    BackgroundPointPair, POINT_COLOUR,
};
use rotrack_ablation::report::write_report;
use rotrack_ablation::runner::run_ablation_with;
use rotrack_ablation::{AblationPlan, AblationResult, JobStatus};
use rotrack_core::{BBox, ColorImage, TrackMask, TrackOutput, Warp};
use rotrack_pipeline::{sequence_name, PipelineConfig, RunOptions, RunOutput, StageTimings};

const FRAMES: u32 = 8;
const W: u32 = 160;
const H: u32 = 120;

fn tmp(name: &str) -> PathBuf {
    rotrack_testkit::scratch(&format!("ablation-bgpoint-{name}"))
}

/// A MOTChallenge folder of `FRAMES` grey PNG frames with a darker person-sized block.
fn sequence(dir: &Path) -> PathBuf {
    let seq = dir.join("seqs").join("fake");
    std::fs::create_dir_all(seq.join("img1")).unwrap();
    std::fs::write(
        seq.join("seqinfo.ini"),
        format!("[Sequence]\nname=fake\nimDir=img1\nframeRate=30\nseqLength={FRAMES}\nimWidth={W}\nimHeight={H}\nimExt=.png\n"),
    )
    .unwrap();
    for f in 1..=FRAMES {
        let mut img = ColorImage {
            width: W,
            height: H,
            data: vec![180; (W * H * 3) as usize],
        };
        rotrack_viz::canvas::Canvas::new(&mut img).fill_rect(60, 30, 90, 100, [60, 80, 100], 255);
        rotrack_viz::draw::save_png(&seq.join(format!("img1/{f:06}.png")), &img).unwrap();
    }
    seq
}

/// A config file: a name, `[locate]` with `locate` and optional extra tables (parsed, never built).
fn config(dir: &Path, name: &str, locate: &str, extra: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    let body = format!(
        "name = \"{name}\"\ndescription = \"{name} variant\"\n[detector]\nkind = \"motfile\"\npath = \"x\"\n\n[associator]\nkind = \"byte\"\n\n\
         [occlusion]\nkind = \"depth-jump\"\n\n[segmenter]\nkind = \"mobilesam\"\n\n[locate]\nanchor = [0.5, 0.5]\n{locate}\n{extra}"
    );
    std::fs::write(&p, body).unwrap();
    p
}

/// A `w` × `h` block mask at `(x, y)` on `frame`, with the prompt's background points.
fn block(frame: u32, x: u32, y: u32, w: u32, h: u32, background: &[(f64, f64)]) -> TrackMask {
    TrackMask {
        frame,
        id: 1,
        x,
        y,
        width: w,
        height: h,
        data: vec![1; (w * h) as usize],
        background: Vec::new(),
    }
    .with_background(background)
}

/// The stand-in pipeline: track 1 on the block on every frame; masks on frames 3, 5 and 6. The
/// variants with a background point (`background_point = true` in the file) return the whole box
/// on frame 3 (as without: IoU 1) and a smaller mask on frames 5 (IoU 0.5) and 6 (IoU 52/70), with
/// the point; the others the whole box.
fn run(cfg: &PipelineConfig, dir: &Path, _: &RunOptions) -> rotrack_core::Result<RunOutput> {
    let with = cfg
        .locate
        .as_ref()
        .and_then(|l| l.get("background_point"))
        .and_then(|v| v.as_bool())
        .unwrap_or(false);
    let tracks = (1..=FRAMES)
        .map(|frame| TrackOutput {
            frame,
            id: 1,
            bbox: BBox::from_tlwh(60.0, 30.0, 30.0, 70.0),
            score: 0.9,
            class_id: 0,
            det_index: None,
            point: None,
        })
        .collect();
    let pt = [(75.0, 40.0)];
    let masks = if with {
        vec![
            block(3, 60, 30, 30, 70, &pt),
            block(5, 60, 30, 30, 35, &pt),
            block(6, 60, 30, 30, 52, &pt),
        ]
    } else {
        vec![
            block(3, 60, 30, 30, 70, &[]),
            block(5, 60, 30, 30, 70, &[]),
            block(6, 60, 29, 30, 70, &[]),
        ]
    };
    Ok(RunOutput {
        sequence: sequence_name(dir),
        config: cfg.name.clone(),
        frames: FRAMES,
        tracks,
        timings: StageTimings {
            frames: FRAMES as u64,
            ..Default::default()
        },
        motion_failures: 0,
        motion_summary: None,
        warps: vec![Warp::default(); FRAMES as usize],
        raw_warps: vec![Warp::default(); FRAMES as usize],
        frame_stats: Vec::new(),
        locate: None,
        segments: None,
        masks,
        times: Vec::new(),
        time_origin_ns: None,
    })
}

fn ablate(dir: &Path, configs: Vec<PathBuf>, resume: bool) -> (AblationPlan, AblationResult) {
    let plan = AblationPlan {
        configs,
        sequences: vec![dir.join("seqs/fake")],
        out: dir.join("out"),
        resume,
        ..Default::default()
    };
    let r = run_ablation_with(&plan, &run).unwrap();
    for j in &r.jobs {
        assert!(j.has_run_data(), "{}: {:?}", j.config, j.status);
    }
    (plan, r)
}

#[test]
fn only_variants_that_differ_in_background_point_alone_are_paired() {
    let dir = tmp("pairs");
    sequence(&dir);
    let configs = vec![
        config(&dir, "box", "background_point = false", ""),
        // Another detector threshold as well: not a pair with `box`.
        config(
            &dir,
            "other",
            "background_point = true",
            "[tracker]\nnew_track_thresh = 0.9\n",
        ),
        // The locator's default (true) when the key is left out.
        config(&dir, "default", "", ""),
        config(&dir, "bgp", "background_point = true", ""),
        // Another [locate] key as well.
        config(
            &dir,
            "wide",
            "background_point = false\nwindow_radius = 4",
            "",
        ),
    ];
    let (_, r) = ablate(&dir, configs, false);
    assert_eq!(
        background_point_pairs(&r),
        [BackgroundPointPair {
            without: "box".into(),
            with: "default".into(),
        }]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_figure_shows_the_frames_where_the_masks_differ_most() {
    let dir = tmp("figure");
    sequence(&dir);
    let box_ = config(&dir, "box", "background_point = false", "");
    let bgp = config(&dir, "bgp", "background_point = true", "");
    let (plan, r) = ablate(&dir, vec![box_.clone(), bgp.clone()], false);

    // The masks are kept beside the results, with the prompt's point.
    let kept = plan.out.join("results/bgp/fake.masks.csv");
    let text = std::fs::read_to_string(&kept).unwrap();
    assert!(text.lines().nth(2).unwrap().ends_with(",75:40"), "{text}");
    let figs = background_point_figure(&r);
    assert_eq!(figs.len(), 1);
    let f = &figs[0];
    assert_eq!((f.common, f.differing), (3, 2));
    let picked: Vec<(u32, f64)> = f.picked.iter().map(|p| (p.frame, p.iou)).collect();
    assert_eq!(picked.len(), 2, "{picked:?}");
    assert_eq!(picked[0].0, 5);
    assert!((picked[0].1 - 0.5).abs() < 1e-9, "{picked:?}");
    assert_eq!(picked[1].0, 6);
    assert!((picked[1].1 - 52.0 / 70.0).abs() < 1e-9, "{picked:?}");
    assert!(f.picked[0].bbox.is_some());
    assert_eq!(
        mask_iou(&f.picked[0].without, &f.picked[0].without),
        1.0,
        "a mask against itself"
    );

    // The image: two rows of two panels; the red cross only in the right-hand column.
    let img = background_point_image(f, &Default::default())
        .unwrap()
        .unwrap();
    let red: Vec<u32> = (0..img.width * img.height)
        .filter(|i| {
            let k = *i as usize * 3;
            img.data[k..k + 3] == POINT_COLOUR
        })
        .map(|i| i % img.width)
        .collect();
    assert!(!red.is_empty(), "no background point drawn");
    assert!(
        red.iter().all(|&x| x > img.width / 2),
        "a background point in the left-hand (box only) column"
    );

    // The report: the PNG and a row per picked pair with its IoU.
    write_report(&r, &plan.out).unwrap();
    let md = std::fs::read_to_string(plan.out.join("report.md")).unwrap();
    assert!(md.contains("(the paper's Figs. 9-10)"), "{md}");
    assert!(
        md.contains("| fake | 5 | 1 | 0.500 | 2100 | 1050 |"),
        "{md}"
    );
    assert!(md.contains("| fake | 6 | 1 | 0.743 |"), "{md}");
    assert!(!md.contains("| fake | 3 | 1 |"), "{md}");
    assert!(md.contains("](background_point.png)"), "{md}");
    let png = std::fs::read(plan.out.join("background_point.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
    assert_eq!(width, img.width);

    // Resumed: the masks come back from the kept files; without them the job runs again.
    let (_, again) = ablate(&dir, vec![box_.clone(), bgp.clone()], true);
    for (a, b) in again.jobs.iter().zip(&r.jobs) {
        assert_eq!(a.status, JobStatus::Reused, "{}", a.config);
        assert_eq!(a.masks, b.masks, "{}", a.config);
    }
    std::fs::remove_file(&kept).unwrap();
    let (_, redo) = ablate(&dir, vec![box_, bgp], true);
    let j = redo.jobs.iter().find(|j| j.config == "bgp").unwrap();
    assert_eq!(j.status, JobStatus::Done);
    assert!(
        j.redo_reason.as_deref().unwrap().contains("masks file"),
        "{:?}",
        j.redo_reason
    );
    assert!(kept.is_file());

    // Frames that cannot be read again cost the figure, not the report.
    std::fs::remove_dir_all(dir.join("seqs/fake/img1")).unwrap();
    std::fs::remove_file(plan.out.join("background_point.png")).unwrap();
    write_report(&redo, &plan.out).unwrap();
    let md = std::fs::read_to_string(plan.out.join("report.md")).unwrap();
    assert!(
        md.contains("`background_point.png` is not written: "),
        "{md}"
    );
    assert!(!plan.out.join("background_point.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn without_differing_masks_nothing_is_drawn_and_the_report_says_so() {
    let dir = tmp("same");
    sequence(&dir);
    // Both without the point in the stand-in's eyes (`background_point` absent reads as false
    // there), but a pair for the report: `default` takes the locator's default, true.
    let (plan, r) = ablate(
        &dir,
        vec![
            config(&dir, "box", "background_point = false", ""),
            config(&dir, "default", "", ""),
        ],
        false,
    );
    assert_eq!(background_point_pairs(&r).len(), 1);
    write_report(&r, &plan.out).unwrap();
    let md = std::fs::read_to_string(plan.out.join("report.md")).unwrap();
    assert!(
        md.contains("3 masks of the same sequence, frame and track, 0 differ")
            && md.contains("No frame qualifies"),
        "{md}"
    );
    assert!(!plan.out.join("background_point.png").exists());

    // No pair at all: no section.
    let (plan, r) = ablate(
        &dir,
        vec![config(&dir, "box", "background_point = false", "")],
        false,
    );
    write_report(&r, &plan.out).unwrap();
    let md = std::fs::read_to_string(plan.out.join("report.md")).unwrap();
    assert!(!md.contains("Figs. 9-10"), "{md}");
    std::fs::remove_dir_all(&dir).unwrap();
}
