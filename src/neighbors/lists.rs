//! Neighbour lists: each particle's neighbours recorded by one pass and read by the next.

/// Fluid neighbour lists, recorded by the density pass and read by the force pass: for slot
/// i, the slots j of its upper half shell (see [`crate::neighbors::for_each_strip`]) with
/// 0 < r_ij < support, in the order cell iteration visits them, so forces from lists are
/// bitwise equal to forces from cells; each pair is listed once. Fixed capacity `stride` per
/// particle; a particle with more neighbours is marked overflowed and iterates cells.
#[derive(Clone, Debug, Default)]
pub struct NeighborLists {
    /// Capacity per particle.
    pub stride: usize,
    /// `stride` slots per particle.
    pub slots: Vec<u32>,
    /// Neighbours recorded per particle, or `OVERFLOW`.
    pub counts: Vec<u16>,
}

/// `NeighborLists::counts` value of a particle whose neighbours did not fit.
pub const OVERFLOW: u16 = u16::MAX;

impl NeighborLists {
    /// Lists for `n` particles, `stride` neighbours each.
    pub fn resize(&mut self, n: usize, stride: usize) {
        self.stride = stride;
        self.slots.resize(n * stride, 0);
        self.counts.resize(n, 0);
    }

    /// The recorded neighbours of slot i (None when it overflowed).
    #[inline(always)]
    pub fn of(&self, i: usize) -> Option<&[u32]> {
        let c = self.counts[i];
        (c != OVERFLOW).then(|| &self.slots[i * self.stride..i * self.stride + c as usize])
    }
}
