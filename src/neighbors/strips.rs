//! Half-shell passes: each pair of neighbours evaluated once and applied to both points, with a
//! reduction whose order never depends on the thread count.
//!
//! A half-shell pass visits, for each point i, only the neighbours j of the upper half of its
//! 3 x 3 cell block ([`CellGrid::for_each_upper_range`]: later slots of its own row, the whole
//! row above), and adds the pair's terms to i and to j. Point i thus writes into its own cell
//! row and the row above. The grid cuts its rows into strips ([`Strip`]) and the pass runs them
//! in two colours: first every even strip, each writing into itself and the first row of the
//! next strip, then every odd one. Strips of one colour write into disjoint slots, so they run
//! in parallel without locks or atomics; within a strip, points are visited in slot order.
//! Every sum is therefore formed in an order fixed by the strips, which depend only on the point
//! set: results are bitwise identical for any thread count.
//!
//! Each pair's terms are computed once instead of once from each side; what that buys against
//! the gather passes it replaced is measured in docs/performance.md.

use super::grid::{CellGrid, Strip};
use crate::real::Real;
use std::ops::Range;

/// Outputs of a half-shell pass that a strip can be handed a window of: slices split at a point
/// index (tuples of them split together).
pub trait Slab: Send + Sized {
    /// What one point's entry is reached through.
    type At<'b>
    where
        Self: 'b;
    /// Splits at point `at`.
    fn split_at(self, at: usize) -> (Self, Self);
    /// Sets every accumulator to zero (outputs each point writes alone are left).
    fn reset(&mut self);
    /// The entry of point `k`, relative to the slab's first point.
    fn at(&mut self, k: usize) -> Self::At<'_>;
}

/// Accumulators: one value per point, summed into from both sides of a pair, zeroed before.
pub struct Sum<'a, X>(pub &'a mut [X]);

impl<X: Copy + Default + Send> Slab for Sum<'_, X> {
    type At<'b>
        = &'b mut X
    where
        Self: 'b;
    fn split_at(self, at: usize) -> (Self, Self) {
        let (a, b) = self.0.split_at_mut(at);
        (Sum(a), Sum(b))
    }
    fn reset(&mut self) {
        self.0.fill(X::default());
    }
    #[inline(always)]
    fn at(&mut self, k: usize) -> &mut X {
        &mut self.0[k]
    }
}

/// Accumulators added to in place: what they held stays (no reset).
pub struct Add<'a, X>(pub &'a mut [X]);

impl<X: Send> Slab for Add<'_, X> {
    type At<'b>
        = &'b mut X
    where
        Self: 'b;
    fn split_at(self, at: usize) -> (Self, Self) {
        let (a, b) = self.0.split_at_mut(at);
        (Add(a), Add(b))
    }
    fn reset(&mut self) {}
    #[inline(always)]
    fn at(&mut self, k: usize) -> &mut X {
        &mut self.0[k]
    }
}

/// Rows of `stride` values per point that only the point itself writes (neighbour lists).
pub struct Rows<'a, X> {
    pub data: &'a mut [X],
    pub stride: usize,
}

impl<X: Send> Slab for Rows<'_, X> {
    type At<'b>
        = &'b mut [X]
    where
        Self: 'b;
    fn split_at(self, at: usize) -> (Self, Self) {
        let stride = self.stride;
        let (a, b) = self.data.split_at_mut(at * stride);
        (Rows { data: a, stride }, Rows { data: b, stride })
    }
    fn reset(&mut self) {}
    #[inline(always)]
    fn at(&mut self, k: usize) -> &mut [X] {
        &mut self.data[k * self.stride..(k + 1) * self.stride]
    }
}

impl<A: Slab, B: Slab> Slab for (A, B) {
    type At<'b>
        = (A::At<'b>, B::At<'b>)
    where
        Self: 'b;
    fn split_at(self, at: usize) -> (Self, Self) {
        let (a0, a1) = self.0.split_at(at);
        let (b0, b1) = self.1.split_at(at);
        ((a0, b0), (a1, b1))
    }
    fn reset(&mut self) {
        self.0.reset();
        self.1.reset();
    }
    #[inline(always)]
    fn at(&mut self, k: usize) -> Self::At<'_> {
        (self.0.at(k), self.1.at(k))
    }
}

/// An output a pass may not have (the density rate of a force pass without the continuity
/// equation): splits into nothing.
impl<S: Slab> Slab for Option<S> {
    type At<'b>
        = Option<S::At<'b>>
    where
        Self: 'b;
    fn split_at(self, at: usize) -> (Self, Self) {
        match self {
            Some(s) => {
                let (a, b) = s.split_at(at);
                (Some(a), Some(b))
            }
            None => (None, None),
        }
    }
    fn reset(&mut self) {
        if let Some(s) = self {
            s.reset();
        }
    }
    #[inline(always)]
    fn at(&mut self, k: usize) -> Self::At<'_> {
        self.as_mut().map(|s| s.at(k))
    }
}

/// The slots a strip may write: its own and those up to the end of the next strip's first row
/// (`main`, from slot `base`), and across a periodic y seam the first row of the grid (`head`,
/// from slot 0).
pub struct Window<S: Slab> {
    base: usize,
    main: S,
    head: Option<S>,
}

impl<S: Slab> Window<S> {
    /// The entry of slot `j`, which must lie in the window.
    #[inline(always)]
    pub fn at(&mut self, j: usize) -> S::At<'_> {
        match self.head.as_mut() {
            Some(h) if j < self.base => h.at(j),
            _ => self.main.at(j - self.base),
        }
    }
}

/// The two colours of a half-shell pass, run one after the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Colour {
    /// The even strips; each resets its window (its own slots and the next strip's) first.
    Even,
    /// The odd strips.
    Odd,
}

impl Colour {
    /// Both colours in the order a pass runs them.
    pub const BOTH: [Colour; 2] = [Colour::Even, Colour::Odd];
}

/// Runs `f(strip, window)` for every strip of `grid` of `colour`, in parallel; `out` holds one
/// entry per point of the grid (slot order). A pass calls it for [`Colour::BOTH`] in order:
/// the even colour resets all of `out` before anything adds to it. `f` must visit the strip's
/// points in slot order and write only into their half shells, for the pass to be
/// deterministic. Allocates nothing.
pub fn for_each_strip<T: Real, S: Slab>(
    grid: &CellGrid<T>,
    colour: Colour,
    out: S,
    f: &(impl Fn(&Strip, &mut Window<S>) + Sync),
) {
    let strips = grid.strips();
    let n = grid.len();
    let serial = n < SERIAL_LEN;
    match colour {
        // even strip 2k: its slots and all of strip 2k + 1's; these windows tile 0..n
        Colour::Even => {
            let task = |k: usize| {
                let s = &strips[2 * k];
                (s, s.start..strips.get(2 * k + 1).map_or(s.end, |t| t.end))
            };
            let how = How {
                reset: true,
                serial,
            };
            split(out, 0, 0..strips.len().div_ceil(2), None, &task, how, f);
        }
        // odd strip 2k + 1: its slots and the next strip's first row; the last one's row
        // above is the grid's first row across a periodic y seam (the strip count is even
        // there, so that row belongs to an even strip)
        Colour::Odd if strips.len() > 1 => {
            let task = |k: usize| {
                let s = &strips[2 * k + 1];
                let end = strips.get(2 * k + 2).map_or(n, |t| t.first_row_end);
                (s, s.start..end)
            };
            let seam = if grid.periodic_y() {
                strips[0].first_row_end
            } else {
                0
            };
            let (head, rest) = out.split_at(seam);
            let head = grid.periodic_y().then_some(head);
            let (_, rest) = rest.split_at(strips[1].start - seam);
            let how = How {
                reset: false,
                serial,
            };
            split(
                rest,
                strips[1].start,
                0..strips.len() / 2,
                head,
                &task,
                how,
                f,
            );
        }
        Colour::Odd => {}
    }
}

pub use crate::par::SERIAL_LEN;

/// How [`split`] runs its tasks.
#[derive(Clone, Copy)]
struct How {
    /// Reset each window before its task.
    reset: bool,
    /// One after the other on this thread.
    serial: bool,
}

/// [`for_each_strip`] point by point: `visit(i, (cx, cy), window)` for every point i of every
/// strip of `colour`, in slot order, (cx, cy) its cell.
pub fn for_each_strip_point<T: Real, S: Slab>(
    grid: &CellGrid<T>,
    colour: Colour,
    out: S,
    visit: &(impl Fn(usize, (usize, usize), &mut Window<S>) + Sync),
) {
    for_each_strip(grid, colour, out, &|strip, w| {
        grid.for_each_cell(strip.rows, |cx, cy, slots| {
            for i in slots {
                visit(i, (cx, cy), w);
            }
        })
    });
}

/// Tasks `tasks` of one colour over `out` (from slot `base`): `task(k)` gives a strip and its
/// window, ascending and disjoint. Halves the tasks with `rayon::join` (or in turn) down to one, cuts that
/// task's window out of `out` and runs it; `head` goes to the last task.
#[allow(clippy::too_many_arguments)]
fn split<'s, S: Slab>(
    out: S,
    base: usize,
    tasks: Range<usize>,
    head: Option<S>,
    task: &(impl Fn(usize) -> (&'s Strip, Range<usize>) + Sync),
    how: How,
    f: &(impl Fn(&Strip, &mut Window<S>) + Sync),
) {
    if tasks.len() > 1 {
        let mid = tasks.start + tasks.len() / 2;
        let cut = task(mid).1.start;
        let (left, right) = out.split_at(cut - base);
        let l = || split(left, base, tasks.start..mid, None, task, how, f);
        let r = || split(right, cut, mid..tasks.end, head, task, how, f);
        if how.serial {
            l();
            r();
        } else {
            rayon::join(l, r);
        }
        return;
    }
    let Some(k) = tasks.clone().next() else {
        return;
    };
    let (strip, window) = task(k);
    let (_, main) = out.split_at(window.start - base);
    let (mut main, _) = main.split_at(window.len());
    if how.reset {
        main.reset();
    }
    f(
        strip,
        &mut Window {
            base: window.start,
            main,
            head,
        },
    );
}
