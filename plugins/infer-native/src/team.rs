//! A fixed team of threads for the steps of a run, with a static split of the work: part `i` of
//! every step runs on thread `i`, so a thread reads the parts of a tensor it wrote itself (still in
//! its own cache), and the helpers spin between steps instead of sleeping (waking a sleeping
//! thread costs tens of microseconds here, a YOLOX run has over a hundred steps).
//!
//! Helpers spin while a run is open ([`Team::open`]) and for a short while after the last part,
//! then sleep on a condition variable until the next part or run.

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle helper spins before it sleeps, while a run is open and while it is closed.
const SPIN_OPEN: Duration = Duration::from_millis(5);
const SPIN_CLOSED: Duration = Duration::from_micros(200);

/// A borrowed job, its lifetime erased: valid while the submitting [`Team::run`] waits.
#[derive(Clone, Copy)]
struct Job {
    f: *const (dyn Fn(usize) + Sync),
}

struct Shared {
    /// Bumped once per submitted job.
    generation: AtomicUsize,
    job: UnsafeCell<Option<Job>>,
    /// Helpers done with the current job.
    done: AtomicUsize,
    panicked: AtomicBool,
    open: AtomicBool,
    stop: AtomicBool,
    sleeping: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
}

// SAFETY: `job` is written only by the submitting thread before it bumps `generation` (Release)
// and read by helpers after they observe the bump (Acquire); the submitter does not return
// before every helper reported done, so the closure it points to outlives every use.
unsafe impl Sync for Shared {}
// SAFETY: as above.
unsafe impl Send for Shared {}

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
            job: UnsafeCell::new(None),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            open: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            sleeping: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
        });
        let mut helpers = Vec::new();
        for part in 1..threads.max(1) {
            let s = shared.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("rotrack-native-{part}"))
                .spawn(move || helper(&s, part));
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

    /// Threads in the team, the caller included: the number of parts of every [`run`](Self::run).
    pub(crate) fn size(&self) -> usize {
        self.helpers.len() + 1
    }

    /// Marks a run as started: helpers spin between parts until the guard drops.
    pub(crate) fn open(&self) -> OpenRun<'_> {
        self.shared.open.store(true, Ordering::SeqCst);
        self.notify();
        OpenRun { team: self }
    }

    fn notify(&self) {
        if self.shared.sleeping.load(Ordering::SeqCst) > 0 {
            let _g = self.shared.lock.lock().unwrap_or_else(|e| e.into_inner());
            self.shared.wake.notify_all();
        }
    }

    /// Runs `f(part)` for every part `0..size()`, part `i` on thread `i` (0 is the caller), and
    /// returns when all are done. A panic in any part is raised again here, after all parts
    /// ended. A nested or concurrent call runs all parts on its own thread.
    pub(crate) fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        let n = self.size();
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
        // SAFETY: see `Shared`: no helper reads `job` until the generation below moves, and we
        // wait for every helper before `f` goes out of scope.
        unsafe {
            let erased: *const (dyn Fn(usize) + Sync) =
                std::mem::transmute::<&(dyn Fn(usize) + Sync), &'static (dyn Fn(usize) + Sync)>(f);
            *s.job.get() = Some(Job { f: erased });
        }
        s.done.store(0, Ordering::Relaxed);
        s.generation.fetch_add(1, Ordering::SeqCst);
        self.notify();
        let mine = catch_unwind(AssertUnwindSafe(|| f(0)));
        while s.done.load(Ordering::Acquire) < n - 1 {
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

/// While alive, the team's helpers spin between parts (see [`Team::open`]).
pub(crate) struct OpenRun<'a> {
    team: &'a Team,
}

impl OpenRun<'_> {
    /// The team.
    pub(crate) fn team(&self) -> &Team {
        self.team
    }
}

impl Drop for OpenRun<'_> {
    fn drop(&mut self) {
        self.team.shared.open.store(false, Ordering::SeqCst);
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

fn helper(s: &Shared, part: usize) {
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
            let limit = if s.open.load(Ordering::Relaxed) {
                SPIN_OPEN
            } else {
                SPIN_CLOSED
            };
            if since.elapsed() < limit {
                std::hint::spin_loop();
                continue;
            }
            let mut guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.sleeping.fetch_add(1, Ordering::SeqCst);
            while s.generation.load(Ordering::SeqCst) == seen
                && !s.stop.load(Ordering::SeqCst)
                && !s.open.load(Ordering::SeqCst)
            {
                guard = s.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
            }
            s.sleeping.fetch_sub(1, Ordering::SeqCst);
            drop(guard);
            since = Instant::now();
        }
        // SAFETY: the job was stored before the generation we observed (Acquire).
        let job = unsafe { *s.job.get() };
        if let Some(job) = job {
            // SAFETY: the submitter waits for our `done` before the closure goes away.
            let f = unsafe { &*job.f };
            if catch_unwind(AssertUnwindSafe(|| f(part))).is_err() {
                s.panicked.store(true, Ordering::SeqCst);
            }
        }
        s.done.fetch_add(1, Ordering::Release);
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
    fn every_part_runs_once_on_its_own_thread() {
        let team = Team::new(3).unwrap();
        let _open = team.open();
        for _ in 0..200 {
            let hits: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
            let names: Mutex<Vec<(usize, Option<String>)>> = Mutex::new(Vec::new());
            team.run(&|p| {
                hits[p].fetch_add(1, Ordering::SeqCst);
                names
                    .lock()
                    .unwrap()
                    .push((p, std::thread::current().name().map(String::from)));
            });
            assert!(hits.iter().all(|h| h.load(Ordering::SeqCst) == 1));
            for (p, name) in names.into_inner().unwrap() {
                if p > 0 {
                    assert_eq!(
                        name.as_deref(),
                        Some(format!("rotrack-native-{p}").as_str())
                    );
                }
            }
        }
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
        assert_eq!(finished.load(Ordering::SeqCst), 1);
        // Still usable afterwards, after the helpers slept.
        std::thread::sleep(Duration::from_millis(5));
        let count = AtomicUsize::new(0);
        team.run(&|_| {
            count.fetch_add(1, Ordering::SeqCst);
        });
        assert_eq!(count.load(Ordering::SeqCst), 2);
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
