//! Where a command's time goes: each stage's wall seconds, CPU seconds and peak memory, as the
//! run's `--json` (`profile`) and `extract`'s `profile.json` record them
//! (`schemas/profile.schema.json`).
//!
//! A command runs inside [`record`], which gives the thread a [`Recorder`]; the pipeline wraps
//! its steps in [`stage`] (work on that thread, its rayon workers included) and, on a helper
//! thread that runs beside the stages (frames decoded ahead), in [`Recorder::alongside`].
//!
//! - A stage's wall time is its own: a stage begun inside another pauses the outer one, so the
//!   stages of a thread add up to the time it spent in them.
//! - CPU time is the process's (every thread) less what work alongside spent meanwhile, which
//!   is measured by its own thread's clock: so the decoding's CPU is not counted twice.
//! - A stage's peak memory is the most the process had allocated while it ran, counted by
//!   [`Counting`], the allocator `main.rs` installs (0 in a program that installs another).
//!   The run's own figures add the resident high-water mark, as `time -v` reports it.
//! - Work alongside has no peak of its own, and its wall time is the time its thread spent on it,
//!   which overlaps the stages'.
//!
//! Clips of a batch running together share the process: their CPU and memory figures are the
//! process's, not the clip's alone.

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::Serialize;

/// One stage's figures, summed over every time it ran.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageTime {
    pub stage: &'static str,
    pub wall_s: f64,
    pub cpu_s: f64,
    /// The most memory allocated while it ran, MiB (none for work alongside).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_heap_mib: Option<f64>,
    /// Work on a thread of its own beside the stages (its wall time overlaps theirs).
    pub alongside: bool,
}

/// The figures of a whole run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Profile {
    pub wall_s: f64,
    pub cpu_s: f64,
    /// The most memory allocated at once, MiB.
    pub peak_heap_mib: f64,
    /// The process's resident high-water mark, MiB (Linux's `VmHWM`).
    pub peak_resident_mib: f64,
    pub stages: Vec<StageTime>,
}

/// What a recorder has gathered so far.
#[derive(Debug)]
struct Record {
    started: Instant,
    cpu_at_start: f64,
    stages: Vec<StageTime>,
}

impl Record {
    fn add(&mut self, stage: &'static str, wall_s: f64, cpu_s: f64, peak_heap_mib: Option<f64>, alongside: bool) {
        match self.stages.iter_mut().find(|s| s.stage == stage && s.alongside == alongside) {
            Some(s) => {
                s.wall_s += wall_s;
                s.cpu_s += cpu_s;
                s.peak_heap_mib = max_option(s.peak_heap_mib, peak_heap_mib);
            }
            None => self.stages.push(StageTime { stage, wall_s, cpu_s, peak_heap_mib, alongside }),
        }
    }
}

fn max_option(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.max(b)),
        (a, b) => a.or(b),
    }
}

/// A handle on a run's record, to pass to threads that work beside it; a disabled one (outside
/// [`record`]) records nothing.
#[derive(Debug, Clone, Default)]
pub struct Recorder(Option<Arc<Mutex<Record>>>);

impl Recorder {
    /// Runs `work` on this thread beside the recorder's stages, as `stage`: its wall time and
    /// this thread's CPU time are added to it.
    pub fn alongside<T>(&self, stage: &'static str, work: impl FnOnce() -> T) -> T {
        let Some(record) = &self.0 else { return work() };
        let (wall, cpu) = (Instant::now(), thread_cpu_s());
        let result = work();
        let cpu_s = (thread_cpu_s() - cpu).max(0.0);
        ALONGSIDE_CPU_NS.fetch_add((cpu_s * 1e9) as u64, Ordering::Relaxed);
        lock(record).add(stage, wall.elapsed().as_secs_f64(), cpu_s, None, true);
        result
    }

    /// The figures so far.
    pub fn snapshot(&self) -> Profile {
        let Some(record) = &self.0 else { return Profile::default() };
        let r = lock(record);
        Profile {
            wall_s: r.started.elapsed().as_secs_f64(),
            cpu_s: (process_cpu_s() - r.cpu_at_start).max(0.0),
            peak_heap_mib: process_peak_mib(),
            peak_resident_mib: status_mib("VmHWM"),
            stages: r.stages.iter().map(|s| StageTime { cpu_s: s.cpu_s.max(0.0), ..s.clone() }).collect(),
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// CPU time spent alongside, by every recorder: taken out of the stages' process CPU.
static ALONGSIDE_CPU_NS: AtomicU64 = AtomicU64::new(0);

/// The peak slots of the stages running now (any thread), and the process's peak, MiB of heap.
static PEAKS: Mutex<Peaks> = Mutex::new(Peaks { open: Vec::new(), next: 0, process: 0.0 });

struct Peaks {
    open: Vec<(u64, f64)>,
    next: u64,
    process: f64,
}

/// A stage open on this thread.
struct Open {
    record: Arc<Mutex<Record>>,
    stage: &'static str,
    wall: Instant,
    cpu: f64,
}

thread_local! {
    static CURRENT: RefCell<Recorder> = RefCell::new(Recorder::default());
    static OPEN: RefCell<Vec<Open>> = const { RefCell::new(Vec::new()) };
}

/// Runs `work` with a new recorder as this thread's; returns its result and the run's figures.
/// Its stages are added to the thread's recorder before it too, if any (a batch's clip run
/// inside the batch command).
pub fn record<T>(work: impl FnOnce() -> T) -> (T, Profile) {
    let record = Record { started: Instant::now(), cpu_at_start: process_cpu_s(), stages: Vec::new() };
    let recorder = Recorder(Some(Arc::new(Mutex::new(record))));
    let before = CURRENT.with(|c| c.replace(recorder.clone()));
    let result = work();
    let profile = recorder.snapshot();
    if let Some(outer) = &before.0 {
        let mut outer = lock(outer);
        for s in &profile.stages {
            outer.add(s.stage, s.wall_s, s.cpu_s, s.peak_heap_mib, s.alongside);
        }
    }
    CURRENT.with(|c| c.replace(before));
    (result, profile)
}

/// This thread's recorder (a disabled one outside [`record`]).
pub fn current() -> Recorder {
    CURRENT.with(|c| c.borrow().clone())
}

/// Runs `work` as the stage `stage` of this thread's recorder.
pub fn stage<T>(stage: &'static str, work: impl FnOnce() -> T) -> T {
    let _span = begin(stage);
    work()
}

/// Begins the stage `stage` of this thread's recorder, which ends when the span is dropped.
pub fn begin(stage: &'static str) -> Span {
    let recorder = current();
    let Some(record) = recorder.0 else { return Span(None, std::marker::PhantomData) };
    let slot = open_peak();
    OPEN.with(|o| {
        let mut open = o.borrow_mut();
        // The outer stage pauses where this one starts: one reading of the clocks for both.
        let (wall, cpu) = (Instant::now(), net_cpu_s());
        if let Some(outer) = open.last_mut() {
            close_span(outer, None, (wall, cpu));
        }
        open.push(Open { record, stage, wall, cpu });
    });
    Span(Some(slot), std::marker::PhantomData)
}

/// A stage running on this thread, until it is dropped (on the same thread: it is not `Send`).
#[must_use = "the stage ends when its span is dropped"]
pub struct Span(Option<u64>, std::marker::PhantomData<*const ()>);

impl Drop for Span {
    fn drop(&mut self) {
        let Some(slot) = self.0.take() else { return };
        let peak = close_peak(slot);
        OPEN.with(|o| {
            let mut open = o.borrow_mut();
            // The outer stage resumes where this one ends.
            let now = (Instant::now(), net_cpu_s());
            if let Some(mut this) = open.pop() {
                close_span(&mut this, Some(peak), now);
            }
            if let Some(outer) = open.last_mut() {
                (outer.wall, outer.cpu) = now;
            }
        });
    }
}

/// Adds `span`'s time from its (re)start to `now` (a wall instant and [`net_cpu_s`]) to the
/// record, and restarts it there.
fn close_span(span: &mut Open, peak: Option<f64>, (wall, cpu): (Instant, f64)) {
    // Unclamped: work alongside that began before the span and ended in it takes out a little
    // more than the span's share, which the next span of the stage gives back.
    let (wall_s, cpu_s) = (wall.duration_since(span.wall).as_secs_f64(), cpu - span.cpu);
    lock(&span.record).add(span.stage, wall_s, cpu_s, peak, false);
    (span.wall, span.cpu) = (wall, cpu);
}

/// The process's CPU seconds less those spent alongside.
fn net_cpu_s() -> f64 {
    process_cpu_s() - ALONGSIDE_CPU_NS.load(Ordering::Relaxed) as f64 * 1e-9
}

/// Opens a peak slot, starting from what is allocated now.
fn open_peak() -> u64 {
    let mut p = lock(&PEAKS);
    fold_locked(&mut p);
    let slot = p.next;
    p.next += 1;
    let now = HEAP_NOW.load(Ordering::Relaxed);
    p.open.push((slot, mib(now)));
    slot
}

/// Closes the peak slot `slot`: the most allocated while it was open.
fn close_peak(slot: u64) -> f64 {
    let mut p = lock(&PEAKS);
    fold_locked(&mut p);
    let at = p.open.iter().position(|(s, _)| *s == slot);
    at.map_or(0.0, |i| p.open.remove(i).1)
}

/// Takes the peak since the last fold into every open slot and the process's, and starts the
/// next from what is allocated now.
fn fold_locked(p: &mut Peaks) {
    let peak = mib(HEAP_PEAK.swap(HEAP_NOW.load(Ordering::Relaxed), Ordering::Relaxed));
    for (_, slot) in &mut p.open {
        *slot = slot.max(peak);
    }
    p.process = p.process.max(peak);
}

/// The most allocated at once so far, MiB.
fn process_peak_mib() -> f64 {
    let mut p = lock(&PEAKS);
    fold_locked(&mut p);
    p.process
}

fn mib(bytes: usize) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

/// A field of `/proc/self/status`, in kB, as MiB (0 where there is none).
fn status_mib(field: &str) -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let line = status.lines().find_map(|l| l.strip_prefix(field));
    let kb = line.and_then(|l| l.trim_start_matches(':').split_whitespace().next()?.parse::<f64>().ok());
    kb.unwrap_or(0.0) / 1024.0
}

/// Bytes allocated now, and the most since the last fold.
static HEAP_NOW: AtomicUsize = AtomicUsize::new(0);
static HEAP_PEAK: AtomicUsize = AtomicUsize::new(0);

/// The system's allocator, counting what is allocated for the profile's peaks: a program
/// installs it with `#[global_allocator]`.
pub struct Counting;

impl Counting {
    fn allocated(size: usize) {
        let now = HEAP_NOW.fetch_add(size, Ordering::Relaxed) + size;
        // Most allocations do not set a new peak: one load, and no write, for those.
        if now > HEAP_PEAK.load(Ordering::Relaxed) {
            HEAP_PEAK.fetch_max(now, Ordering::Relaxed);
        }
    }

    fn freed(size: usize) {
        HEAP_NOW.fetch_sub(size, Ordering::Relaxed);
    }
}

// SAFETY: every call is the system allocator's, with the same layout; the counting only
// reads the sizes.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        // SAFETY: the caller's contract, passed on.
        let p = unsafe { std::alloc::System.alloc(layout) };
        if !p.is_null() {
            Self::allocated(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: std::alloc::Layout) -> *mut u8 {
        // SAFETY: the caller's contract, passed on.
        let p = unsafe { std::alloc::System.alloc_zeroed(layout) };
        if !p.is_null() {
            Self::allocated(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: the caller's contract, passed on.
        unsafe { std::alloc::System.dealloc(ptr, layout) };
        Self::freed(layout.size());
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        // SAFETY: the caller's contract, passed on.
        let p = unsafe { std::alloc::System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            Self::freed(layout.size());
            Self::allocated(new_size);
        }
        p
    }
}

/// The process's user and system CPU seconds, every thread.
fn process_cpu_s() -> f64 {
    clock_s(libc::CLOCK_PROCESS_CPUTIME_ID)
}

/// This thread's CPU seconds.
fn thread_cpu_s() -> f64 {
    clock_s(libc::CLOCK_THREAD_CPUTIME_ID)
}

fn clock_s(clock: libc::clockid_t) -> f64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid timespec to write into; the clocks are POSIX's.
    let ok = unsafe { libc::clock_gettime(clock, &mut t) } == 0;
    if ok { t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9 } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spin(seconds: f64) {
        let t = Instant::now();
        let mut x = 0u64;
        while t.elapsed().as_secs_f64() < seconds {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
    }

    #[test]
    fn a_stage_inside_another_pauses_it_and_repeated_stages_add_up() {
        let ((), p) = record(|| {
            stage("outer", || {
                spin(0.02);
                stage("inner", || spin(0.05));
                spin(0.02);
            });
            stage("inner", || spin(0.05));
        });
        let by = |n: &str| p.stages.iter().find(|s| s.stage == n).unwrap().clone();
        let (outer, inner) = (by("outer"), by("inner"));
        assert_eq!(p.stages.len(), 2);
        assert!((0.035..0.07).contains(&outer.wall_s), "outer {}", outer.wall_s);
        assert!((0.09..0.14).contains(&inner.wall_s), "inner {}", inner.wall_s);
        assert!(p.peak_heap_mib >= outer.peak_heap_mib.unwrap() && p.peak_resident_mib > 0.0);
        assert!(p.wall_s >= outer.wall_s + inner.wall_s);
    }

    #[test]
    fn work_alongside_is_timed_by_its_own_thread() {
        let ((), p) = record(|| {
            let recorder = current();
            stage("main", || {
                std::thread::scope(|s| {
                    s.spawn(|| recorder.alongside("helper", || spin(0.1)));
                    spin(0.1);
                });
            });
        });
        let by = |n: &str| p.stages.iter().find(|s| s.stage == n).unwrap().clone();
        let (main, helper) = (by("main"), by("helper"));
        assert!(helper.alongside && !main.alongside && helper.peak_heap_mib.is_none());
        assert!((0.1..0.15).contains(&helper.wall_s), "{helper:?}");
        // Its own thread's clock: at most its wall time, whatever else the process runs.
        assert!(helper.cpu_s > 0.0 && helper.cpu_s <= helper.wall_s + 0.01, "{helper:?}");
    }

    #[test]
    fn memory_held_in_a_stage_is_its_peak_and_not_the_next_ones() {
        let ((), p) = record(|| {
            stage("large", || {
                let v = vec![1u8; 64 << 20];
                std::hint::black_box(&v);
            });
            // The stage after starts from what is allocated then, not from the peak before.
            stage("small", || spin(0.001));
        });
        let peak = |n: &str| p.stages.iter().find(|s| s.stage == n).unwrap().peak_heap_mib.unwrap();
        assert!(peak("large") >= 64.0 && p.peak_heap_mib >= peak("large"), "{p:?}");
        // Other tests of this process allocate meanwhile, but not a quarter of a gigabyte.
        assert!(peak("small") < peak("large") - 32.0, "{p:?}");
    }

    #[test]
    fn outside_a_record_nothing_is_kept() {
        assert_eq!(stage("alone", || 3), 3);
        assert_eq!(current().snapshot(), Profile::default());
    }
}
