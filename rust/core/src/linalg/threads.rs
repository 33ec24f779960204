//! How many threads a kernel may use.
//!
//! faer's global parallelism is the user's choice (`set_num_threads`). A
//! diagnosis of a small model makes tens of thousands of calls, each a
//! factorization and a few solves of well under a millisecond of work: there,
//! every fork-join hands a job to a pool thread and waits for it, which costs
//! more than the work it splits. [`sized`] runs such a call on the calling
//! thread alone, and a large one inside the pool, so that its many splits
//! are made from a worker and not handed over one by one.

use std::cell::Cell;

use faer::Par;

/// Entries of the factor `L` below which a call runs on one thread. Per CRE
/// evaluation on two cores, alternating, one thread and two inside the pool
/// were within 10 % of each other from 28k entries (the demo, 598 P1
/// unknowns) to 103k (1.4k P2); two threads were 1.15–1.2× faster at 433k
/// (3.7k P2) and 1.3× at 1.9M (9.3k P2). One thread leaves the other core to
/// a second worker.
pub const SEQUENTIAL_BELOW: usize = 50_000;

thread_local! {
    static SEQUENTIAL: Cell<bool> = const { Cell::new(false) };
}

/// The parallelism of the kernels on this thread: `Par::Seq` inside
/// [`sequential`], else faer's global choice.
pub fn parallelism() -> Par {
    if SEQUENTIAL.with(Cell::get) {
        Par::Seq
    } else {
        faer::get_global_parallelism()
    }
}

/// Whether the kernels on this thread may fork.
pub fn is_parallel() -> bool {
    parallelism().degree() > 1
}

/// Runs `f` with every kernel it calls on this thread alone.
pub fn sequential<R>(f: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            SEQUENTIAL.with(|s| s.set(self.0));
        }
    }
    let _restore = Restore(SEQUENTIAL.with(|s| s.replace(true)));
    f()
}

/// Runs `f`, whose work is about `work` factor entries: on this thread alone
/// below [`SEQUENTIAL_BELOW`], else inside the thread pool.
pub fn sized<R: Send>(work: usize, f: impl FnOnce() -> R + Send) -> R {
    if work < SEQUENTIAL_BELOW {
        sequential(f)
    } else {
        in_pool(f)
    }
}

/// Runs `f` on a worker of the thread pool when the kernels may fork (a
/// no-op when already on one), so that its splits are made from inside.
pub fn in_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if is_parallel() {
        rayon::scope(|_| f())
    } else {
        f()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequential_scope_is_restored() {
        let outer = parallelism().degree();
        let inner = sequential(|| (parallelism().degree(), sequential(is_parallel)));
        assert_eq!(inner, (1, false));
        assert_eq!(parallelism().degree(), outer);
    }

    #[test]
    fn sequential_scope_is_restored_after_a_panic() {
        let outer = parallelism().degree();
        let caught = std::panic::catch_unwind(|| sequential(|| panic!("inside")));
        assert!(caught.is_err());
        assert_eq!(parallelism().degree(), outer);
    }
}
