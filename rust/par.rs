//! Threads: how many workers a kernel may use, and the pools that run them.
//!
//! The thread count is a per-calling-thread setting ([`set_threads`]: 0 = every core, 1 = no pool at
//! all, today's single-threaded path), read by the binding layer when it releases the GIL: the kernel
//! then runs on the calling thread with that many workers available ([`run_with`]), and only its
//! data-parallel sections enter a rayon pool of that size ([`install`]). A kernel that stays
//! sequential (a small input) thus never hands its work to another thread: on a busy machine waking a
//! pool thread costs up to milliseconds. Kernels ask [`workers`] how many there are and take their
//! data-parallel path only past a size threshold; every data-parallel path splits its work so that
//! each item is computed exactly as the sequential loop computes it and results are put back in input
//! order, so the output does not depend on the thread count (tests compare 1 and N threads).
//!
//! A per-thread setting rather than a process-wide one, so that two trackers with different thread
//! counts in two Python threads do not change each other's (the kernel runs on the calling thread until
//! it enters the pool).

use std::cell::Cell;
use std::sync::{Arc, Mutex, OnceLock};

use rayon::{ThreadPool, ThreadPoolBuilder};

thread_local! {
    static THREADS: Cell<usize> = const { Cell::new(0) };
    /// The workers of the kernel running on this thread (1 outside [`run_with`]).
    static ACTIVE: Cell<usize> = const { Cell::new(1) };
}

/// Below this many items a kernel stays sequential even in a pool: the fork-join costs some
/// microseconds, more than a few thousand points take.
pub const MIN_PARALLEL: usize = 8192;

/// The most threads a pool is made with (more than any machine this runs on has cores).
const MAX_THREADS: usize = 256;

/// Sets the calling thread's thread count for later kernel calls (0: every core).
pub fn set_threads(n: usize) {
    THREADS.with(|t| t.set(n.min(MAX_THREADS)));
}

/// The calling thread's setting, as given (0: every core).
pub fn threads_setting() -> usize {
    THREADS.with(|t| t.get())
}

/// The number of threads a setting stands for on this machine.
pub fn resolve(n: usize) -> usize {
    if n == 0 {
        std::thread::available_parallelism().map_or(1, |c| c.get())
    } else {
        n.min(MAX_THREADS)
    }
}

/// The pools made so far, one per thread count, and the process that made them.
type Pools = Mutex<(u32, Vec<(usize, Arc<ThreadPool>)>)>;

fn pool(n: usize) -> Arc<ThreadPool> {
    static POOLS: OnceLock<Pools> = OnceLock::new();
    let pools = POOLS.get_or_init(|| Mutex::new((std::process::id(), Vec::new())));
    let mut guard = pools.lock().unwrap_or_else(|e| e.into_inner());
    let (pid, pools) = &mut *guard;
    if *pid != std::process::id() {
        // A forked child (Python's multiprocessing with fork) inherits the pools but not their
        // threads: a job sent to one would wait forever. Its pools are left alone (dropping one would
        // wait for threads that do not exist here) and new ones made.
        std::mem::forget(std::mem::take(pools));
        *pid = std::process::id();
    }
    if let Some((_, p)) = pools.iter().find(|(k, _)| *k == n) {
        return p.clone();
    }
    let p = Arc::new(
        ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("rptrack-{i}"))
            .build()
            .expect("cannot start the kernel threads"),
    );
    pools.push((n, p.clone()));
    p
}

/// Runs `f` on the calling thread with `n` workers available to its parallel sections (a setting:
/// 0 = every core).
pub fn run_with<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> T {
    struct Restore(usize);
    impl Drop for Restore {
        fn drop(&mut self) {
            ACTIVE.with(|a| a.set(self.0));
        }
    }
    let _restore = Restore(ACTIVE.with(|a| a.replace(resolve(n))));
    f()
}

/// Runs a data-parallel section in the pool of the running kernel's workers (directly when already
/// in a pool, or with one worker).
pub fn install<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    if rayon::current_thread_index().is_some() {
        return f();
    }
    match ACTIVE.with(|a| a.get()) {
        n if n > 1 => pool(n).install(f),
        _ => f(),
    }
}

/// Runs `f` with the calling thread's setting (see [`set_threads`]).
pub fn run<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    run_with(threads_setting(), f)
}

/// The workers of the running kernel (of the pool, inside one); 1 outside [`run_with`].
pub fn workers() -> usize {
    if rayon::current_thread_index().is_some() {
        rayon::current_num_threads()
    } else {
        ACTIVE.with(|a| a.get())
    }
}

/// Below this many points a streaming pass (a few operations per point read: the floor cut, crop
/// boxes, cell coordinates) stays sequential: it runs at memory speed, about 0.2 ms per 100k points,
/// and waking the workers costs as much on a busy machine (measured: the floor cut of a 79k-point frame
/// 0.25 ms alone, 0.7 ms split over two threads on a loaded 2-core machine).
pub const MIN_PARALLEL_STREAMING: usize = 1 << 19;

/// Whether a kernel over `n` items takes its parallel path.
pub fn parallel_for(n: usize) -> bool {
    n >= MIN_PARALLEL && workers() > 1
}

/// Whether a streaming pass over `n` points takes its parallel path (see [`MIN_PARALLEL_STREAMING`]).
pub fn parallel_streaming(n: usize) -> bool {
    n >= MIN_PARALLEL_STREAMING && workers() > 1
}

/// Contiguous ranges that split `0..n` into about `parts` pieces (at least one, each non-empty unless
/// `n` is 0), for work that is done per chunk and then concatenated in order.
pub fn chunks(n: usize, parts: usize) -> Vec<std::ops::Range<usize>> {
    let parts = parts.clamp(1, n.max(1));
    (0..parts)
        .map(|k| (k * n / parts)..((k + 1) * n / parts))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pools_and_settings() {
        assert_eq!(run_with(1, workers), 1);
        assert_eq!(run_with(3, workers), 3);
        assert_eq!(workers(), 1, "restored after the kernel");
        assert_eq!(run_with(3, || install(rayon::current_num_threads)), 3);
        assert!(run_with(3, || install(rayon::current_thread_index)).is_some());
        assert_eq!(run_with(1, || install(rayon::current_thread_index)), None);
        set_threads(2);
        assert_eq!(run(workers), 2);
        set_threads(1);
        assert_eq!(run(workers), 1);
        set_threads(0);
        assert_eq!(threads_setting(), 0);
        assert!(resolve(0) >= 1);
    }

    #[test]
    fn chunks_cover_the_range_in_order() {
        for (n, p) in [(0, 4), (1, 4), (10, 3), (100, 7), (5, 1)] {
            let c = chunks(n, p);
            assert_eq!(c.first().unwrap().start, 0);
            assert_eq!(c.last().unwrap().end, n);
            assert!(c.windows(2).all(|w| w[0].end == w[1].start));
        }
    }
}
