//! A fixed team of threads for the steps of a run. Each step is cut into [`PARTS_PER_THREAD`]
//! parts per thread; thread `t` first takes its own parts (`t * K ..`), so it mostly reads the
//! parts of a tensor it wrote itself (still in its own cache), then takes whatever parts of the
//! others are still unclaimed, so a thread that the OS delays does not hold the step up. Helpers
//! spin between steps instead of sleeping (waking a sleeping thread costs tens of microseconds
//! here, a YOLOX run has over a hundred steps).
//!
//! Helpers spin while a run is open ([`Team::open`]), until a deadline set by [`Team::warm`] (a
//! caller that knows a run is coming), and for a short while after the last part; then they sleep
//! on a condition variable until the next part or run. Waking a sleeping thread can take
//! milliseconds on a virtual machine, so a caller warms the team before it prepares a run's input.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a helper spins after the last job of a run (or announcement) before it sleeps.
const SPIN_IDLE: Duration = Duration::from_micros(200);

/// Parts of every step per thread of the team.
pub(crate) const PARTS_PER_THREAD: usize = 2;

struct Shared {
    /// Bumped once per submitted job.
    generation: AtomicUsize,
    /// The current job: a pointer to the submitter's `&dyn Fn(usize)`, dereferenced only by a
    /// thread that claimed one of that job's parts (so while the submitter waits).
    job: AtomicPtr<()>,
    /// Per part: the generation of the last job that claimed it.
    claims: Vec<AtomicUsize>,
    /// Parts of the current job done.
    done: AtomicUsize,
    panicked: AtomicBool,
    stop: AtomicBool,
    sleeping: AtomicUsize,
    /// Helpers spin (do not sleep) until this many nanoseconds after `base`: `u64::MAX` while a
    /// run is open, a deadline after [`Team::warm`], 0 otherwise.
    warm_until: AtomicU64,
    base: Instant,
    lock: Mutex<()>,
    wake: Condvar,
}

impl Shared {
    fn now_ns(&self) -> u64 {
        self.base.elapsed().as_nanos() as u64
    }

    fn warm(&self) -> bool {
        self.now_ns() < self.warm_until.load(Ordering::SeqCst)
    }
}

/// The team: the calling thread plus `size() - 1` helpers.
pub(crate) struct Team {
    shared: Arc<Shared>,
    helpers: Vec<JoinHandle<()>>,
    busy: AtomicBool,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Team").field("size", &self.size()).finish()
    }
}

impl Team {
    /// A team of `threads` (at least 1; 1 spawns no helper).
    pub(crate) fn new(threads: usize) -> std::io::Result<Team> {
        let shared = Arc::new(Shared {
            generation: AtomicUsize::new(0),
            job: AtomicPtr::new(std::ptr::null_mut()),
            claims: (0..threads.max(1) * PARTS_PER_THREAD)
                .map(|_| AtomicUsize::new(0))
                .collect(),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            sleeping: AtomicUsize::new(0),
            warm_until: AtomicU64::new(0),
            base: Instant::now(),
            lock: Mutex::new(()),
            wake: Condvar::new(),
        });
        let mut helpers = Vec::new();
        for part in 1..threads.max(1) {
            let s = shared.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("rotrack-native-{part}"))
                .spawn(move || helper(&s, part, threads));
            match spawned {
                Ok(h) => helpers.push(h),
                Err(e) => {
                    let team = Team {
                        shared,
                        helpers,
                        busy: AtomicBool::new(false),
                    };
                    drop(team);
                    return Err(e);
                }
            }
        }
        Ok(Team {
            shared,
            helpers,
            busy: AtomicBool::new(false),
        })
    }

    /// Threads in the team, the caller included.
    pub(crate) fn size(&self) -> usize {
        self.helpers.len() + 1
    }

    /// The number of parts of every [`run`](Self::run).
    pub(crate) fn parts(&self) -> usize {
        if self.size() == 1 {
            1
        } else {
            self.size() * PARTS_PER_THREAD
        }
    }

    /// Marks a run as started: helpers spin between parts until the guard drops.
    pub(crate) fn open(&self) -> OpenRun<'_> {
        self.shared.warm_until.store(u64::MAX, Ordering::SeqCst);
        self.notify();
        OpenRun { team: self }
    }

    /// Keeps the helpers awake (spinning) for `ahead`, waking any that sleep: for a caller that
    /// will submit work soon.
    pub(crate) fn warm(&self, ahead: Duration) {
        if self.helpers.is_empty() {
            return;
        }
        let s = &*self.shared;
        let until = s.now_ns() + ahead.as_nanos() as u64;
        s.warm_until.fetch_max(until, Ordering::SeqCst);
        self.notify();
    }

    fn notify(&self) {
        if self.shared.sleeping.load(Ordering::SeqCst) > 0 {
            let _g = self.shared.lock.lock().unwrap_or_else(|e| e.into_inner());
            self.shared.wake.notify_all();
        }
    }

    /// Runs `f(part)` for every part `0..parts()`, thread `t` first on its own parts (see the
    /// module), and returns when all are done. A panic in any part is raised again here, after
    /// all parts ended. A nested or concurrent call runs all parts on its own thread.
    pub(crate) fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        let n = self.parts();
        if n == 1
            || self
                .busy
                .compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
                .is_err()
        {
            (0..n).for_each(f);
            return;
        }
        let s = &*self.shared;
        let holder: &(dyn Fn(usize) + Sync) = f;
        s.done.store(0, Ordering::Relaxed);
        s.job
            .store(&holder as *const _ as *mut (), Ordering::Release);
        let g = s.generation.fetch_add(1, Ordering::SeqCst) + 1;
        self.notify();
        let mine = catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: `holder` lives until this function returns, after every part.
            unsafe { work(s, 0, self.size(), g, &holder as *const _ as *const ()) }
        }));
        while s.done.load(Ordering::Acquire) < n {
            std::hint::spin_loop();
        }
        let theirs = s.panicked.swap(false, Ordering::SeqCst);
        self.busy.store(false, Ordering::Release);
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if theirs {
            panic!("a worker thread of the native engine panicked");
        }
    }
}

/// Claims part `p` for job generation `g`: true for exactly one caller per part and job. A thread
/// still looking at an older job cannot claim anything (every part of it was claimed already).
fn claim(s: &Shared, p: usize, g: usize) -> bool {
    let v = s.claims[p].load(Ordering::Acquire);
    v < g
        && s.claims[p]
            .compare_exchange(v, g, Ordering::AcqRel, Ordering::Acquire)
            .is_ok()
}

/// Thread `t`'s share of job `g`: its own parts, then the others' unclaimed ones from their ends.
///
/// # Safety
/// `job` must point to the `&dyn Fn(usize)` of job `g` whenever a part of `g` can be claimed.
unsafe fn work(s: &Shared, t: usize, threads: usize, g: usize, job: *const ()) {
    let k = PARTS_PER_THREAD;
    let run = |p: usize| {
        if claim(s, p, g) {
            // SAFETY: a part of job `g` was claimed, so its submitter is still waiting and `job`
            // is its closure (see the caller's contract).
            let f = unsafe { *(job as *const &(dyn Fn(usize) + Sync)) };
            if catch_unwind(AssertUnwindSafe(|| f(p))).is_err() {
                s.panicked.store(true, Ordering::SeqCst);
            }
            s.done.fetch_add(1, Ordering::Release);
        }
    };
    (t * k..(t + 1) * k).for_each(run);
    for u in (1..threads).map(|d| (t + d) % threads) {
        (u * k..(u + 1) * k).rev().for_each(run);
    }
}

/// While alive, the team's helpers spin between parts (see [`Team::open`]).
pub(crate) struct OpenRun<'a> {
    team: &'a Team,
}

impl Drop for OpenRun<'_> {
    fn drop(&mut self) {
        // The run is over, and so is any `warm` announcement of it.
        self.team.shared.warm_until.store(0, Ordering::SeqCst);
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        {
            let _g = self.shared.lock.lock().unwrap_or_else(|e| e.into_inner());
            self.shared.wake.notify_all();
        }
        for h in self.helpers.drain(..) {
            let _ = h.join();
        }
    }
}

fn helper(s: &Shared, part: usize, threads: usize) {
    let mut seen = 0usize;
    loop {
        // Wait for the next job: spin, then sleep.
        let mut since = Instant::now();
        let mut spins = 0u32;
        loop {
            let g = s.generation.load(Ordering::Acquire);
            if g != seen {
                seen = g;
                break;
            }
            if s.stop.load(Ordering::Acquire) {
                return;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(64) {
                std::hint::spin_loop();
                continue;
            }
            if s.warm() {
                // Awake on purpose: a run is open or announced.
                since = Instant::now();
            }
            if since.elapsed() < SPIN_IDLE {
                std::hint::spin_loop();
                continue;
            }
            let mut guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.sleeping.fetch_add(1, Ordering::SeqCst);
            while s.generation.load(Ordering::SeqCst) == seen
                && !s.stop.load(Ordering::SeqCst)
                && !s.warm()
            {
                guard = s.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
            }
            s.sleeping.fetch_sub(1, Ordering::SeqCst);
            drop(guard);
            since = Instant::now();
        }
        // The job stored with generation `seen` or a later one: a later one's parts cannot be
        // claimed under `seen` (see `claim`), so `work` calls nothing stale.
        let job = s.job.load(Ordering::Acquire) as *const ();
        // SAFETY: as just said.
        unsafe { work(s, part, threads, seen, job) };
    }
}

/// The `part`-th of `parts` contiguous ranges of `0..n`, boundaries rounded to multiples of
/// `align` (the last range takes the rest).
pub(crate) fn split(n: usize, parts: usize, part: usize, align: usize) -> std::ops::Range<usize> {
    let align = align.max(1);
    let cut = |i: usize| {
        if i >= parts {
            n
        } else {
            ((n * i / parts) / align * align).min(n)
        }
    };
    cut(part)..cut(part + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_part_runs_exactly_once() {
        let team = Team::new(3).unwrap();
        assert_eq!(team.parts(), 3 * PARTS_PER_THREAD);
        let _open = team.open();
        let mut helped = 0;
        for round in 0..300 {
            let hits: Vec<AtomicUsize> = (0..team.parts()).map(|_| AtomicUsize::new(0)).collect();
            let by_helper = AtomicUsize::new(0);
            team.run(&|p| {
                hits[p].fetch_add(1, Ordering::SeqCst);
                if std::thread::current()
                    .name()
                    .is_some_and(|n| n.starts_with("rotrack-native-"))
                {
                    by_helper.fetch_add(1, Ordering::SeqCst);
                }
                if round % 50 == 0 {
                    // A slow part: the others take over the remaining parts.
                    std::thread::sleep(Duration::from_millis(1));
                }
            });
            assert!(
                hits.iter().all(|h| h.load(Ordering::SeqCst) == 1),
                "round {round}"
            );
            helped += by_helper.load(Ordering::SeqCst);
        }
        assert!(helped > 0, "the helpers never ran a part");
    }

    #[test]
    fn a_panicking_part_is_raised_after_all_parts_end() {
        let team = Team::new(2).unwrap();
        let finished = AtomicUsize::new(0);
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.run(&|p| {
                if p == 1 {
                    panic!("boom");
                }
                finished.fetch_add(1, Ordering::SeqCst);
            })
        }));
        assert!(r.is_err());
        assert_eq!(finished.load(Ordering::SeqCst), team.parts() - 1);
        // Still usable afterwards, after the helpers slept.
        std::thread::sleep(Duration::from_millis(5));
        let count = AtomicUsize::new(0);
        team.run(&|_| {
            count.fetch_add(1, Ordering::SeqCst);
        });
        assert_eq!(count.load(Ordering::SeqCst), team.parts());
    }

    #[test]
    fn a_warmed_team_runs_and_sleeps_again() {
        let team = Team::new(2).unwrap();
        for _ in 0..3 {
            team.warm(Duration::from_millis(2));
            std::thread::sleep(Duration::from_millis(1));
            let count = AtomicUsize::new(0);
            {
                let _open = team.open();
                team.run(&|_| {
                    count.fetch_add(1, Ordering::SeqCst);
                });
            }
            assert_eq!(count.load(Ordering::SeqCst), team.parts());
            assert_eq!(team.shared.warm_until.load(Ordering::SeqCst), 0);
            // Long enough for the helper to go to sleep.
            std::thread::sleep(Duration::from_millis(3));
        }
    }

    #[test]
    fn split_covers_the_range_in_order() {
        for (n, parts, align) in [(10, 3, 1), (1000, 2, 64), (5, 4, 1), (3, 2, 64), (0, 2, 1)] {
            let mut at = 0;
            for p in 0..parts {
                let r = split(n, parts, p, align);
                assert_eq!(r.start, at);
                assert!(r.end >= r.start);
                at = r.end;
            }
            assert_eq!(at, n);
        }
    }
}
