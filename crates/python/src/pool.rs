//! The one chokepoint of parallelism (docs/dataloader.md#chokepoint): every call runs inside a
//! process-local rayon pool, never rayon's global pool, which hangs forever in a forked child
//! once the parent started it.
//!
//! The pool is cached with the pid that built it; a call in another process (a forked child)
//! leaks the inherited pool (`mem::forget`: its threads do not exist there, and dropping it
//! could wait on them) and builds its own. `quiesce` drops the pool before a fork (registered by
//! the Python package with `os.register_at_fork(before=...)`), so the parent forks with no
//! worker threads and rebuilds on its next call (about 150 µs).

use std::sync::atomic::{AtomicU32, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, TryLockError};
use std::time::Duration;

struct Slot {
    pid: u32,
    threads: usize,
    pool: Arc<rayon::ThreadPool>,
}

static SLOT: Mutex<Option<Slot>> = Mutex::new(None);
/// The pid that imported the module (a different pid later = a forked child).
static MODULE_PID: AtomicU32 = AtomicU32::new(0);
/// `set_num_threads` (0 = unset).
static DEFAULT_THREADS: AtomicUsize = AtomicUsize::new(0);

/// Record the importing process.
pub fn note_module_pid() {
    MODULE_PID.store(std::process::id(), Ordering::Relaxed);
}

/// `set_num_threads`.
pub fn set_default_threads(n: Option<usize>) {
    DEFAULT_THREADS.store(n.unwrap_or(0), Ordering::Relaxed);
}

/// Threads of a call: the explicit count, else `set_num_threads`, else `RINGAUG_NUM_THREADS`,
/// else 1 in a forked child (a DataLoader worker: parallelism comes from the workers), else
/// every core.
pub fn resolve_threads(explicit: Option<usize>) -> usize {
    if let Some(n) = explicit.filter(|n| *n > 0) {
        return n;
    }
    let set = DEFAULT_THREADS.load(Ordering::Relaxed);
    if set > 0 {
        return set;
    }
    if let Some(n) = std::env::var("RINGAUG_NUM_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|n| *n > 0)
    {
        return n;
    }
    if MODULE_PID.load(Ordering::Relaxed) != std::process::id() {
        return 1;
    }
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn build(threads: usize) -> Arc<rayon::ThreadPool> {
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(threads).thread_name(|i| format!("ringaug-{i}")).build();
    // Building a pool fails only when the OS refuses threads; one thread is the fallback.
    Arc::new(pool.unwrap_or_else(|_| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .use_current_thread()
            .build()
            .unwrap_or_else(|e| panic!("no thread pool: {e}"))
    }))
}

/// The cached pool of this process with `threads` threads.
fn pool(threads: usize) -> Arc<rayon::ThreadPool> {
    let pid = std::process::id();
    // A mutex held by another thread when the process forked stays locked in the child: try for
    // a while, then run this call on a pool of its own.
    let mut guard = None;
    for _ in 0..200 {
        match SLOT.try_lock() {
            Ok(g) => {
                guard = Some(g);
                break;
            }
            Err(TryLockError::Poisoned(p)) => {
                guard = Some(p.into_inner());
                break;
            }
            Err(TryLockError::WouldBlock) => std::thread::sleep(Duration::from_micros(500)),
        }
    }
    let Some(mut slot) = guard else { return build(threads) };
    match slot.as_ref() {
        Some(s) if s.pid == pid && s.threads == threads => return Arc::clone(&s.pool),
        Some(s) if s.pid != pid => {
            // Inherited through fork: its threads are the parent's. Leak it.
            if let Some(old) = slot.take() {
                std::mem::forget(old);
            }
        }
        _ => {}
    }
    let p = build(threads);
    *slot = Some(Slot { pid, threads, pool: Arc::clone(&p) });
    p
}

/// Run `f` inside the process-local pool of `threads` threads.
pub fn with_pool<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    let p = pool(threads.max(1));
    let r = p.install(f);
    drop(p);
    r
}

/// Drop the cached pool (its threads exit; a later call builds a new one).
pub fn quiesce() {
    let taken = match SLOT.try_lock() {
        Ok(mut g) => g.take(),
        Err(TryLockError::Poisoned(p)) => p.into_inner().take(),
        Err(TryLockError::WouldBlock) => None,
    };
    if let Some(s) = taken {
        if s.pid == std::process::id() {
            drop(s);
        } else {
            std::mem::forget(s);
        }
    }
}

/// Start rayon's global pool (test hook): a forked child that touched it would hang.
pub fn touch_global_pool() -> usize {
    use rayon::prelude::*;
    (0..1000usize).into_par_iter().map(|i| i % 7).sum()
}
