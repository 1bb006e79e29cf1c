//! Bounded mutation tests of the parsers this project's configs and detections go through: a
//! tracker config (parse, component tables, building every stage), a MOTChallenge `det.txt`, and
//! the points and masks CSVs that `rotrack draw` reads.
//! Each mutated input must give a result or an error, never a panic. Mutations are single-byte
//! replacements, deletions and truncations from a fixed-seed generator, so a failure reproduces.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use rotrack::pipeline::{Pipeline, PipelineConfig};
use rotrack_testkit::{mutate, Lcg};

#[test]
fn mutated_configs_never_panic() {
    rotrack::link();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    // A sequence folder with a det.txt, so that a mutation that keeps the config valid builds.
    let seq_dir = tempfile::tempdir().unwrap();
    let seq = seq_dir.path();
    std::fs::create_dir_all(seq.join("det")).unwrap();
    std::fs::write(
        seq.join("det/det.txt"),
        "1,-1,10,20,30,60,0.9,-1,-1,-1\n2,-1,11,21,30,60,0.8,-1,-1,-1\n",
    )
    .unwrap();
    let mut rng = Lcg(17);
    let (mut built, mut errors) = (0usize, 0usize);
    for name in [
        "botsort.toml",
        "bytetrack.toml",
        "rotrack.toml",
        "rotrack-rotation.toml",
        "botsort-sof.toml",
        "botsort-orb.toml",
        "botsort-ecc.toml",
    ] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        for _ in 0..1000 {
            let m = mutate(&text, &mut rng);
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                let cfg = PipelineConfig::from_str(&m, name)?;
                cfg.components()?;
                let ctx = cfg.context(seq, "seq", Some(10), Some(30.0));
                Pipeline::build(&cfg, &ctx, 30.0).map(|_| ())
            }));
            match outcome {
                Ok(Ok(())) => built += 1,
                Ok(Err(e)) => {
                    assert!(!e.to_string().is_empty());
                    errors += 1;
                }
                Err(_) => panic!("config {name} mutated to\n{m}\npanicked"),
            }
        }
    }
    eprintln!("mutated configs: {built} built, {errors} errors");
    // Both outcomes occur: the mutations reach every stage's config, not only the TOML parser.
    assert!(
        built > 200 && errors > 200,
        "{built} built, {errors} errors"
    );
}

#[test]
fn mutated_det_files_never_panic() {
    let text = "1,-1,10.5,20,30,60,0.9,-1,-1,-1\n1,-1,100,20,30,60,0.4,-1,-1,-1\n\
                2,-1,11,21,30,60,0.85,-1,-1,-1\n3,-1,12,22,31,61,0.8,-1,-1,-1\n";
    let path = Path::new("det.txt");
    let mut rng = Lcg(5);
    let mut ok = 0usize;
    for _ in 0..3000 {
        let m = mutate(text, &mut rng);
        let outcome = catch_unwind(|| rotrack::io::mot::parse_detections(&m, path, Some(3)));
        match outcome {
            Ok(Ok(frames)) => {
                ok += 1;
                assert!(frames.iter().flatten().all(|d| d.bbox.is_valid()
                    && d.bbox.width() > 0.0
                    && d.bbox.height() > 0.0
                    && d.score.is_finite()));
            }
            Ok(Err(e)) => assert!(e.to_string().contains("det.txt"), "{e}"),
            Err(_) => panic!("det.txt mutated to\n{m}\npanicked"),
        }
    }
    assert!(ok > 100, "only {ok} mutations parsed");
}

#[test]
fn shifted_columns_empty_fields_and_zero_sizes_are_refused_in_every_row_file() {
    // Every field of every line: deleted (the columns after it shift; det.txt), an empty field inserted
    // before it, a stray character merging it with the next; every width and height set to 0.
    // Each mutation of a det.txt and of a results file is refused, naming the file and the line.
    use rotrack::io::mot::{parse_detections, parse_rows, RowFormat};
    let det = "1,-1,10.5,20,30,60,0.9,-1,-1,-1\n2,-1,11,21,30,60,0.85,-1,-1,-1\n";
    let res = "1,1,10.5,20,30,60,0.9,-1,-1,-1\n2,1,11,21,30,60,0.85,-1,-1,-1\n";
    let mut refused = 0usize;
    for (text, name) in [(det, "det.txt"), (res, "res.txt")] {
        let path = Path::new(name);
        let parse = |t: &str| match name {
            "det.txt" => parse_detections(t, path, Some(3)).map(|_| ()),
            _ => parse_rows(t, path, RowFormat::Tracks).map(|_| ()),
        };
        assert!(parse(text).is_ok(), "{name}");
        let lines: Vec<&str> = text.lines().collect();
        for (li, line) in lines.iter().enumerate() {
            let cols: Vec<&str> = line.split(',').collect();
            let mut variants = Vec::new();
            for k in 0..cols.len() {
                // A results row of 9 fields is legitimate (MOT16/17 gt), so a deleted field
                // is only told in det.txt, which has 7 or 10.
                if name == "det.txt" {
                    let mut c: Vec<String> = cols.iter().map(|s| s.to_string()).collect();
                    c.remove(k);
                    variants.push(c.join(","));
                }
                let mut c: Vec<String> = cols.iter().map(|s| s.to_string()).collect();
                c.insert(k, String::new());
                variants.push(c.join(","));
                if k + 1 < cols.len() {
                    let mut c: Vec<String> = cols.iter().map(|s| s.to_string()).collect();
                    let next = c.remove(k + 1);
                    c[k] = format!("{}x{next}", c[k]);
                    variants.push(c.join(","));
                }
            }
            for k in [4, 5] {
                let mut c: Vec<String> = cols.iter().map(|s| s.to_string()).collect();
                c[k] = "0".into();
                variants.push(c.join(","));
            }
            for v in variants {
                let mut all = lines.clone();
                all[li] = &v;
                let t = all.join("\n");
                let e = parse(&t).expect_err(&v).to_string();
                let at = format!("{name}:{}", li + 1);
                assert!(e.contains(&at), "`{v}`: {e}");
                refused += 1;
            }
        }
    }
    assert!(refused > 100, "{refused}");
}

/// Up to three mutations of `text`.
fn mutate_some(text: &str, rng: &mut Lcg) -> String {
    let mut m = text.to_string();
    for _ in 0..=rng.below(3) {
        if !m.is_empty() {
            m = mutate(&m, rng);
        }
    }
    m
}

#[test]
fn mutated_points_files_never_panic() {
    // The current layout (with each point's depth uncertainty) and the older one without it.
    let texts = [
        "frame,id,u,v,depth_m,x,y,z,source,sigma_m\n\
         1,3,320.50,240.00,2.0000,0.0100,0.0200,2.0000,center,0.0160\n\
         2,3,321.00,241.00,2.1000,0.0110,0.0210,2.1000,kept-offset,0.0176\n\
         2,4,100.00,50.00,0.0000,0.0000,0.0000,0.0000,no-depth,0.0000\n\
         3,3,322.00,242.00,2.2000,0.0120,0.0220,2.2000,held,0.0500\n",
        "frame,id,u,v,depth_m,x,y,z,source\n\
         1,3,320.50,240.00,2.0000,0.0100,0.0200,2.0000,center\n\
         2,3,321.00,241.00,2.1000,0.0110,0.0210,2.1000,kept-offset\n\
         2,4,100.00,50.00,0.0000,0.0000,0.0000,0.0000,no-depth\n\
         3,3,322.00,242.00,2.2000,0.0120,0.0220,2.2000,held\n",
    ];
    let path = Path::new("run.points.csv");
    for (k, text) in texts.iter().enumerate() {
        let rows = rotrack::locate::points::parse_points_csv(text, path).unwrap();
        assert_eq!(rows.len(), 4);
        assert_eq!(rows[3].point.sigma_m, if k == 0 { 0.05 } else { 0.0 });
        let mut rng = Lcg(23 + k as u64);
        let mut ok = 0usize;
        for _ in 0..4000 {
            let m = mutate_some(text, &mut rng);
            match catch_unwind(|| rotrack::locate::points::parse_points_csv(&m, path)) {
                Ok(Ok(rows)) => {
                    ok += 1;
                    assert!(rows.iter().all(|r| r.frame >= 1
                        && r.point.depth_m.is_finite()
                        && r.point.sigma_m.is_finite()
                        && r.point.sigma_m >= 0.0));
                }
                Ok(Err(e)) => assert!(e.to_string().starts_with("run.points.csv:"), "{e}"),
                Err(_) => panic!("points file mutated to\n{m}\npanicked"),
            }
        }
        assert!(ok > 100, "only {ok} mutations parsed (layout {k})");
    }
}

#[test]
fn mutated_masks_files_never_panic() {
    // The current layout (with the prompt's background points) and the older one without them.
    let texts = [
        "frame,id,x,y,width,height,runs,background\n\
         4,2,10,3,3,2,0 2 3 1,11:4 12:3\n\
         9,5,100,40,4,3,1 5 2 4,\n",
        "frame,id,x,y,width,height,runs\n\
         4,2,10,3,3,2,0 2 3 1\n\
         9,5,100,40,4,3,1 5 2 4\n",
    ];
    let path = Path::new("run.masks.csv");
    for (k, text) in texts.iter().enumerate() {
        let masks = rotrack::locate::mask_file::parse_masks_csv(text, path).unwrap();
        assert_eq!(masks.len(), 2);
        assert_eq!(masks[0].background.len(), if k == 0 { 2 } else { 0 });
        let mut rng = Lcg(29 + k as u64);
        let mut ok = 0usize;
        for _ in 0..4000 {
            let m = mutate_some(text, &mut rng);
            match catch_unwind(|| rotrack::locate::mask_file::parse_masks_csv(&m, path)) {
                Ok(Ok(masks)) => {
                    ok += 1;
                    for k in masks {
                        assert_eq!(k.data.len(), (k.width * k.height) as usize);
                        assert!(k.frame >= 1 && k.width >= 1 && k.height >= 1);
                        assert!(
                            k.background.len() <= rotrack::locate::mask_file::MAX_BACKGROUND_POINTS
                        );
                    }
                }
                Ok(Err(e)) => assert!(e.to_string().starts_with("run.masks.csv:"), "{e}"),
                Err(_) => panic!("masks file mutated to\n{m}\npanicked"),
            }
        }
        assert!(ok > 100, "only {ok} mutations parsed");
    }
}
