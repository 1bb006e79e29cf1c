//! Asynchronous segmentation: the segmenter on its own worker thread, so that a frame's step never
//! waits for it (`[segmenter] run = "async"`).
//!
//! Each frame's requests go to the worker as one job (one segmenter call, so one image embedding
//! for every prompt of the frame). The queue of jobs not yet started is bounded (`queue`, in
//! frames); a newer request for a track supersedes its request in a queued job, and when the queue
//! is full the oldest queued job is dropped. Every request ends in exactly one [`LateMask`]: the
//! mask, the segmenter's failure (an error, or a panic caught on the worker), or `Dropped`.
//!
//! **Completion order.** By default a result is applied on the first frame stepped after it
//! arrives, which depends on the machine's timing. With `lag_frames = n` a result is applied on
//! exactly frame `k + n` for a request made on frame `k` (the step waits for it if it is late), and
//! nothing is superseded or dropped (a submit waits for room instead): runs are then reproducible,
//! which is how the tests pin the completion order.

use std::collections::{BTreeMap, VecDeque};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use rotrack_core::{
    BBox, DepthImage, Error, Frame, LateMask, Prompt, Result, SegmentOutcome, SegmentRequest,
    Segmenter, TrackOutput,
};

use crate::segment_stage::{SegmentStage, SegmentStats, Segmented};

/// When the segmenter runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Schedule {
    /// Inside the step of the frame that requests it (the step waits; the paper's description).
    #[default]
    Sync,
    /// On a worker thread; results are applied on later frames.
    Async {
        /// Jobs (frames of requests) queued and not yet started, at most.
        queue: usize,
        /// Apply each result exactly this many frames after its request (reproducible runs);
        /// `None`: on the first frame after it arrives.
        lag_frames: Option<u32>,
    },
}

/// The keys of `[segmenter]` that set the schedule (the pipeline's, not the segmenter's).
pub const SCHEDULE_KEYS: [&str; 3] = ["run", "queue", "lag_frames"];

impl Schedule {
    /// The schedule from a `[segmenter]` table, with its keys removed from it.
    pub fn take_from(table: &mut toml::Table, source: &str) -> Result<Self> {
        let kind = table
            .get("kind")
            .and_then(|k| k.as_str())
            .unwrap_or("")
            .to_string();
        let err = |key: &str, message: String| Error::Config {
            role: "segmenter".into(),
            kind: kind.clone(),
            source_name: source.to_string(),
            message: format!("`{key}`: {message}"),
        };
        let run = table.remove("run");
        let queue = table.remove("queue");
        let lag = table.remove("lag_frames");
        let int = |key: &str, v: &toml::Value, lo: i64, hi: i64| -> Result<i64> {
            match v.as_integer() {
                Some(n) if (lo..=hi).contains(&n) => Ok(n),
                _ => Err(err(
                    key,
                    format!("must be an integer in {lo}..={hi}, found {v}"),
                )),
            }
        };
        let run = match &run {
            None => "sync",
            Some(v) => v
                .as_str()
                .ok_or_else(|| err("run", format!("must be \"sync\" or \"async\", found {v}")))?,
        };
        match run {
            "sync" => {
                if let Some(key) = [("queue", &queue), ("lag_frames", &lag)]
                    .iter()
                    .find_map(|(k, v)| v.is_some().then_some(*k))
                {
                    return Err(err(
                        key,
                        format!(
                            "only applies with `run = \"async\"` (inherited from a base config? drop it with `unset = [\"segmenter.{key}\"]`)"
                        ),
                    ));
                }
                Ok(Schedule::Sync)
            }
            "async" => Ok(Schedule::Async {
                queue: match &queue {
                    Some(v) => int("queue", v, 1, 64)? as usize,
                    None => 2,
                },
                lag_frames: match &lag {
                    Some(v) => Some(int("lag_frames", v, 1, 10_000)? as u32),
                    None => None,
                },
            }),
            other => Err(err(
                "run",
                format!("must be \"sync\" or \"async\", found \"{other}\""),
            )),
        }
    }
}

/// One track of a job.
#[derive(Debug, Clone)]
pub struct JobTrack {
    /// The track.
    pub track_id: u64,
    /// Its box on the job's frame.
    pub bbox: BBox,
    /// The prompt.
    pub prompt: Prompt,
    /// The reading that triggered the request.
    pub reading_m: Option<f64>,
}

struct Job {
    frame: Frame,
    depth: Arc<DepthImage>,
    tracks: Vec<JobTrack>,
}

impl Job {
    fn ended(&self, t: &JobTrack, outcome: SegmentOutcome) -> LateMask {
        LateMask {
            track_id: t.track_id,
            frame: self.frame.index,
            bbox: t.bbox,
            depth: self.depth.clone(),
            reading_m: t.reading_m,
            background: t.prompt.background.clone(),
            outcome,
        }
    }
}

#[derive(Default)]
struct Queue {
    jobs: VecDeque<Job>,
    stop: bool,
}

struct Shared {
    queue: Mutex<Queue>,
    changed: Condvar,
}

/// The segmenter on its worker thread.
pub struct SegmentWorker {
    shared: Arc<Shared>,
    results: Receiver<Vec<LateMask>>,
    handle: Option<JoinHandle<()>>,
    queue_cap: usize,
    lag: Option<u32>,
    /// Requests per request frame whose result has not been received.
    outstanding: BTreeMap<u32, usize>,
    /// Results received and not yet due (with `lag_frames`), or dropped here.
    ready: Vec<LateMask>,
    stats: SegmentStats,
}

impl std::fmt::Debug for SegmentWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SegmentWorker")
            .field("queue_cap", &self.queue_cap)
            .field("lag", &self.lag)
            .field("stats", &self.stats)
            .finish()
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

fn work(mut segmenter: Box<dyn Segmenter>, shared: Arc<Shared>, out: Sender<Vec<LateMask>>) {
    loop {
        let job = {
            let mut q = shared.queue.lock().unwrap_or_else(|e| e.into_inner());
            loop {
                if q.stop {
                    return;
                }
                if let Some(job) = q.jobs.pop_front() {
                    break job;
                }
                q = shared.changed.wait(q).unwrap_or_else(|e| e.into_inner());
            }
        };
        shared.changed.notify_all();
        let prompts: Vec<Prompt> = job.tracks.iter().map(|t| t.prompt.clone()).collect();
        let result = catch_unwind(AssertUnwindSafe(|| segmenter.segment(&job.frame, &prompts)));
        let failed = |why: String| {
            job.tracks
                .iter()
                .map(|t| job.ended(t, SegmentOutcome::Failed(why.clone())))
                .collect::<Vec<_>>()
        };
        let batch = match result {
            Ok(Ok(masks)) if masks.len() == prompts.len() => job
                .tracks
                .iter()
                .zip(masks)
                .map(|(t, m)| job.ended(t, SegmentOutcome::Mask(m)))
                .collect(),
            Ok(Ok(masks)) => failed(format!(
                "segmenter returned {} masks for {} prompts",
                masks.len(),
                prompts.len()
            )),
            Ok(Err(e)) => failed(e.to_string()),
            Err(p) => failed(format!("segmenter panicked: {}", panic_message(p.as_ref()))),
        };
        if out.send(batch).is_err() {
            return;
        }
    }
}

impl SegmentWorker {
    /// Starts the worker thread with `segmenter`.
    pub fn start(segmenter: Box<dyn Segmenter>, queue: usize, lag: Option<u32>) -> Result<Self> {
        let shared = Arc::new(Shared {
            queue: Mutex::new(Queue::default()),
            changed: Condvar::new(),
        });
        let (tx, rx) = channel();
        let s = shared.clone();
        let handle = std::thread::Builder::new()
            .name("rotrack-segment".into())
            .spawn(move || work(segmenter, s, tx))
            .map_err(|e| Error::component("segmenter", format!("cannot start its worker: {e}")))?;
        Ok(SegmentWorker {
            shared,
            results: rx,
            handle: Some(handle),
            queue_cap: queue.max(1),
            lag,
            outstanding: BTreeMap::new(),
            ready: Vec::new(),
            stats: SegmentStats::default(),
        })
    }

    /// Sends one frame's requests to the worker (nothing when `tracks` is empty).
    pub fn submit(&mut self, frame: &Frame, tracks: Vec<JobTrack>) -> Result<()> {
        if tracks.is_empty() {
            return Ok(());
        }
        let depth = frame.depth.clone().ok_or_else(|| {
            Error::frame(
                frame.index,
                "asynchronous segmentation needs the frame's depth image",
            )
        })?;
        self.stats.requested += tracks.len() as u64;
        *self.outstanding.entry(frame.index).or_default() += tracks.len();
        let job = Job {
            frame: frame.clone(),
            depth,
            tracks,
        };
        let shared = self.shared.clone();
        let mut q = shared.queue.lock().unwrap_or_else(|e| e.into_inner());
        let mut dropped = Vec::new();
        if self.lag.is_some() {
            // Reproducible: never drop; wait for room.
            while q.jobs.len() >= self.queue_cap {
                q = shared.changed.wait(q).unwrap_or_else(|e| e.into_inner());
            }
        } else {
            // A newer request for a track supersedes its queued one.
            for old in q.jobs.iter_mut() {
                let (keep, gone): (Vec<JobTrack>, Vec<JobTrack>) = std::mem::take(&mut old.tracks)
                    .into_iter()
                    .partition(|t| job.tracks.iter().all(|n| n.track_id != t.track_id));
                self.stats.superseded += gone.len() as u64;
                dropped.extend(gone.iter().map(|t| old.ended(t, SegmentOutcome::Dropped)));
                old.tracks = keep;
            }
            q.jobs.retain(|j| !j.tracks.is_empty());
            while q.jobs.len() >= self.queue_cap {
                let Some(old) = q.jobs.pop_front() else { break };
                self.stats.dropped += old.tracks.len() as u64;
                dropped.extend(
                    old.tracks
                        .iter()
                        .map(|t| old.ended(t, SegmentOutcome::Dropped)),
                );
            }
        }
        q.jobs.push_back(job);
        drop(q);
        shared.changed.notify_all();
        for l in dropped {
            self.count_in(&l);
            self.ready.push(l);
        }
        Ok(())
    }

    fn receive(&mut self, batch: Vec<LateMask>) {
        self.stats.calls += 1;
        for l in batch {
            self.count_in(&l);
            self.ready.push(l);
        }
    }

    fn count_in(&mut self, l: &LateMask) {
        if let Some(n) = self.outstanding.get_mut(&l.frame) {
            *n = n.saturating_sub(1);
            if *n == 0 {
                self.outstanding.remove(&l.frame);
            }
        }
    }

    /// The results to apply on frame `now`: everything that has arrived (by default), or exactly
    /// those of the requests made on frame `now - lag_frames` and before (waiting for them).
    pub fn collect(&mut self, now: u32) -> Result<Vec<LateMask>> {
        while let Ok(batch) = self.results.try_recv() {
            self.receive(batch);
        }
        let due = match self.lag {
            None => u32::MAX,
            Some(lag) => {
                let due = now.saturating_sub(lag);
                while self.outstanding.keys().next().is_some_and(|&f| f <= due) {
                    let batch = self.results.recv().map_err(|_| {
                        Error::component("segmenter", "the segmentation worker stopped")
                    })?;
                    self.receive(batch);
                }
                due
            }
        };
        let (out, keep): (Vec<LateMask>, Vec<LateMask>) = std::mem::take(&mut self.ready)
            .into_iter()
            .partition(|l| l.frame <= due);
        self.ready = keep;
        for l in &out {
            let lag = now.saturating_sub(l.frame);
            match l.outcome {
                SegmentOutcome::Mask(_) => self.stats.completed += 1,
                SegmentOutcome::Failed(_) => self.stats.failed += 1,
                SegmentOutcome::Dropped => continue,
            }
            self.stats.lag_frames_sum += lag as u64;
            self.stats.lag_frames_max = self.stats.lag_frames_max.max(lag);
        }
        Ok(out)
    }

    /// The fixed lag, when results are applied a fixed number of frames after their request.
    pub fn lag_frames(&self) -> Option<u32> {
        self.lag
    }

    /// Requests sent and not yet received back.
    pub fn in_flight(&self) -> usize {
        self.outstanding.values().sum()
    }

    /// Counts so far.
    pub fn stats(&self) -> SegmentStats {
        self.stats
    }
}

/// Stage 11 on the worker: first the results that came back for earlier frames, then this frame's
/// requests as one job, except those of tracks whose result just came back (not asked again on
/// this frame).
impl SegmentStage for SegmentWorker {
    fn segment(
        &mut self,
        frame: &Frame,
        tracks: &[TrackOutput],
        requests: Vec<SegmentRequest>,
    ) -> Result<Segmented> {
        let late = self.collect(frame.index)?;
        let answered = |id: u64| {
            late.iter()
                .any(|l| l.track_id == id && l.outcome != SegmentOutcome::Dropped)
        };
        let mut sent = Vec::with_capacity(requests.len());
        let mut jobs = Vec::with_capacity(requests.len());
        for r in requests {
            let Some(t) = tracks.get(r.track) else {
                return Err(Error::frame(
                    frame.index,
                    format!(
                        "deferred request for track index {} of {}",
                        r.track,
                        tracks.len()
                    ),
                ));
            };
            if answered(t.id) {
                continue;
            }
            jobs.push(JobTrack {
                track_id: t.id,
                bbox: t.bbox,
                prompt: r.prompt.clone(),
                reading_m: r.reading_m,
            });
            sent.push(r);
        }
        self.submit(frame, jobs)?;
        Ok(Segmented::Later { late, sent })
    }

    fn stats(&self) -> Option<SegmentStats> {
        Some(self.stats)
    }

    fn lag_fixed(&self) -> bool {
        self.lag.is_some()
    }
}

impl Drop for SegmentWorker {
    fn drop(&mut self) {
        {
            let mut q = self.shared.queue.lock().unwrap_or_else(|e| e.into_inner());
            q.stop = true;
            q.jobs.clear();
        }
        self.shared.changed.notify_all();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

    use rotrack_core::Mask;

    use super::*;

    /// A segmenter that says when a call starts and waits for the test to let it finish; it
    /// panics on prompts whose box starts at x = 13 and fails on x = 17.
    struct Gated {
        started: SyncSender<(u32, usize)>,
        go: Receiver<()>,
    }

    impl Segmenter for Gated {
        fn segment(&mut self, frame: &Frame, prompts: &[Prompt]) -> Result<Vec<Mask>> {
            let _ = self.started.send((frame.index, prompts.len()));
            let _ = self.go.recv();
            let x1 = prompts[0].bbox.map_or(0.0, |b| b.x1);
            if x1 == 13.0 {
                panic!("gated segmenter told to panic");
            }
            if x1 == 17.0 {
                return Err(Error::component("gated", "told to fail"));
            }
            Ok(prompts
                .iter()
                .map(|_| Mask {
                    width: frame.width,
                    height: frame.height,
                    data: vec![1; (frame.width * frame.height) as usize],
                    score: 1.0,
                })
                .collect())
        }
        fn needs_color(&self) -> bool {
            false
        }
    }

    fn frame(index: u32) -> Frame {
        Frame {
            index,
            width: 4,
            height: 3,
            depth: Some(Arc::new(DepthImage {
                width: 4,
                height: 3,
                data: vec![1000; 12],
                scale_m: 0.001,
            })),
            ..Default::default()
        }
    }

    fn track(id: u64, x1: f64) -> JobTrack {
        let bbox = BBox {
            x1,
            y1: 0.0,
            x2: x1 + 2.0,
            y2: 2.0,
        };
        JobTrack {
            track_id: id,
            bbox,
            prompt: Prompt {
                bbox: Some(bbox),
                ..Default::default()
            },
            reading_m: Some(1.0),
        }
    }

    fn gated(
        queue: usize,
        lag: Option<u32>,
    ) -> (SegmentWorker, Receiver<(u32, usize)>, SyncSender<()>) {
        let (started_tx, started) = sync_channel(16);
        let (go, go_rx) = sync_channel(16);
        let seg = Gated {
            started: started_tx,
            go: go_rx,
        };
        (
            SegmentWorker::start(Box::new(seg), queue, lag).unwrap(),
            started,
            go,
        )
    }

    /// Collects until `n` results have come back (the worker is let run meanwhile).
    fn collect_n(w: &mut SegmentWorker, now: u32, n: usize) -> Vec<LateMask> {
        let mut out = Vec::new();
        for _ in 0..500 {
            out.extend(w.collect(now).unwrap());
            if out.len() >= n {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        out
    }

    #[test]
    fn a_newer_request_supersedes_a_queued_one_and_a_full_queue_drops_the_oldest() {
        let (mut w, started, go) = gated(1, None);
        // Frame 1 (two tracks, one call) starts and blocks on the gate.
        w.submit(&frame(1), vec![track(1, 0.0), track(2, 1.0)])
            .unwrap();
        assert_eq!(
            started.recv().unwrap(),
            (1, 2),
            "one call for both prompts of a frame"
        );
        // Frame 2 queues track 1 again; frame 3's request for track 1 supersedes it.
        w.submit(&frame(2), vec![track(1, 0.0)]).unwrap();
        w.submit(&frame(3), vec![track(1, 0.0)]).unwrap();
        // Frame 4 for track 3: the queue (one job) is full, frame 3's job is dropped.
        w.submit(&frame(4), vec![track(3, 0.0)]).unwrap();
        let s = w.stats();
        assert_eq!((s.requested, s.superseded, s.dropped), (5, 1, 1));
        for _ in 0..2 {
            go.send(()).unwrap();
        }
        let got = collect_n(&mut w, 5, 5);
        let ended = |f: u32, id: u64| {
            got.iter()
                .filter(|l| l.frame == f && l.track_id == id)
                .map(|l| match l.outcome {
                    SegmentOutcome::Mask(_) => "mask",
                    SegmentOutcome::Failed(_) => "failed",
                    SegmentOutcome::Dropped => "dropped",
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(ended(1, 1), ["mask"]);
        assert_eq!(ended(1, 2), ["mask"]);
        assert_eq!(ended(2, 1), ["dropped"]);
        assert_eq!(ended(3, 1), ["dropped"]);
        assert_eq!(ended(4, 3), ["mask"]);
        assert_eq!(started.recv().unwrap(), (4, 1));
        assert_eq!(w.in_flight(), 0);
        let s = w.stats();
        assert_eq!((s.completed, s.calls), (3, 2));
        assert_eq!(s.lag_frames_max, 4);
    }

    #[test]
    fn a_panic_or_error_on_the_worker_is_a_failed_request_and_the_worker_goes_on() {
        let (mut w, _started, go) = gated(4, None);
        w.submit(&frame(1), vec![track(1, 13.0)]).unwrap();
        w.submit(&frame(2), vec![track(2, 17.0)]).unwrap();
        w.submit(&frame(3), vec![track(3, 0.0)]).unwrap();
        for _ in 0..3 {
            go.send(()).unwrap();
        }
        let got = collect_n(&mut w, 3, 3);
        let why = |id: u64| match &got.iter().find(|l| l.track_id == id).unwrap().outcome {
            SegmentOutcome::Failed(m) => m.clone(),
            SegmentOutcome::Mask(_) => "mask".into(),
            SegmentOutcome::Dropped => "dropped".into(),
        };
        assert!(
            why(1).contains("panicked") && why(1).contains("told to panic"),
            "{}",
            why(1)
        );
        assert!(why(2).contains("told to fail"), "{}", why(2));
        assert_eq!(why(3), "mask");
        assert_eq!((w.stats().failed, w.stats().completed), (2, 1));
    }

    #[test]
    fn with_a_fixed_lag_results_come_on_exactly_that_frame() {
        let (mut w, _started, go) = gated(1, Some(2));
        for _ in 0..8 {
            go.send(()).unwrap();
        }
        w.submit(&frame(1), vec![track(1, 0.0)]).unwrap();
        w.submit(&frame(2), vec![track(1, 0.0)]).unwrap();
        // Nothing is superseded or dropped with a fixed lag.
        assert_eq!((w.stats().superseded, w.stats().dropped), (0, 0));
        assert!(w.collect(2).unwrap().is_empty());
        let at3 = w.collect(3).unwrap();
        assert_eq!(at3.iter().map(|l| l.frame).collect::<Vec<_>>(), [1]);
        let at4 = w.collect(4).unwrap();
        assert_eq!(at4.iter().map(|l| l.frame).collect::<Vec<_>>(), [2]);
        assert_eq!(w.stats().lag_frames_max, 2);
    }

    #[test]
    fn schedule_keys_are_checked_and_removed() {
        let t = |s: &str| -> toml::Table { toml::from_str(s).unwrap() };
        let mut a = t("kind = \"depth\"\nrun = \"async\"\nqueue = 3\nlag_frames = 5");
        assert_eq!(
            Schedule::take_from(&mut a, "x.toml").unwrap(),
            Schedule::Async {
                queue: 3,
                lag_frames: Some(5)
            }
        );
        assert_eq!(a, t("kind = \"depth\""));
        let mut s = t("kind = \"depth\"");
        assert_eq!(
            Schedule::take_from(&mut s, "x.toml").unwrap(),
            Schedule::Sync
        );
        for (text, needle) in [
            ("run = \"later\"", "`run`"),
            ("run = 3", "`run`"),
            ("run = \"async\"\nqueue = 0", "`queue`"),
            ("run = \"async\"\nlag_frames = -1", "`lag_frames`"),
            ("queue = 2", "only applies"),
        ] {
            let mut tb = t(&format!("kind = \"depth\"\n{text}"));
            let e = Schedule::take_from(&mut tb, "x.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle) && e.contains("x.toml"), "{text}: {e}");
        }
    }

    /// Thousands of mutated schedule tables: each is taken or refused with an error naming a key,
    /// never a panic.
    #[test]
    fn mutated_schedule_keys_never_panic() {
        let values = [
            "\"sync\"",
            "\"async\"",
            "\"ASYNC\"",
            "\"\"",
            "0",
            "1",
            "-1",
            "2",
            "64",
            "65",
            "10000",
            "10001",
            "9223372036854775807",
            "-9223372036854775808",
            "1.5",
            "nan",
            "inf",
            "true",
            "[]",
            "{}",
            "\"2\"",
        ];
        let keys = ["run", "queue", "lag_frames"];
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let (mut taken, mut refused) = (0, 0);
        for _ in 0..3000 {
            let mut text = String::from("kind = \"depth\"\n");
            for key in keys {
                if next() % 3 != 0 {
                    let v = values[(next() % values.len() as u64) as usize];
                    text += &format!("{key} = {v}\n");
                }
            }
            let mut t: toml::Table = toml::from_str(&text).unwrap();
            match Schedule::take_from(&mut t, "m.toml") {
                Ok(_) => {
                    taken += 1;
                    assert!(keys.iter().all(|k| !t.contains_key(*k)), "{text}");
                }
                Err(e) => {
                    refused += 1;
                    let e = e.to_string();
                    assert!(
                        keys.iter().any(|k| e.contains(&format!("`{k}`"))),
                        "{text}: {e}"
                    );
                }
            }
        }
        assert!(
            taken > 100 && refused > 100,
            "{taken} taken, {refused} refused"
        );
    }
}
