//! The thread pools the batch, map and remap kernels run on: one per thread count, kept
//! alive between calls.

use std::sync::{Arc, Mutex, OnceLock};

/// The most threads a call may ask for: far past any machine's cores, well short of what
/// an OS lets one process start. The bindings refuse more; the core caps at it.
pub const MAX_THREADS: usize = 1024;
/// Thread pools kept alive at once. Building one costs more than undistorting thousands of
/// points, so pools are reused; past this many distinct sizes the least recently used is
/// dropped (its threads end), so no sequence of `threads=` values accumulates threads.
const MAX_POOLS: usize = 4;

/// A pool and its thread count.
type SizedPool = (usize, Arc<rayon::ThreadPool>);

/// Runs `f` on `threads` threads (0 = all cores, capped at [`MAX_THREADS`]).
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    if threads == 1 {
        return f();
    }
    let threads = threads.min(MAX_THREADS);
    // Most recently used last.
    static POOLS: OnceLock<Mutex<Vec<SizedPool>>> = OnceLock::new();
    let pool = {
        let mut pools = POOLS
            .get_or_init(Default::default)
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        let pool = match pools.iter().position(|(n, _)| *n == threads) {
            Some(i) => pools.remove(i).1,
            None => match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                Ok(p) => Arc::new(p),
                // The OS refused threads: run on the caller's thread rather than fail.
                Err(_) => {
                    drop(pools);
                    return f();
                }
            },
        };
        pools.push((threads, pool.clone()));
        if pools.len() > MAX_POOLS {
            pools.remove(0);
        }
        pool
    };
    pool.install(f)
}
