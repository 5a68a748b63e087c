//! Verlet neighbour lists: each particle's half-shell neighbours within the support radius plus
//! a skin, built when the grid is rebuilt and read by every fluid pass until the next build.
//!
//! Verlet (1967), "Computer 'experiments' on classical fluids", Phys. Rev. 159: a list of the
//! pairs within `support + skin` holds every pair within `support` for as long as no particle has
//! moved more than half the skin since the list was built. The world rebuilds the grid and the
//! lists only then (docs/performance.md measures what that saves); in between, the particles keep
//! their slots, and the passes test the current distance of each listed pair.

use super::grid::{CellGrid, Strip};
use super::query::{count_within, for_each_neighbor_any, scan};
use super::strips::SERIAL_LEN;
use crate::real::{Real, Vector};

/// Half-shell neighbour lists in compressed rows: for slot i, the slots j of its upper half
/// shell (see [`crate::neighbors::for_each_strip`]) within the list radius at the build, in the
/// order cell iteration visits them. Each pair is listed once, from the side the half-shell
/// passes visit it from, so a pass over the lists writes where a pass over cells would.
#[derive(Clone, Debug, Default)]
pub struct NeighborLists {
    /// Row starts: slot i's neighbours are `slots[start[i]..start[i + 1]]` (n + 1 entries;
    /// `u32`, 4 bytes a point less than `usize`: lists of 2^32 - 1 pairs or more are not
    /// built, see [`NeighborLists::build`]).
    start: Vec<u32>,
    /// The neighbours, row after row.
    slots: Vec<u32>,
}

impl NeighborLists {
    /// The listed neighbours of slot i.
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.slots[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Calls `f(j, x_ij, r_ij^2)` for each listed neighbour j of slot i (at `xi`; positions
    /// `x`, the minimum image across `grid`'s periodic axes with `PERIODIC`, formed as the
    /// cell query forms it) now strictly within `radius_sq`, in list order.
    #[inline(always)]
    pub fn for_each_within<T: Real, const PERIODIC: bool>(
        &self,
        i: usize,
        xi: T::V,
        x: &[T::V],
        grid: &CellGrid<T>,
        radius_sq: T,
        mut f: impl FnMut(usize, T::V, T),
    ) {
        for &j in self.of(i) {
            let j = j as usize;
            let xij = if PERIODIC {
                grid.min_image_diff(xi, x[j])
            } else {
                xi - x[j]
            };
            let r2 = xij.length_squared();
            if r2 < radius_sq {
                f(j, xij, r2);
            }
        }
    }

    /// Number of points the lists are for.
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// Whether the lists hold no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total listed pairs.
    pub fn pairs(&self) -> usize {
        self.slots.len()
    }

    /// Builds the lists of the points `x` that `grid` was built from: for each slot, the slots
    /// of its upper half shell closer than `radius` (coincident points included). Counts each
    /// row, then fills it, strip by strip in parallel (a strip's rows are its own); the result
    /// does not depend on the thread count. Reuses the buffers: once they have held lists of
    /// this size, a build allocates nothing (the pairs' buffer keeps an eighth spare).
    /// Returns false, and leaves the lists empty, where they would hold `u32::MAX` pairs
    /// or more (about 300 million points at the usual 13 pairs each): the caller
    /// searches the cells instead, with the same results.
    #[must_use]
    pub fn build<T: Real>(&mut self, grid: &CellGrid<T>, x: &[T::V], radius: T) -> bool {
        if grid.is_periodic() {
            self.build_impl::<T, true>(grid, x, radius)
        } else {
            self.build_impl::<T, false>(grid, x, radius)
        }
    }

    fn build_impl<T: Real, const P: bool>(
        &mut self,
        grid: &CellGrid<T>,
        x: &[T::V],
        radius: T,
    ) -> bool {
        debug_assert_eq!(x.len(), grid.len());
        let r2 = radius * radius;
        self.fill(grid, &UpperRows::<T, P> { grid, x, r2 }, u32::MAX)
    }

    /// Builds, for each point of `grid` (positions `x`, the points it was built from), the
    /// points of another set (`other_x` in the grid `other`, cells at least `radius` wide)
    /// closer than `radius`, in the order a query of `other` visits them: a fluid particle's
    /// wall neighbours. Buffers reused, and false returned where the pairs reach `u32::MAX`, as
    /// in [`NeighborLists::build`].
    #[must_use]
    pub fn build_across<T: Real>(
        &mut self,
        grid: &CellGrid<T>,
        x: &[T::V],
        other: &CellGrid<T>,
        other_x: &[T::V],
        radius: T,
    ) -> bool {
        debug_assert_eq!(x.len(), grid.len());
        let r2 = radius * radius;
        self.fill(
            grid,
            &AcrossRows {
                x,
                other,
                other_x,
                r2,
            },
            u32::MAX,
        )
    }

    /// Counts each point's row (`row.count(i, cell)`), then fills the rows with the entries
    /// `row.each(i, cell, emit)` emits, strip by strip of `grid` in parallel. False, with the
    /// lists empty, where the rows hold `limit` entries or more (`u32::MAX`; less in the
    /// tests).
    fn fill<T: Real>(&mut self, grid: &CellGrid<T>, row: &impl Row, limit: u32) -> bool {
        let n = grid.len();
        self.start.resize(n + 1, 0);
        self.start[0] = 0;
        let serial = n < SERIAL_LEN;
        // counts, into start[1..]
        by_strips(
            grid.strips(),
            &mut self.start[1..],
            0,
            &|slot| slot,
            serial,
            &|strip, counts| {
                grid.for_each_cell(strip.rows, |cx, cy, slots| {
                    for i in slots {
                        counts[i - strip.start] = row.count(i, (cx, cy));
                    }
                })
            },
        );
        for i in 0..n {
            // a row's count saturates at u32::MAX: that, or a sum past it, is too many
            let sum = self.start[i + 1].checked_add(self.start[i]);
            let Some(s) = sum.filter(|&s| s < limit) else {
                self.start.clear();
                self.slots.clear();
                return false;
            };
            self.start[i + 1] = s;
        }
        let total = self.start[n] as usize;
        if total > self.slots.capacity() {
            self.slots
                .reserve_exact(total + total / 8 - self.slots.len());
        }
        self.slots.resize(total, 0);
        let start = &self.start;
        by_strips(
            grid.strips(),
            &mut self.slots[..],
            0,
            &|slot| start[slot] as usize,
            serial,
            &|strip, out| {
                let base = start[strip.start] as usize;
                grid.for_each_cell(strip.rows, |cx, cy, slots| {
                    for i in slots {
                        let mut k = start[i] as usize - base;
                        row.each(i, (cx, cy), |j| {
                            out[k] = j;
                            k += 1;
                        });
                    }
                })
            },
        );
        true
    }
}

/// The entries of each point's row of [`NeighborLists`], walked twice by its build (count,
/// then fill): a trait rather than a closure, so that each walk is compiled with its callback
/// inlined (a `dyn` callback cost an indirect call per listed pair).
trait Row: Sync {
    /// Calls `emit(j)` for each entry of point i's row (in cell `cell`), in order.
    fn each(&self, i: usize, cell: (usize, usize), emit: impl FnMut(u32));

    /// The number of entries of point i's row (saturating at `u32::MAX`): exactly as many as
    /// `each` emits, which the fill relies on.
    #[inline(always)]
    fn count(&self, i: usize, cell: (usize, usize)) -> u32 {
        let mut c = 0u32;
        self.each(i, cell, |_| c = c.saturating_add(1));
        c
    }
}

/// A point's upper half shell within the lists' radius (squared: `r2`), coincident points
/// included.
struct UpperRows<'a, T: Real, const P: bool> {
    grid: &'a CellGrid<T>,
    x: &'a [T::V],
    r2: T,
}

impl<T: Real, const P: bool> Row for UpperRows<'_, T, P> {
    #[inline(always)]
    fn each(&self, i: usize, cell: (usize, usize), mut emit: impl FnMut(u32)) {
        let (x, r2) = (self.x, self.r2);
        self.grid
            .for_each_upper_range::<P>(x[i], cell, i, |s, e, image| {
                scan::<T>(&x[s..e], image, r2, |k| emit((s + k) as u32))
            });
    }

    #[inline(always)]
    fn count(&self, i: usize, cell: (usize, usize)) -> u32 {
        let (x, r2) = (self.x, self.r2);
        let mut c = 0u32;
        self.grid
            .for_each_upper_range::<P>(x[i], cell, i, |s, e, image| {
                c = c.saturating_add(count_within(&x[s..e], image, r2))
            });
        c
    }
}

/// A point's neighbours in another set within the lists' radius.
struct AcrossRows<'a, T: Real> {
    x: &'a [T::V],
    other: &'a CellGrid<T>,
    other_x: &'a [T::V],
    r2: T,
}

impl<T: Real> Row for AcrossRows<'_, T> {
    #[inline(always)]
    fn each(&self, i: usize, _: (usize, usize), mut emit: impl FnMut(u32)) {
        let xi = self.x[i];
        if self.other.block_has_points(xi) {
            for_each_neighbor_any(self.other, self.other_x, xi, self.r2, |k, _, _| {
                emit(k as u32)
            });
        }
    }
}

/// Runs `f(strip, part)` for every strip, in parallel (or in turn with `serial`), `part` the
/// piece of `out` from `cut(strip.start)` to the next strip's cut (`out` begins at `base`).
/// Strips tile the slots in order, so the pieces are disjoint. Allocates nothing.
fn by_strips<X: Send>(
    strips: &[Strip],
    out: &mut [X],
    base: usize,
    cut: &(impl Fn(usize) -> usize + Sync),
    serial: bool,
    f: &(impl Fn(&Strip, &mut [X]) + Sync),
) {
    match strips {
        [] => {}
        [s] => f(s, out),
        _ => {
            let mid = strips.len() / 2;
            let at = cut(strips[mid].start);
            let (l, r) = out.split_at_mut(at - base);
            let (sl, sr) = strips.split_at(mid);
            if serial {
                by_strips(sl, l, base, cut, serial, f);
                by_strips(sr, r, at, cut, serial, f);
            } else {
                rayon::join(
                    || by_strips(sl, l, base, cut, serial, f),
                    || by_strips(sr, r, at, cut, serial, f),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_past_their_limit_are_refused_and_left_empty() {
        // 30 x 30 points half the radius apart, in the grid's slot order as a world keeps them
        let raw: Vec<glam::DVec2> = (0..900)
            .map(|k| glam::DVec2::new((k % 30) as f64 * 0.5, (k / 30) as f64 * 0.5))
            .collect();
        let mut grid = CellGrid::<f64>::new(1.0);
        grid.build(&raw, &(0..900).collect::<Vec<_>>());
        let mut pts = Vec::new();
        grid.permute(&raw, &mut pts);
        let rows = UpperRows::<f64, false> {
            grid: &grid,
            x: &pts,
            r2: 1.0,
        };
        let mut lists = NeighborLists::default();
        assert!(lists.fill(&grid, &rows, u32::MAX));
        let pairs = lists.pairs() as u32;
        assert!(pairs > 900, "{pairs} pairs");
        // every listed pair is within the radius
        for i in 0..lists.len() {
            for &j in lists.of(i) {
                assert!(j as usize != i && (pts[i] - pts[j as usize]).length_squared() < 1.0);
            }
        }
        // one entry short of room: refused, and nothing left to read
        assert!(!lists.fill(&grid, &rows, pairs));
        assert!(lists.is_empty() && lists.pairs() == 0);
        // exactly room for them (the limit is one past the total): built again, the same
        let again = {
            let mut l = NeighborLists::default();
            assert!(l.fill(&grid, &rows, pairs + 1));
            l
        };
        assert_eq!(again.pairs() as u32, pairs);
        assert!(lists.fill(&grid, &rows, u32::MAX));
        assert_eq!(lists.start, again.start);
        assert_eq!(lists.slots, again.slots);
    }
}
