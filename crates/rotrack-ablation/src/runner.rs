//! Running every config on every sequence.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use rotrack_core::Warp;
use rotrack_eval::{
    evaluate_sequence, BenchmarkChoice, SequenceCounts, SequenceEval, SequenceInput, COMBINED,
};
use rotrack_pipeline::{
    run_sequence, sequence_name, FrameStats, PipelineConfig, RunOptions, RunOutput, StageTimings,
};

use crate::error::Result;
use crate::manifest::{
    check_reuse, config_digest, count_rows, embedded_digest, manifest_path, masks_path, read_masks,
    sequence_frames, sequence_key, JobKey, JobManifest, MANIFEST_VERSION,
};

/// What to run.
#[derive(Debug, Clone, Default)]
pub struct AblationPlan {
    /// Tracker configs (TOML files).
    pub configs: Vec<PathBuf>,
    /// Sequence folders.
    pub sequences: Vec<PathBuf>,
    /// The report folder.
    pub out: PathBuf,
    /// Override every sequence's frame rate.
    pub frame_rate: Option<f64>,
    /// Reuse results files already in `out/results` instead of running those jobs again, when
    /// their manifest matches the current config and sequence and the results file is complete
    /// ([`crate::manifest::check_reuse`]); other jobs are run again.
    pub resume: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// Also write each job that runs as a Foxglove MCAP ([`viz_path`]; reused jobs are not
    /// written again).
    pub viz: bool,
    /// Config files built into the binary ([`rotrack_pipeline::embedded::CONFIGS`]): when set,
    /// each of `configs` is a path among them, read with [`PipelineConfig::from_embedded`] (its
    /// `base` chain resolved among the same files), instead of a file on disk.
    pub embedded: Option<EmbeddedConfigs>,
}

/// Config files embedded as `(path, text)` pairs, as [`PipelineConfig::from_embedded`] reads them.
pub type EmbeddedConfigs = &'static [(&'static str, &'static str)];

/// One config of the plan.
#[derive(Debug, Clone)]
pub struct ConfigEntry {
    /// Its name (the config's `name`, else the file stem; made unique).
    pub name: String,
    /// The file.
    pub path: PathBuf,
    /// The parsed config, or why it failed to parse.
    pub config: std::result::Result<PipelineConfig, String>,
}

/// How a job ended.
#[derive(Debug, Clone, PartialEq)]
pub enum JobStatus {
    /// Ran now.
    Done,
    /// Results reused from an earlier run (`resume`); timings and per-frame data come from the
    /// job's manifest.
    Reused,
    /// Failed, with the error.
    Failed(String),
}

/// One (config, sequence) run.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// Config name.
    pub config: String,
    /// Sequence name.
    pub sequence: String,
    /// The sequence folder.
    pub sequence_dir: PathBuf,
    /// How it ended.
    pub status: JobStatus,
    /// Evaluation against `gt/gt.txt`, when the sequence has ground truth.
    pub eval: Option<SequenceEval>,
    /// Frames processed.
    pub frames: u32,
    /// Stage timings.
    pub timings: StageTimings,
    /// Per-frame statistics.
    pub frame_stats: Vec<FrameStats>,
    /// The warp applied on each frame.
    pub warps: Vec<Warp>,
    /// The motion compensator's own warp of each frame, before smoothing (empty in a manifest
    /// written before they were kept).
    pub raw_warps: Vec<Warp>,
    /// Frames on which motion compensation fell back to the identity.
    pub motion_failures: u64,
    /// The results file.
    pub results_path: PathBuf,
    /// 3D target points `(frame, track id, xyz)`, when the config locates targets.
    pub points: Vec<(u32, u64, [f64; 3])>,
    /// The points paired with the true ones ([`rotrack_eval::pair_points`]), when the sequence
    /// has `gt/points.csv`: the error by point source in the report.
    pub point_records: Vec<rotrack_eval::PointRecord>,
    /// With `resume`: why an earlier result was not reused and the job ran again.
    pub redo_reason: Option<String>,
    /// The masks the segmenter returned ([`RunOutput::masks`]), kept in
    /// `results/<config>/<sequence>.masks.csv` ([`masks_path`]) when the run segmented.
    pub masks: Vec<rotrack_core::TrackMask>,
}

impl JobResult {
    /// Whether the job has timings and per-frame data: it ran now or was reused from a manifest.
    pub fn has_run_data(&self) -> bool {
        matches!(self.status, JobStatus::Done | JobStatus::Reused)
    }
}

/// Everything an ablation produced.
#[derive(Debug, Clone)]
pub struct AblationResult {
    /// The configs in plan order.
    pub configs: Vec<ConfigEntry>,
    /// Sequence names in plan order.
    pub sequences: Vec<String>,
    /// Jobs, config-major in plan order.
    pub jobs: Vec<JobResult>,
    /// COMBINED evaluation per config (over its evaluated sequences), in config order.
    pub combined: Vec<Option<SequenceEval>>,
}

impl AblationResult {
    /// The jobs of one config.
    pub fn jobs_of<'a>(&'a self, config: &'a str) -> impl Iterator<Item = &'a JobResult> + 'a {
        self.jobs.iter().filter(move |j| j.config == config)
    }
}

/// Whether `name` is a plain file name: letters, digits, `-`, `_` and `.`, not starting with `.`
/// (so `results/<name>/` stays inside the report folder).
pub fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// `s` with every character that [`is_plain_name`] refuses replaced by `_`.
fn plain(s: &str) -> String {
    let t: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    match t.strip_prefix('.') {
        Some(rest) => format!("_{rest}"),
        None if t.is_empty() => "config".into(),
        None => t,
    }
}

fn unique_names(paths: &[PathBuf], embedded: Option<EmbeddedConfigs>) -> Vec<ConfigEntry> {
    let mut out: Vec<ConfigEntry> = Vec::new();
    for p in paths {
        let mut config = match embedded {
            Some(files) => PipelineConfig::from_embedded(files, &p.to_string_lossy()),
            None => PipelineConfig::from_file(p),
        }
        .map_err(|e| e.to_string());
        let stem = || {
            plain(
                &p.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            )
        };
        let base = match &config {
            Ok(c) if is_plain_name(&c.name) => c.name.clone(),
            Ok(c) => {
                let msg = format!(
                    "{}: config name {:?} is not a plain file name (letters, digits, '-', '_', '.', not starting with '.')",
                    p.display(),
                    c.name
                );
                config = Err(msg);
                stem()
            }
            Err(_) => stem(),
        };
        let mut name = base.clone();
        let mut k = 2;
        while out.iter().any(|e| e.name == name) {
            name = format!("{base}-{k}");
            k += 1;
        }
        out.push(ConfigEntry {
            name,
            path: p.clone(),
            config,
        });
    }
    out
}

/// Results file of a job.
pub fn results_path(out: &Path, config: &str, sequence: &str) -> PathBuf {
    out.join("results")
        .join(config)
        .join(format!("{sequence}.txt"))
}

/// Where `ablate --viz` writes a job's Foxglove MCAP: `<out>/viz/<config>/<sequence>.mcap`.
pub fn viz_path(out: &Path, config: &str, sequence: &str) -> PathBuf {
    out.join("viz")
        .join(config)
        .join(format!("{sequence}.mcap"))
}

/// Writes a run as a Foxglove MCAP at `path` (the sequence is read again for its images).
fn write_viz(
    cfg: &PipelineConfig,
    seq_dir: &Path,
    out: &RunOutput,
    path: &Path,
) -> rotrack_core::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| rotrack_core::Error::io(dir, e))?;
    }
    let mut source = rotrack_io::open_sequence_with(seq_dir, &cfg.input)?;
    rotrack_viz::write_run(
        path,
        source.as_mut(),
        &out.tracks,
        &out.masks,
        &out.warps,
        rotrack_io::recording::ChunkCompression::Lz4,
    )
    .map(|_| ())
}

/// Runs one config on one sequence folder (normally [`run_sequence`]).
pub type SequenceRunner<'a> =
    dyn Fn(&PipelineConfig, &Path, &RunOptions) -> rotrack_core::Result<RunOutput> + Sync + 'a;

fn run_job(
    plan: &AblationPlan,
    entry: &ConfigEntry,
    seq_dir: &Path,
    runner: &SequenceRunner<'_>,
) -> JobResult {
    let sequence = sequence_name(seq_dir);
    let results = results_path(&plan.out, &entry.name, &sequence);
    let mut job = JobResult {
        config: entry.name.clone(),
        sequence: sequence.clone(),
        sequence_dir: seq_dir.to_path_buf(),
        status: JobStatus::Done,
        eval: None,
        frames: 0,
        timings: StageTimings::default(),
        frame_stats: Vec::new(),
        warps: Vec::new(),
        raw_warps: Vec::new(),
        motion_failures: 0,
        results_path: results.clone(),
        points: Vec::new(),
        point_records: Vec::new(),
        redo_reason: None,
        masks: Vec::new(),
    };
    let cfg = match &entry.config {
        Ok(c) => c,
        Err(e) => {
            job.status = JobStatus::Failed(e.clone());
            return job;
        }
    };
    let digest = match plan.embedded {
        Some(files) => Ok(embedded_digest(files, &entry.path.to_string_lossy())),
        None => config_digest(&entry.path),
    };
    let key = match digest {
        Ok(digest) => JobKey {
            config: entry.name.clone(),
            config_digest: digest,
            sequence_dir: sequence_key(seq_dir),
            sequence_frames: sequence_frames(seq_dir),
            frame_rate: plan.frame_rate,
        },
        Err(e) => {
            job.status = JobStatus::Failed(e);
            return job;
        }
    };
    let reused = if plan.resume {
        match check_reuse(&results, &key)
            .and_then(|m| read_masks(&results, &m).map(|masks| (m, masks)))
        {
            Ok(m) => Some(m),
            Err(why) => {
                tracing::info!(config = %entry.name, sequence = %sequence, reason = %why, "redoing job");
                job.redo_reason = Some(why);
                None
            }
        }
    } else {
        None
    };
    if let Some((m, masks)) = reused {
        job.status = JobStatus::Reused;
        job.masks = masks;
        job.frames = m.frames;
        job.timings = (&m.timings).into();
        job.frame_stats = m.frame_stats.clone();
        job.warps = m.warps.iter().map(Into::into).collect();
        job.raw_warps = m.raw_warps.iter().map(Into::into).collect();
        job.motion_failures = m.motion_failures;
        job.points = m.points;
        job.point_records = m.point_records;
    } else {
        let opts = RunOptions {
            frame_rate: plan.frame_rate,
            keep_warps: true,
            ..Default::default()
        };
        // A manifest left from an earlier run must not vouch for the results written now.
        let mpath = manifest_path(&results);
        if let Err(e) = std::fs::remove_file(&mpath) {
            if e.kind() != std::io::ErrorKind::NotFound {
                job.status = JobStatus::Failed(format!("removing {}: {e}", mpath.display()));
                return job;
            }
        }
        match runner(cfg, seq_dir, &opts) {
            Ok(out) => {
                if let Err(e) = rotrack_io::write_results(&results, &out.tracks) {
                    tracing::warn!(config = %entry.name, sequence = %sequence, error = %e, "writing results failed");
                    job.status = JobStatus::Failed(e.to_string());
                    return job;
                }
                if let Err(e) = write_masks(&results, &out.masks) {
                    tracing::warn!(config = %entry.name, sequence = %sequence, error = %e, "writing the masks failed");
                    job.status = JobStatus::Failed(e.to_string());
                    return job;
                }
                if plan.viz {
                    let path = viz_path(&plan.out, &entry.name, &sequence);
                    if let Err(e) = write_viz(cfg, seq_dir, &out, &path) {
                        tracing::warn!(config = %entry.name, sequence = %sequence, error = %e, "writing the Foxglove MCAP failed");
                        job.status = JobStatus::Failed(e.to_string());
                        return job;
                    }
                }
                job.frames = out.frames;
                job.timings = out.timings;
                job.frame_stats = out.frame_stats;
                job.warps = out.warps;
                job.raw_warps = out.raw_warps;
                job.motion_failures = out.motion_failures;
                job.masks = out.masks;
                job.points = out
                    .tracks
                    .iter()
                    .filter_map(|t| t.point.map(|p| (t.frame, t.id, p.xyz)))
                    .collect();
                let truth = rotrack_io::recording::companion_dir(seq_dir);
                if !job.points.is_empty() && truth.join("gt/points.csv").is_file() {
                    match rotrack_eval::read_gt_targets(&truth) {
                        Ok(gt) => job.point_records = rotrack_eval::pair_points(&out.tracks, &gt),
                        Err(e) => {
                            job.status = JobStatus::Failed(format!("reading the true points: {e}"));
                            return job;
                        }
                    }
                }
                if let Err(e) = write_manifest(&job, key, &results) {
                    tracing::warn!(config = %entry.name, sequence = %sequence, error = %e, "writing the manifest failed");
                    job.status = JobStatus::Failed(e);
                    return job;
                }
            }
            Err(e) => {
                tracing::warn!(config = %entry.name, sequence = %sequence, error = %e, "job failed");
                job.status = JobStatus::Failed(e.to_string());
                return job;
            }
        }
    }
    let truth_dir = rotrack_io::recording::companion_dir(seq_dir);
    if truth_dir.join("gt").join("gt.txt").is_file() {
        match SequenceInput::read(&truth_dir, &results)
            .and_then(|i| evaluate_sequence(&i, BenchmarkChoice::Auto))
        {
            Ok(e) => job.eval = Some(e),
            Err(e) => job.status = JobStatus::Failed(format!("evaluation: {e}")),
        }
    }
    job
}

/// Writes a job's masks file beside its results ([`masks_path`]) when it segmented, and removes
/// one left from an earlier run when it did not.
fn write_masks(results: &Path, masks: &[rotrack_core::TrackMask]) -> rotrack_core::Result<()> {
    let path = masks_path(results);
    if !masks.is_empty() {
        return rotrack_locate::write_masks_csv(&path, masks);
    }
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(rotrack_core::Error::io(&path, e))
        }
        _ => Ok(()),
    }
}

/// Writes the manifest of a job that ran now, after its results file.
fn write_manifest(job: &JobResult, key: JobKey, results: &Path) -> std::result::Result<(), String> {
    let (rows, results_bytes) =
        count_rows(results).map_err(|e| format!("reading {}: {e}", results.display()))?;
    let m = JobManifest {
        version: MANIFEST_VERSION,
        key,
        frames: job.frames,
        rows,
        results_bytes,
        timings: (&job.timings).into(),
        motion_failures: job.motion_failures,
        frame_stats: job.frame_stats.clone(),
        warps: job.warps.iter().map(Into::into).collect(),
        raw_warps: job.raw_warps.iter().map(Into::into).collect(),
        points: job.points.clone(),
        point_records: job.point_records.clone(),
        masks: job.masks.len() as u64,
    };
    let path = manifest_path(results);
    let text = serde_json::to_vec(&m).map_err(|e| format!("{}: {e}", path.display()))?;
    rotrack_io::write_atomic_bytes(&path, &text).map_err(|e| e.to_string())
}

/// Runs one job of the plan: config `config` (an index into `plan.configs`, named as the whole
/// plan names it) on the sequence folder `seq_dir`, writing its results file and manifest as
/// [`run_ablation`] would. A distributed driver (the Python package's Ray ablation) runs the jobs
/// this way on its workers, then writes the report with [`run_ablation_with`] and `resume`, which
/// reuses every job that finished.
pub fn run_one_job(plan: &AblationPlan, config: usize, seq_dir: &Path) -> Result<JobResult> {
    let configs = unique_names(&plan.configs, plan.embedded);
    let entry = configs.get(config).ok_or_else(|| {
        crate::error::AblationError::Plan(format!(
            "config index {config} is outside the plan's {} configs",
            configs.len()
        ))
    })?;
    Ok(run_job(plan, entry, seq_dir, &run_sequence))
}

/// Runs the plan: every config on every sequence, in parallel across jobs. Results files are written
/// as jobs finish; the report is written by `report::write_report` (feature `plots`).
pub fn run_ablation(plan: &AblationPlan) -> Result<AblationResult> {
    run_ablation_with(plan, &run_sequence)
}

/// [`run_ablation`] with another way to run a config on a sequence (tests use a stand-in).
pub fn run_ablation_with(
    plan: &AblationPlan,
    runner: &SequenceRunner<'_>,
) -> Result<AblationResult> {
    std::fs::create_dir_all(&plan.out).map_err(|e| rotrack_core::Error::io(&plan.out, e))?;
    let configs = unique_names(&plan.configs, plan.embedded);
    let pairs: Vec<(usize, &PathBuf)> = (0..configs.len())
        .flat_map(|c| plan.sequences.iter().map(move |s| (c, s)))
        .collect();
    let bar = if plan.progress {
        ProgressBar::new(pairs.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} jobs {elapsed_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let jobs: Vec<JobResult> = pairs
        .par_iter()
        .map(|&(c, s)| {
            let j = run_job(plan, &configs[c], s, runner);
            bar.set_message(format!("{} on {}", j.config, j.sequence));
            bar.inc(1);
            j
        })
        .collect();
    bar.finish_and_clear();
    let combined = configs
        .iter()
        .map(|c| {
            let evals: Vec<&SequenceCounts> = jobs
                .iter()
                .filter(|j| j.config == c.name)
                .filter_map(|j| j.eval.as_ref().map(|e| &e.counts))
                .collect();
            (!evals.is_empty()).then(|| SequenceEval::new(COMBINED, SequenceCounts::combine(evals)))
        })
        .collect();
    Ok(AblationResult {
        configs,
        sequences: plan.sequences.iter().map(|s| sequence_name(s)).collect(),
        jobs,
        combined,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::{BBox, TrackOutput};
    use std::sync::atomic::{AtomicUsize, Ordering};

    const FRAMES: u32 = 6;

    fn tmp(name: &str) -> PathBuf {
        rotrack_testkit::scratch(&format!("ablation-runner-{name}"))
    }

    /// A tiny MOT sequence: `FRAMES` frames, one person standing still, with ground truth.
    fn sequence(dir: &Path) -> PathBuf {
        let seq = dir.join("seqs").join("tiny");
        std::fs::create_dir_all(seq.join("gt")).unwrap();
        std::fs::write(
            seq.join("seqinfo.ini"),
            format!("[Sequence]\nname=tiny\nimDir=img1\nframeRate=30\nseqLength={FRAMES}\nimWidth=640\nimHeight=480\nimExt=.jpg\n"),
        )
        .unwrap();
        let gt: String = (1..=FRAMES)
            .map(|f| format!("{f},1,100,100,50,120,1,1,1\n"))
            .collect();
        std::fs::write(seq.join("gt").join("gt.txt"), gt).unwrap();
        seq
    }

    /// A config file: `head` (its name, ...) and stages that parse (the stand-in runner never builds
    /// them, so no plugin is needed).
    fn config(dir: &Path, file: &str, head: &str) -> PathBuf {
        let p = dir.join(file);
        let body = format!("{head}\n[detector]\nkind = \"motfile\"\npath = \"{{sequence_dir}}/det/det.txt\"\n\n[associator]\nkind = \"byte\"\n");
        std::fs::write(&p, body).unwrap();
        p
    }

    /// A stand-in for the pipeline: one track on the true box on every frame; counts its calls.
    fn runner(
        calls: &AtomicUsize,
    ) -> impl Fn(&PipelineConfig, &Path, &RunOptions) -> rotrack_core::Result<RunOutput> + Sync + '_
    {
        move |cfg, dir, _| {
            calls.fetch_add(1, Ordering::SeqCst);
            let n = rotrack_io::SeqInfo::read(dir)?.seq_length;
            let tracks = (1..=n)
                .map(|frame| TrackOutput {
                    frame,
                    id: 1,
                    bbox: BBox::from_tlwh(100.0, 100.0, 50.0, 120.0),
                    score: 0.9,
                    class_id: 0,
                    det_index: None,
                    point: None,
                })
                .collect();
            Ok(RunOutput {
                sequence: sequence_name(dir),
                config: cfg.name.clone(),
                frames: n,
                tracks,
                timings: StageTimings {
                    frames: n as u64,
                    detect: std::time::Duration::from_micros(1500),
                    ..Default::default()
                },
                motion_failures: 0,
                motion_summary: None,
                warps: vec![Warp::default(); n as usize],
                raw_warps: vec![Warp::default(); n as usize],
                frame_stats: (1..=n)
                    .map(|frame| FrameStats {
                        frame,
                        detect_ms: 0.25,
                        detections: 1,
                        ..Default::default()
                    })
                    .collect(),
                locate: None,
                segments: None,
                masks: Vec::new(),
                times: Vec::new(),
                time_origin_ns: None,
            })
        }
    }

    fn job<'a>(r: &'a AblationResult, config: &str) -> &'a JobResult {
        r.jobs.iter().find(|j| j.config == config).unwrap()
    }

    #[test]
    fn resume_reuses_intact_jobs_and_redoes_truncated_or_changed_ones() {
        let dir = tmp("resume");
        let seq = sequence(&dir);
        let a = config(&dir, "a.toml", "name = \"a\"\n");
        let b = config(&dir, "b.toml", "name = \"b\"\n");
        let mut plan = AblationPlan {
            configs: vec![a.clone(), b.clone()],
            sequences: vec![seq],
            out: dir.join("out"),
            ..Default::default()
        };
        let calls = AtomicUsize::new(0);
        let first = run_ablation_with(&plan, &runner(&calls)).unwrap();
        assert_eq!(
            calls.load(Ordering::SeqCst),
            2,
            "{:?}",
            first.jobs.iter().map(|j| &j.status).collect::<Vec<_>>()
        );
        for j in &first.jobs {
            assert_eq!(
                j.status,
                JobStatus::Done,
                "{}: {:?}",
                j.config,
                first.configs[0].config
            );
            assert!(manifest_path(&j.results_path).is_file());
            assert!(j.eval.as_ref().unwrap().scores.hota > 90.0);
        }

        // Everything intact: both reused, with their timings and per-frame rows from the manifest.
        plan.resume = true;
        calls.store(0, Ordering::SeqCst);
        let again = run_ablation_with(&plan, &runner(&calls)).unwrap();
        assert_eq!(calls.load(Ordering::SeqCst), 0);
        for j in &again.jobs {
            assert_eq!(j.status, JobStatus::Reused, "{}", j.config);
            assert_eq!(j.redo_reason, None);
            assert_eq!(j.frames, FRAMES);
            assert_eq!(j.frame_stats.len(), FRAMES as usize);
            assert_eq!(j.timings, job(&first, &j.config).timings);
            assert!(j.eval.as_ref().unwrap().scores.hota > 90.0);
        }
        #[cfg(feature = "plots")]
        {
            crate::report::write_report(&again, &plan.out).unwrap();
            let timing = std::fs::read_to_string(plan.out.join("timing.csv")).unwrap();
            assert!(
                timing.contains("\na,tiny,6,") && timing.contains("\nb,tiny,6,"),
                "{timing}"
            );
            let frames = std::fs::read_to_string(plan.out.join("frames.csv")).unwrap();
            assert_eq!(frames.lines().count(), 1 + 2 * FRAMES as usize, "{frames}");
            let md = std::fs::read_to_string(plan.out.join("report.md")).unwrap();
            assert!(md.contains("| a | 6 |") && md.contains("| b | 6 |"), "{md}");
        }

        // a's results truncated (half a disk-full write), b's config edited: both run again.
        let ra = job(&first, "a").results_path.clone();
        let text = std::fs::read_to_string(&ra).unwrap();
        std::fs::write(&ra, &text[..text.len() / 2]).unwrap();
        config(&dir, "b.toml", "name = \"b\"\ndescription = \"changed\"\n");
        calls.store(0, Ordering::SeqCst);
        let redo = run_ablation_with(&plan, &runner(&calls)).unwrap();
        assert_eq!(calls.load(Ordering::SeqCst), 2);
        let ja = job(&redo, "a");
        assert_eq!(ja.status, JobStatus::Done);
        assert!(
            ja.redo_reason.as_deref().unwrap().contains("incomplete"),
            "{:?}",
            ja.redo_reason
        );
        assert_eq!(std::fs::read_to_string(&ra).unwrap(), text);
        let jb = job(&redo, "b");
        assert_eq!(jb.status, JobStatus::Done);
        assert!(
            jb.redo_reason
                .as_deref()
                .unwrap()
                .contains("config changed"),
            "{:?}",
            jb.redo_reason
        );

        // A zero-byte result without a manifest (an old run's disk-full leftover) is not reused.
        std::fs::write(&ra, "").unwrap();
        std::fs::remove_file(manifest_path(&ra)).unwrap();
        calls.store(0, Ordering::SeqCst);
        let redo = run_ablation_with(&plan, &runner(&calls)).unwrap();
        assert_eq!(calls.load(Ordering::SeqCst), 1);
        assert_eq!(job(&redo, "a").status, JobStatus::Done);
        assert_eq!(job(&redo, "b").status, JobStatus::Reused);
        assert!(job(&redo, "a").eval.as_ref().unwrap().scores.hota > 90.0);

        // The same result under another frame-rate override is not reused either.
        plan.frame_rate = Some(15.0);
        calls.store(0, Ordering::SeqCst);
        run_ablation_with(&plan, &runner(&calls)).unwrap();
        assert_eq!(calls.load(Ordering::SeqCst), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn embedded_configs_run_with_their_base_chains() {
        const FILES: EmbeddedConfigs = &[
            (
                "main.toml",
                "name = \"main\"\n[detector]\nkind = \"motfile\"\npath = \"d.txt\"\n\
                 [associator]\nkind = \"byte\"\n",
            ),
            ("sub/v.toml", "base = \"../main.toml\"\nname = \"v\"\n"),
            ("sub/bad.toml", "base = \"../gone.toml\"\n"),
        ];
        let dir = tmp("embedded");
        let seq = sequence(&dir);
        let plan = AblationPlan {
            configs: vec!["sub/v.toml".into(), "sub/bad.toml".into()],
            sequences: vec![seq],
            out: dir.join("out"),
            embedded: Some(FILES),
            ..Default::default()
        };
        let calls = AtomicUsize::new(0);
        let r = run_ablation_with(&plan, &runner(&calls)).unwrap();
        assert_eq!(calls.load(Ordering::SeqCst), 1);
        assert_eq!(r.configs[0].name, "v");
        let c = r.configs[0].config.as_ref().unwrap();
        assert_eq!(c.source, "<embedded sub/v.toml>");
        assert_eq!(c.detector["path"].as_str(), Some("d.txt"));
        assert_eq!(r.jobs[0].status, JobStatus::Done);
        assert!(r.jobs[0].eval.as_ref().unwrap().scores.hota > 90.0);
        match &r.jobs[1].status {
            JobStatus::Failed(e) => assert!(e.contains("<embedded gone.toml>"), "{e}"),
            other => panic!("{other:?}"),
        }
        assert_ne!(
            crate::manifest::embedded_digest(FILES, "sub/v.toml"),
            crate::manifest::embedded_digest(FILES, "main.toml")
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn config_names_that_are_not_plain_file_names_are_refused() {
        let dir = tmp("names");
        let seq = sequence(&dir);
        let up = config(&dir, "up.toml", "name = \"../../x\"\n");
        let abs = config(&dir, "abs.toml", "name = \"/tmp/rotrack-abs\"\n");
        let hidden = config(&dir, "hidden.toml", "name = \".x\"\n");
        let ok = config(&dir, "ok.toml", "name = \"ok-1_v2.0\"\n");
        let plan = AblationPlan {
            configs: vec![up.clone(), abs.clone(), hidden.clone(), ok],
            sequences: vec![seq],
            out: dir.join("sub").join("out"),
            ..Default::default()
        };
        let calls = AtomicUsize::new(0);
        let r = run_ablation_with(&plan, &runner(&calls)).unwrap();
        assert_eq!(calls.load(Ordering::SeqCst), 1);
        for (c, file) in r.configs.iter().zip([&up, &abs, &hidden]) {
            let e = c.config.as_ref().unwrap_err();
            assert!(
                e.contains(&file.display().to_string()) && e.contains("not a plain file name"),
                "{e}"
            );
            assert!(is_plain_name(&c.name), "{}", c.name);
        }
        assert_eq!(r.configs[3].name, "ok-1_v2.0");
        assert_eq!(r.jobs[3].status, JobStatus::Done);
        for j in &r.jobs[..3] {
            assert!(matches!(j.status, JobStatus::Failed(_)));
        }
        assert!(!dir.join("x").exists() && !Path::new("/tmp/rotrack-abs").exists());
        assert!(!is_plain_name("") && !is_plain_name("a/b") && !is_plain_name("a b"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(feature = "plots")]
    #[test]
    fn a_failed_report_write_leaves_no_temporary_behind() {
        let dir = tmp("report");
        let seq = sequence(&dir);
        let a = config(&dir, "a.toml", "name = \"a\"");
        let plan = AblationPlan {
            configs: vec![a],
            sequences: vec![seq],
            out: dir.join("out"),
            ..Default::default()
        };
        let calls = AtomicUsize::new(0);
        let r = run_ablation_with(&plan, &runner(&calls)).unwrap();
        // `report.md` cannot be replaced (a non-empty folder holds its name).
        std::fs::create_dir_all(plan.out.join("report.md").join("x")).unwrap();
        let e = crate::report::write_report(&r, &plan.out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("report.md"), "{e}");
        let left: Vec<String> = std::fs::read_dir(&plan.out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect();
        assert!(left.is_empty(), "{left:?}");
        assert!(plan.out.join("metrics.csv").is_file() && plan.out.join("metrics.png").is_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
