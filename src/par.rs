//! Parallel loops that stay on one thread in small worlds.
//!
//! A loop over particles hands rayon tasks of at least a chunk of them; in a world of a few
//! thousand particles even one chunk a second thread takes costs more in hand-over than it
//! saves (measured on the seed's dam break, 1,024 fluid particles: docs/performance.md), as
//! for the half-shell passes ([`SERIAL_LEN`]). Chunk sizes never change a result: every loop
//! either writes each item alone or sums in fixed chunks of its own.

use rayon::iter::{IndexedParallelIterator, MinLen};

/// Below this many points a half-shell pass runs its strips on the calling thread
/// ([`crate::neighbors::for_each_strip`]) and a parallel loop runs as one task: measured on
/// the seed's dam break (1,024 fluid particles, 2 threads), handing half of a colour, or a
/// chunk of a loop, to a second thread cost more than it saved (docs/performance.md).
pub const SERIAL_LEN: usize = 2048;

/// [`IndexedParallelIterator::with_min_len`], but one task of everything below
/// [`SERIAL_LEN`] items.
pub trait Chunked: IndexedParallelIterator + Sized {
    /// Tasks of at least `min` items, or a single task for fewer than [`SERIAL_LEN`].
    fn chunked(self, min: usize) -> MinLen<Self> {
        let n = self.len();
        self.with_min_len(if n < SERIAL_LEN { n.max(1) } else { min })
    }
}

impl<I: IndexedParallelIterator> Chunked for I {}
