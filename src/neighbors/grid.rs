//! The uniform cell grid of the fixed-radius neighbour search.
//!
//! Points are binned into square cells of side >= the search radius, so all neighbours of a
//! point lie in the 3 x 3 block of cells around it. The grid spans the bounding box of the
//! points it was built from (not a fixed box), and a query point outside it is binned into the
//! nearest edge cell (the seed's clamping); since clamping is 1-Lipschitz on cell indices, a
//! query never misses a neighbour, wherever the points are.
//!
//! Points are sorted by cell, cells row by row, and within a cell by (x, y, tie): the order
//! depends only on the point set, not on the input order or the thread count. The three cells of
//! one row of a 3 x 3 block are then one contiguous range of sorted slots, and so is a band of
//! rows. Two layouts share that order:
//! - dense (the normal case): flat arrays, `cell_start` with one offset per cell of the bounding
//!   box plus one, and `order` (sorted slot -> input index);
//! - sparse, when the box would need more cells than the budget (by default 16 per point; a few
//!   points strayed far away): offsets for the occupied cells only, found by binary search.
//!   Queries stay exact, just slower.
//!
//! The build sorts in parallel, in place, starting from the previous order (see
//! [`sort_by_cell`]); a parallel counting sort with atomic cursors was measured slower (22 against
//! 18 ns per particle at 100k, one thread) and needs two more arrays. Once warm, a build
//! allocates only when the point count or the box grows.
//!
//! Exactness: cell coordinates are computed in f64 from the points' exact values and the cell
//! is 1 + 1e-6 times the radius, so every pair whose distance, as the solver computes it in its
//! own precision, is below the radius lies in neighbouring cells, also in f32 and far from the
//! origin.

use crate::par::Chunked;
use crate::real::{Real, Vector};
use rayon::prelude::*;
use std::cmp::Ordering;
use std::ops::Range;

/// Parallel loops hand out at least this many items per task.
const MIN_LEN: usize = 1024;
/// Relative margin of the cell size over the query radius (see the module docs).
const CELL_MARGIN: f64 = 1e-6;
/// Default dense-grid budget: cells per point, plus a constant.
const CELLS_PER_POINT: usize = 16;
const CELLS_FLOOR: usize = 4096;
/// Largest box (in cells) that gets block bits.
const MAX_BLOCK_BITS: u64 = 1 << 28;
/// Sparse cell coordinates must fit in 31 bits (cells coarsen beyond, which stays exact).
const MAX_SPAN: f64 = (1u64 << 31) as f64;

/// `floor(v)` as an integer, without a libm call; saturating, NaN gives 0.
#[inline(always)]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        // saturating: -inf and values below i64::MIN (an unbounded box edge) give i64::MIN
        t.saturating_sub(1)
    } else {
        t
    }
}

/// Index of the cell `c + d` along an axis of `n` cells: wrapped when periodic, None when
/// outside otherwise.
#[inline(always)]
fn neighbour_index(c: usize, d: i64, n: usize, periodic: bool) -> Option<usize> {
    let k = c as i64 + d;
    if (0..n as i64).contains(&k) {
        Some(k as usize)
    } else if periodic {
        Some(k.rem_euclid(n as i64) as usize)
    } else {
        None
    }
}

/// Row-major key of a cell of a sparse grid.
#[inline(always)]
fn sparse_key(cx: usize, cy: usize) -> u64 {
    ((cy as u64) << 32) | cx as u64
}

/// Sorts `order` (then 0..n) by (cell key, position): the input is the order of the previous
/// build, where few points changed place, which pattern-defeating quicksort handles in
/// near-linear time, in place, without allocating. Ties are broken by the `tie` inside
/// `by_position`, so the order is total and the result unique.
fn sort_by_cell<K: Ord + Sync>(
    order: &mut [u32],
    keys: &[K],
    by_position: impl Fn(&u32, &u32) -> Ordering + Sync,
) {
    order
        .par_iter_mut()
        .enumerate()
        .chunked(MIN_LEN)
        .for_each(|(i, o)| *o = i as u32);
    order.par_sort_unstable_by(|a, b| {
        keys[*a as usize]
            .cmp(&keys[*b as usize])
            .then_with(|| by_position(a, b))
    });
}

/// A uniform grid of square cells over a point set, stored as a sort by cell.
#[derive(Clone, Debug)]
pub struct CellGrid<T: Real> {
    radius: f64,
    /// Cell side along x and y (equal unless an axis is periodic).
    cell: [f64; 2],
    inv_cell: [f64; 2],
    origin: [f64; 2],
    /// Periodic axes: (lower edge, period). Cells then tile the period exactly.
    periodic: [Option<(f64, f64)>; 2],
    lo: T::V,
    hi: T::V,
    nx: usize,
    ny: usize,
    dense_floor: usize,
    sparse: bool,
    /// Dense: one offset per cell plus one. Sparse: one per occupied cell plus one.
    cell_start: Vec<u32>,
    /// Sparse: the keys of the occupied cells, ascending.
    occupied: Vec<u64>,
    order: Vec<u32>,
    keys: Vec<u32>,
    keys64: Vec<u64>,
    /// After [`CellGrid::mark_blocks`]: one bit per cell of the box, set where the 3 x 3 block
    /// around the cell holds a point (empty: not computed).
    block_bits: Vec<u64>,
    /// The strips of cell rows of the half-shell passes (see [`Strip`]).
    strips: Vec<Strip>,
}

/// A band of whole cell rows, one task of a half-shell pass ([`crate::neighbors::for_each_strip`]):
/// its points are the sorted slots `start..end`, and its first row ends at `first_row_end`.
/// Strips hold at least [`STRIP_LEN`] points (the last may hold fewer) and depend only on the
/// point set, never on the thread count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Strip {
    /// Cell rows `rows.0..rows.1`.
    pub rows: (usize, usize),
    pub start: usize,
    pub end: usize,
    pub first_row_end: usize,
}

/// Points per strip of the half-shell passes: large enough that a strip's task outweighs its
/// dispatch, small enough that the seed's 1,024-particle scene gives each of two threads work
/// in both colours.
pub const STRIP_LEN: usize = 256;

impl<T: Real> CellGrid<T> {
    /// An empty grid for neighbour queries of radius `radius` (> 0, length unit), dense while
    /// the bounding box needs at most 16 cells per point (plus 4096).
    pub fn new(radius: T) -> Self {
        Self::with_dense_floor(radius, CELLS_FLOOR)
    }

    /// Like [`CellGrid::new`], but dense up to at least `floor` cells: for static point sets
    /// (walls) that are sparse by nature and queried every step, where dense queries pay.
    pub fn with_dense_floor(radius: T, floor: usize) -> Self {
        let radius = radius.to_f64();
        let cell = radius * (1.0 + CELL_MARGIN);
        Self {
            radius,
            cell: [cell; 2],
            inv_cell: [1.0 / cell; 2],
            origin: [0.0, 0.0],
            periodic: [None, None],
            lo: T::V::ZERO,
            hi: T::V::ZERO,
            nx: 0,
            ny: 0,
            dense_floor: floor,
            sparse: false,
            cell_start: vec![0],
            occupied: Vec::new(),
            order: Vec::new(),
            keys: Vec::new(),
            keys64: Vec::new(),
            block_bits: Vec::new(),
            strips: Vec::new(),
        }
    }

    /// Makes axis `axis` (0: x, 1: y) periodic with period [lo, lo + period); the period must
    /// hold at least 3 query radii. Takes effect at the next build; points must lie in the
    /// period along that axis.
    pub fn set_periodic(&mut self, axis: usize, lo: f64, period: f64) {
        debug_assert!(period >= 3.0 * self.radius);
        self.periodic[axis] = Some((lo, period));
    }

    /// True when some axis is periodic.
    pub fn is_periodic(&self) -> bool {
        self.periodic[0].is_some() || self.periodic[1].is_some()
    }

    /// Raises the dense-cell floor; takes effect at the next build.
    pub fn set_dense_floor(&mut self, floor: usize) {
        self.dense_floor = floor;
    }

    /// Cells a dense layout of the current bounding box needs.
    pub fn box_cells(&self) -> f64 {
        self.nx as f64 * self.ny as f64
    }

    /// Number of points binned.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// True when no point is binned.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Number of stored cells (occupied cells only when sparse).
    #[cfg(test)]
    fn n_cells(&self) -> usize {
        self.cell_start.len() - 1
    }

    /// True when the grid stores only its occupied cells.
    pub fn is_sparse(&self) -> bool {
        self.sparse
    }

    /// Bounding box (lower, upper corner) of the points of the last build.
    pub fn bounds(&self) -> (T::V, T::V) {
        (self.lo, self.hi)
    }

    /// Input index of the point at sorted slot `s`.
    #[inline]
    pub fn source(&self, s: usize) -> usize {
        self.order[s] as usize
    }

    /// Bins `points` (every one finite). `tie` (same length) breaks ties between points at the
    /// same position, so that the sorted order is a function of the point set alone.
    pub fn build(&mut self, points: &[T::V], tie: &[u32]) {
        debug_assert_eq!(points.len(), tie.len());
        let n = points.len();
        self.order.resize(n, 0);
        self.block_bits.clear();
        if n == 0 {
            self.nx = 0;
            self.ny = 0;
            self.sparse = false;
            self.cell_start.clear();
            self.cell_start.push(0);
            self.strips.clear();
            return;
        }
        self.fit_region(points);
        let by_position = |a: &u32, b: &u32| -> Ordering {
            let (pa, pb) = (points[*a as usize], points[*b as usize]);
            pa.x()
                .partial_cmp(&pb.x())
                .unwrap_or(Ordering::Equal)
                .then(pa.y().partial_cmp(&pb.y()).unwrap_or(Ordering::Equal))
                .then(tie[*a as usize].cmp(&tie[*b as usize]))
        };
        if self.sparse {
            self.build_sparse(points, by_position);
        } else {
            self.build_dense(points, by_position);
        }
        self.cut_strips();
    }

    /// The sorted slot where cell row `row` begins (`len()` past the last row).
    fn row_start(&self, row: usize) -> usize {
        if row >= self.ny {
            return self.len();
        }
        let k = if self.sparse {
            self.occupied.partition_point(|&k| k < sparse_key(0, row))
        } else {
            row * self.nx
        };
        self.cell_start[k] as usize
    }

    /// Cuts the rows into strips of at least [`STRIP_LEN`] points. With a periodic y axis the
    /// last strip's row above is row 0, so the count is made even (or one), which keeps the two
    /// colours of [`crate::neighbors::for_each_strip`] apart across the seam.
    fn cut_strips(&mut self) {
        let mut strips = std::mem::take(&mut self.strips);
        strips.clear();
        // the next row holding a point, from `row` on (a sparse grid may span 2^31 rows)
        let next_row = |row: usize| -> usize {
            if !self.sparse {
                return row;
            }
            let k = self.occupied.partition_point(|&k| k < sparse_key(0, row));
            self.occupied
                .get(k)
                .map_or(self.ny, |&k| (k >> 32) as usize)
        };
        let mut row = 0;
        while row < self.ny {
            let start = self.row_start(row);
            let first_row_end = self.row_start(row + 1);
            let mut end_row = next_row(row + 1);
            while end_row < self.ny && self.row_start(end_row) - start < STRIP_LEN {
                end_row = next_row(end_row + 1);
            }
            strips.push(Strip {
                rows: (row, end_row),
                start,
                end: self.row_start(end_row),
                first_row_end,
            });
            row = end_row;
        }
        // a short last strip joins the one before it
        let merge = |strips: &mut Vec<Strip>| {
            let last = strips.pop().expect("two strips");
            let prev = strips.last_mut().expect("two strips");
            prev.rows.1 = last.rows.1;
            prev.end = last.end;
        };
        if strips.len() > 1
            && strips[strips.len() - 1].end - strips[strips.len() - 1].start < STRIP_LEN
        {
            merge(&mut strips);
        }
        if self.periodic[1].is_some() && strips.len() > 1 && strips.len() % 2 == 1 {
            merge(&mut strips);
        }
        self.strips = strips;
    }

    /// The strips of the last build (see [`Strip`]).
    pub fn strips(&self) -> &[Strip] {
        &self.strips
    }

    /// True when the y axis is periodic.
    pub fn periodic_y(&self) -> bool {
        self.periodic[1].is_some()
    }

    /// Calls `f(cx, cy, slots)` for every non-empty cell of cell rows `rows`, in slot order.
    #[inline]
    pub fn for_each_cell(
        &self,
        rows: (usize, usize),
        mut f: impl FnMut(usize, usize, Range<usize>),
    ) {
        if self.sparse {
            let a = self
                .occupied
                .partition_point(|&k| k < sparse_key(0, rows.0));
            let b = self
                .occupied
                .partition_point(|&k| k < sparse_key(0, rows.1));
            for k in a..b {
                let key = self.occupied[k];
                let (s, e) = (self.cell_start[k] as usize, self.cell_start[k + 1] as usize);
                f((key & 0xffff_ffff) as usize, (key >> 32) as usize, s..e);
            }
            return;
        }
        for cy in rows.0..rows.1 {
            let base = cy * self.nx;
            for cx in 0..self.nx {
                let (s, e) = (
                    self.cell_start[base + cx] as usize,
                    self.cell_start[base + cx + 1] as usize,
                );
                if s < e {
                    f(cx, cy, s..e);
                }
            }
        }
    }

    /// The upper half of the 3 x 3 block around point `p` of sorted slot `slot` in cell
    /// (`cx`, `cy`): calls `f(start, end, image)` for the slots after `slot` in its own row of
    /// the block and for the whole row above (across the seam when y is periodic), `image` as
    /// in [`CellGrid::for_each_block_range`]. Over all points of the grid, every pair within the
    /// radius is visited exactly once, from the point of the lower row, or of the lower slot in
    /// one row: the half shell.
    #[inline(always)]
    pub fn for_each_upper_range<const PERIODIC: bool>(
        &self,
        p: T::V,
        (cx, cy): (usize, usize),
        slot: usize,
        f: impl FnMut(usize, usize, T::V),
    ) {
        self.for_each_rows::<PERIODIC>(p, cx, cy, Some(slot), f);
    }

    /// The rows of the 3 x 3 block around `p` in cell (`cx`, `cy`): all three, or with
    /// `upper = Some(slot)` the own row from the slot after `slot` and the row above (the
    /// periodic case out of line).
    #[inline(always)]
    fn for_each_rows<const PERIODIC: bool>(
        &self,
        p: T::V,
        cx: usize,
        cy: usize,
        upper: Option<usize>,
        mut f: impl FnMut(usize, usize, T::V),
    ) {
        if PERIODIC {
            let dy0 = if upper.is_some() { 0 } else { -1 };
            self.for_each_periodic_rows(p, cx, cy, dy0, upper, f);
            return;
        }
        debug_assert!(!self.is_periodic());
        let x0 = cx.saturating_sub(1);
        let x1 = (cx + 1).min(self.nx - 1);
        let y0 = if upper.is_some() {
            cy
        } else {
            cy.saturating_sub(1)
        };
        let y1 = (cy + 1).min(self.ny - 1);
        for row in y0..=y1 {
            let (s, e) = self.row_range(row, x0, x1);
            let s = match upper {
                Some(slot) if row == cy => s.max(slot + 1),
                _ => s,
            };
            if s < e {
                f(s, e, p);
            }
        }
    }

    /// Sort by cell and offsets for every cell of the box.
    fn build_dense(
        &mut self,
        points: &[T::V],
        by_position: impl Fn(&u32, &u32) -> Ordering + Sync,
    ) {
        let n = points.len();
        let ncells = self.nx * self.ny;

        // 1. the cell of every point
        let mut keys = std::mem::take(&mut self.keys);
        let nx = self.nx;
        self.cell_keys(points, &mut keys, |cx, cy| (cy * nx + cx) as u32);
        self.keys = keys;

        // 2. sort by (cell, position)
        sort_by_cell(&mut self.order, &self.keys, by_position);
        let keys = &self.keys;

        // 3. cell offsets from the sorted keys (grown with a quarter spare, so that a box
        // that widens by a few cells from build to build does not allocate each time)
        if ncells + 1 > self.cell_start.capacity() {
            let want = ncells + 1 + (ncells + 1) / 4;
            self.cell_start.reserve_exact(want - self.cell_start.len());
        }
        self.cell_start.resize(ncells + 1, 0);
        let mut c = 0;
        for (s, &o) in self.order.iter().enumerate() {
            let k = keys[o as usize] as usize;
            while c <= k {
                self.cell_start[c] = s as u32;
                c += 1;
            }
        }
        for start in &mut self.cell_start[c..] {
            *start = n as u32;
        }
    }

    /// Comparison sort by (cell, position) and offsets of the occupied cells.
    fn build_sparse(
        &mut self,
        points: &[T::V],
        by_position: impl Fn(&u32, &u32) -> Ordering + Sync,
    ) {
        let mut keys = std::mem::take(&mut self.keys64);
        self.cell_keys(points, &mut keys, sparse_key);
        sort_by_cell(&mut self.order, &keys, by_position);
        self.occupied.clear();
        self.cell_start.clear();
        let mut last = None;
        for (s, &i) in self.order.iter().enumerate() {
            let k = keys[i as usize];
            if last != Some(k) {
                self.occupied.push(k);
                self.cell_start.push(s as u32);
                last = Some(k);
            }
        }
        self.cell_start.push(self.order.len() as u32);
        self.keys64 = keys;
    }

    /// Permutes `ids` into sorted order like [`CellGrid::permute`], through the grid's own
    /// scratch (no extra buffer per particle).
    pub fn permute_ids(&mut self, ids: &mut Vec<u32>) {
        let mut tmp = std::mem::take(&mut self.keys);
        self.permute(ids, &mut tmp);
        std::mem::swap(ids, &mut tmp);
        self.keys = tmp;
    }

    /// `keys[i] = key(column, row)` of the cell of `points[i]`.
    fn cell_keys<K: Copy + Default + Send>(
        &self,
        points: &[T::V],
        keys: &mut Vec<K>,
        key: impl Fn(usize, usize) -> K + Sync,
    ) {
        keys.resize(points.len(), K::default());
        keys.par_iter_mut()
            .zip(points.par_iter())
            .chunked(MIN_LEN)
            .for_each(|(k, &p)| {
                let (cx, cy) = self.cell_coords(p);
                *k = key(cx, cy);
            });
    }

    /// Writes `src` in sorted order into `dst`: `dst[s] = src[source(s)]`.
    pub fn permute<X: Copy + Send + Sync>(&self, src: &[X], dst: &mut Vec<X>) {
        debug_assert_eq!(src.len(), self.order.len());
        dst.clear();
        dst.par_extend(
            self.order
                .par_iter()
                .chunked(MIN_LEN)
                .map(|&o| src[o as usize]),
        );
    }

    /// Sorted-slot range of the cells x0..=x1 of row `row` (a sparse grid's occupied ones).
    #[inline(always)]
    fn row_range(&self, row: usize, x0: usize, x1: usize) -> (usize, usize) {
        if !self.sparse {
            let base = row * self.nx;
            return (
                self.cell_start[base + x0] as usize,
                self.cell_start[base + x1 + 1] as usize,
            );
        }
        let (lo, hi) = (sparse_key(x0, row), sparse_key(x1, row));
        let a = self.occupied.partition_point(|&k| k < lo);
        let mut b = a;
        while b < self.occupied.len() && self.occupied[b] <= hi {
            b += 1;
        }
        (self.cell_start[a] as usize, self.cell_start[b] as usize)
    }

    /// Marks, for a static point set queried often (walls), which cells have a point in their
    /// 3 x 3 block, so that [`CellGrid::block_has_points`] answers with one load: one bit per
    /// cell of the bounding box, in either layout, for boxes of up to 2^28 cells (32 MB);
    /// cleared by the next build.
    pub fn mark_blocks(&mut self) {
        let cells = self.nx as u64 * self.ny as u64;
        if self.nx == 0 || cells > MAX_BLOCK_BITS {
            return;
        }
        let (nx, ny) = (self.nx, self.ny);
        let mut bits = vec![0u64; (cells as usize).div_ceil(64)];
        let wrap = [self.periodic[0].is_some(), self.periodic[1].is_some()];
        let mut mark = |cx: usize, cy: usize| {
            for dy in -1i64..=1 {
                let Some(y) = neighbour_index(cy, dy, ny, wrap[1]) else {
                    continue;
                };
                for dx in -1i64..=1 {
                    let Some(x) = neighbour_index(cx, dx, nx, wrap[0]) else {
                        continue;
                    };
                    let k = y * nx + x;
                    bits[k / 64] |= 1 << (k % 64);
                }
            }
        };
        if self.sparse {
            for &key in &self.occupied {
                mark((key & 0xffff_ffff) as usize, (key >> 32) as usize);
            }
        } else {
            for c in 0..nx * ny {
                if self.cell_start[c] < self.cell_start[c + 1] {
                    mark(c % nx, c / nx);
                }
            }
        }
        self.block_bits = bits;
    }

    /// False only when the 3 x 3 block around `p` surely holds no point (after
    /// [`CellGrid::mark_blocks`]; always true otherwise).
    #[inline(always)]
    pub fn block_has_points(&self, p: T::V) -> bool {
        if self.block_bits.is_empty() {
            return self.nx > 0;
        }
        let (cx, cy) = self.cell_coords(p);
        let k = cy * self.nx + cx;
        self.block_bits[k / 64] & (1 << (k % 64)) != 0
    }

    /// Calls `f(start, end, image)` for each non-empty sorted-slot range of the 3 x 3 cell block
    /// around `p`: at most three, one per row (up to six with a periodic x axis, where a row
    /// splits at the seam). Every binned point within the query radius of `p` lies in one of
    /// them; `image` is `p` shifted by the period where the range lies across a periodic seam,
    /// so that `image - x_j` is the minimum-image difference. Without periodic axes, image = p.
    ///
    /// `PERIODIC` must be true when the grid has a periodic axis ([`CellGrid::is_periodic`]);
    /// the phases choose it once per pass, which keeps the common query free of the check
    /// (measured: the check in every query cost 9 % more instructions per step).
    #[inline(always)]
    pub fn for_each_block_range<const PERIODIC: bool>(
        &self,
        p: T::V,
        f: impl FnMut(usize, usize, T::V),
    ) {
        if self.nx == 0 {
            return;
        }
        let (cx, cy) = self.cell_coords(p);
        self.for_each_rows::<PERIODIC>(p, cx, cy, None, f);
    }

    /// The minimum-image difference `xi - xj` across the periodic axes (plain otherwise), formed
    /// as the cell query forms it (`image - xj`, the image of `xi` shifted by the period), so
    /// that a pair read from a list gives the bits the cell iteration gives.
    #[inline(always)]
    pub fn min_image_diff(&self, xi: T::V, xj: T::V) -> T::V {
        if !self.is_periodic() {
            return xi - xj;
        }
        let shift = |axis: usize, d: f64| match self.periodic[axis] {
            Some((_, period)) if d > 0.5 * period => -period,
            Some((_, period)) if d < -0.5 * period => period,
            _ => 0.0,
        };
        let (a, b) = (
            [xi.x().to_f64(), xi.y().to_f64()],
            [xj.x().to_f64(), xj.y().to_f64()],
        );
        let (sx, sy) = (shift(0, a[0] - b[0]), shift(1, a[1] - b[1]));
        if sx == 0.0 && sy == 0.0 {
            return xi - xj;
        }
        T::V::new(T::from_f64(a[0] + sx), T::from_f64(a[1] + sy)) - xj
    }

    /// The periodic case of [`CellGrid::for_each_block_range`] (rows `dy0..=1` of the block)
    /// and of [`CellGrid::for_each_upper_range`] (rows 0 and 1, the own row clipped to the slots
    /// after `after`), kept out of line so that the common non-periodic query stays small where
    /// it is inlined.
    #[inline(never)]
    fn for_each_periodic_rows(
        &self,
        p: T::V,
        cx: usize,
        cy: usize,
        dy0: i64,
        after: Option<usize>,
        mut f: impl FnMut(usize, usize, T::V),
    ) {
        let shift = |axis: usize, raw: i64, n: usize| -> f64 {
            match self.periodic[axis] {
                Some((_, period)) if raw < 0 => period,
                Some((_, period)) if raw >= n as i64 => -period,
                _ => 0.0,
            }
        };
        let image = |sx: f64, sy: f64| {
            if sx == 0.0 && sy == 0.0 {
                p
            } else {
                T::V::new(
                    T::from_f64(p.x().to_f64() + sx),
                    T::from_f64(p.y().to_f64() + sy),
                )
            }
        };
        for dy in dy0..=1 {
            let Some(row) = neighbour_index(cy, dy, self.ny, self.periodic[1].is_some()) else {
                continue;
            };
            let sy = shift(1, cy as i64 + dy, self.ny);
            // the own row of a half shell: only the slots after `after`
            let floor = match after {
                Some(a) if dy == 0 => a + 1,
                _ => 0,
            };
            if self.periodic[0].is_none() {
                let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(self.nx - 1));
                let (s, e) = self.row_range(row, x0, x1);
                let s = s.max(floor);
                if s < e {
                    f(s, e, image(0.0, sy));
                }
                continue;
            }
            // periodic x: the three columns, split where they cross the seam
            let (lo, hi) = (cx as i64 - 1, cx as i64 + 1);
            let n = self.nx as i64;
            let mut run = |a: i64, b: i64, sx: f64| {
                let (s, e) = self.row_range(row, a as usize, b as usize);
                let s = s.max(floor);
                if s < e {
                    f(s, e, image(sx, sy));
                }
            };
            if lo < 0 {
                run(n - 1, n - 1, shift(0, lo, self.nx));
                run(0, hi, 0.0);
            } else if hi >= n {
                run(lo, n - 1, 0.0);
                run(0, 0, shift(0, hi, self.nx));
            } else {
                run(lo, hi, 0.0);
            }
        }
    }

    /// The sorted slots of all cell rows that meet the band lo.y <= y <= hi.y, as one range
    /// (a superset of the points in the box [lo, hi]; empty when the box misses the bounds).
    pub fn rows_span(&self, lo: T::V, hi: T::V) -> Range<usize> {
        if self.nx == 0
            || hi.x() < self.lo.x()
            || hi.y() < self.lo.y()
            || lo.x() > self.hi.x()
            || lo.y() > self.hi.y()
        {
            return 0..0;
        }
        if self.periodic[1].is_some() {
            return 0..self.len();
        }
        let (_, r0) = self.cell_coords(lo);
        let (_, r1) = self.cell_coords(hi);
        let (a, b) = if self.sparse {
            (
                self.occupied.partition_point(|&k| k < sparse_key(0, r0)),
                self.occupied
                    .partition_point(|&k| k < sparse_key(0, r1 + 1)),
            )
        } else {
            (r0 * self.nx, (r1 + 1) * self.nx)
        };
        self.cell_start[a] as usize..self.cell_start[b] as usize
    }

    /// Cell (column, row) of `p`, clamped to the grid's bounding box.
    #[inline(always)]
    pub fn cell_coords(&self, p: T::V) -> (usize, usize) {
        let cx = floor_i64((p.x().to_f64() - self.origin[0]) * self.inv_cell[0]);
        let cy = floor_i64((p.y().to_f64() - self.origin[1]) * self.inv_cell[1]);
        (
            cx.clamp(0, self.nx as i64 - 1) as usize,
            cy.clamp(0, self.ny as i64 - 1) as usize,
        )
    }

    /// Sets origin, cell size, dimensions and layout from the bounding box of `points`.
    fn fit_region(&mut self, points: &[T::V]) {
        let first = points[0];
        let (lo, hi) = points
            .par_iter()
            .chunked(MIN_LEN)
            .fold(|| (first, first), |(lo, hi), &p| (lo.min(p), hi.max(p)))
            .reduce(|| (first, first), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        self.lo = lo;
        self.hi = hi;
        let (lo, hi) = (
            [lo.x().to_f64(), lo.y().to_f64()],
            [hi.x().to_f64(), hi.y().to_f64()],
        );
        let mut n = [0usize; 2];
        // non-periodic axes: the bounding box, cells of the radius (coarser only past 2^31
        // cells, as sparse keys hold 32-bit indices)
        let mut cell = self.radius * (1.0 + CELL_MARGIN);
        while (0..2).any(|a| self.periodic[a].is_none() && (hi[a] - lo[a]) / cell >= MAX_SPAN) {
            cell *= 2.0;
        }
        for a in 0..2 {
            match self.periodic[a] {
                // periodic axes: whole cells tiling the period, each at least the radius
                Some((plo, period)) => {
                    let k =
                        ((period / (self.radius * (1.0 + CELL_MARGIN))).floor() as usize).max(3);
                    self.origin[a] = plo;
                    self.cell[a] = period / k as f64;
                    self.inv_cell[a] = k as f64 / period;
                    n[a] = k;
                }
                None => {
                    self.origin[a] = lo[a];
                    self.cell[a] = cell;
                    self.inv_cell[a] = 1.0 / cell;
                    // from the same arithmetic as `cell_coords`, so the upper corner is inside
                    n[a] = floor_i64((hi[a] - lo[a]) * self.inv_cell[a]).max(0) as usize + 1;
                }
            }
        }
        let (nx, ny) = (n[0], n[1]);
        self.nx = nx;
        self.ny = ny;
        let budget = (CELLS_PER_POINT * points.len()).max(self.dense_floor);
        self.sparse = (nx as f64) * (ny as f64) > budget as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::uniform;
    use glam::{DVec2, Vec2};

    fn brute<T: Real>(pts: &[T::V], r: T) -> Vec<Vec<usize>> {
        let r2 = r * r;
        (0..pts.len())
            .map(|i| {
                (0..pts.len())
                    .filter(|&j| (pts[i] - pts[j]).length_squared() < r2)
                    .collect()
            })
            .collect()
    }

    fn via_grid<T: Real>(pts: &[T::V], r: T) -> Vec<Vec<usize>> {
        let mut g = CellGrid::new(r);
        let tie: Vec<u32> = (0..pts.len() as u32).collect();
        g.build(pts, &tie);
        let r2 = r * r;
        (0..pts.len())
            .map(|i| {
                let mut out = Vec::new();
                g.for_each_block_range::<true>(pts[i], |s, e, image| {
                    for slot in s..e {
                        let j = g.source(slot);
                        if (image - pts[j]).length_squared() < r2 {
                            out.push(j);
                        }
                    }
                });
                out.sort_unstable();
                out
            })
            .collect()
    }

    fn random_points(n: usize, seed: u64, lo: f64, hi: f64) -> Vec<DVec2> {
        let mut s = seed;
        (0..n)
            .map(|_| DVec2::new(uniform(&mut s, lo, hi), uniform(&mut s, lo, hi)))
            .collect()
    }

    #[test]
    fn neighbours_equal_brute_force_uniform() {
        for (n, seed) in [(0, 1), (1, 2), (2, 3), (50, 4), (700, 5)] {
            let pts = random_points(n, seed, -3.0, 5.0);
            assert_eq!(via_grid(&pts, 0.7), brute(&pts, 0.7), "n = {n}");
        }
    }

    #[test]
    fn neighbours_equal_brute_force_clustered_and_on_cell_edges() {
        let mut pts = random_points(300, 11, 0.0, 0.3);
        // points exactly on cell edges and coincident points
        for i in 0..20 {
            pts.push(DVec2::new(i as f64 * 0.5, 0.5));
            pts.push(DVec2::new(i as f64 * 0.5, 0.5));
        }
        assert_eq!(via_grid(&pts, 0.5), brute(&pts, 0.5));
    }

    #[test]
    fn neighbours_equal_brute_force_with_far_outlier() {
        // The outliers would need ~1e17 cells; the grid stores its occupied cells only and
        // stays exact.
        let mut pts = random_points(400, 21, 0.0, 4.0);
        pts.push(DVec2::new(1e8, -1e8));
        pts.push(DVec2::new(1e8 + 0.1, -1e8));
        let mut g = CellGrid::new(0.3);
        g.build(&pts, &(0..pts.len() as u32).collect::<Vec<_>>());
        assert!(g.is_sparse() && g.n_cells() <= pts.len());
        assert_eq!(via_grid(&pts, 0.3), brute(&pts, 0.3));
        // two legitimate clusters far apart: both keep small buckets
        let mut two = random_points(300, 22, 0.0, 3.0);
        two.extend(random_points(300, 23, 5e6, 5e6 + 3.0));
        assert_eq!(via_grid(&two, 0.4), brute(&two, 0.4));
    }

    #[test]
    fn f32_pairs_at_the_radius_far_from_the_origin_are_found() {
        // 3000 pairs just inside the radius (by the f32 distance test), spread over 1.7e4 cells:
        // cell coordinates rounded in f32 would put some of them two cells apart.
        let r = 0.3f32;
        let mut pts = vec![Vec2::ZERO];
        let mut s = 71u64;
        for _ in 0..3000 {
            let a = Vec2::new(
                uniform(&mut s, 10.0, 5000.0) as f32,
                uniform(&mut s, 10.0, 5000.0) as f32,
            );
            let mut b = Vec2::new(a.x + r * 1.0001, a.y);
            while (a - b).length_squared() >= r * r {
                b.x = f32::from_bits(b.x.to_bits() - 1);
            }
            pts.push(a);
            pts.push(b);
        }
        let found = via_grid(&pts, r);
        let want = brute(&pts, r);
        let missed = (0..pts.len()).filter(|&i| found[i] != want[i]).count();
        assert_eq!(missed, 0);
    }

    #[test]
    fn neighbours_equal_brute_force_f32() {
        let pts: Vec<Vec2> = random_points(500, 31, -1.0, 2.0)
            .into_iter()
            .map(|p| p.as_vec2())
            .collect();
        assert_eq!(via_grid(&pts, 0.25f32), brute(&pts, 0.25f32));
    }

    #[test]
    fn sorted_order_is_independent_of_input_order_and_threads() {
        let pts = random_points(2000, 41, 0.0, 10.0);
        let sorted_positions = |pts: &[DVec2], threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut g = CellGrid::new(0.5);
                // the tie is the particle's identity, which travels with it
                let tie: Vec<u32> = pts.iter().map(|p| (p.x * 1e6) as u32).collect();
                g.build(pts, &tie);
                (0..pts.len()).map(|s| pts[g.source(s)]).collect::<Vec<_>>()
            })
        };
        let a = sorted_positions(&pts, 1);
        let mut rev = pts.clone();
        rev.reverse();
        assert_eq!(a, sorted_positions(&rev, 2));
        assert_eq!(a, sorted_positions(&pts, 2));
    }

    #[test]
    fn permute_and_cells_are_consistent() {
        let pts = random_points(1000, 51, 0.0, 6.0);
        let mut g = CellGrid::new(0.4);
        g.build(&pts, &(0..1000).collect::<Vec<_>>());
        let mut sorted = Vec::new();
        g.permute(&pts, &mut sorted);
        // sorted by (row, column)
        for w in sorted.windows(2) {
            let (a, b) = (g.cell_coords(w[0]), g.cell_coords(w[1]));
            assert!((a.1, a.0) <= (b.1, b.0));
        }
        // a permutation: every input index appears once
        let mut seen: Vec<usize> = (0..1000).map(|s| g.source(s)).collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..1000).collect::<Vec<_>>());
    }

    #[test]
    fn periodic_neighbours_equal_brute_force_minimum_image() {
        for (px, py) in [(true, false), (false, true), (true, true)] {
            let (lo, period) = (-1.0, 6.0);
            let mut s = 91u64;
            let pts: Vec<DVec2> = (0..600)
                .map(|_| {
                    DVec2::new(
                        uniform(&mut s, lo, lo + period),
                        uniform(&mut s, lo, lo + period),
                    )
                })
                .collect();
            let r = 0.7;
            let mut g: CellGrid<f64> = CellGrid::new(r);
            if px {
                g.set_periodic(0, lo, period);
            }
            if py {
                g.set_periodic(1, lo, period);
            }
            g.build(&pts, &(0..600).collect::<Vec<_>>());
            let image = |d: DVec2| {
                let w = |v: f64, on: bool| {
                    if !on {
                        v
                    } else if v > 3.0 {
                        v - 6.0
                    } else if v < -3.0 {
                        v + 6.0
                    } else {
                        v
                    }
                };
                DVec2::new(w(d.x, px), w(d.y, py))
            };
            for i in 0..pts.len() {
                let mut got = Vec::new();
                g.for_each_block_range::<true>(pts[i], |a, b, img: DVec2| {
                    for slot in a..b {
                        let j = g.source(slot);
                        let d = img - pts[j];
                        if d.length_squared() < r * r {
                            assert!((d - image(pts[i] - pts[j])).length() < 1e-12);
                            assert_eq!(g.min_image_diff(pts[i], pts[j]), d);
                            got.push(j);
                        }
                    }
                });
                got.sort_unstable();
                let want: Vec<usize> = (0..pts.len())
                    .filter(|&j| image(pts[i] - pts[j]).length_squared() < r * r)
                    .collect();
                assert_eq!(got, want, "periodic {px} {py}, point {i}");
            }
        }
    }

    #[test]
    fn block_bits_never_hide_a_neighbour() {
        // walls-like points (a ring) in a dense and in a sparse grid (a far point forces it)
        let mut ring: Vec<DVec2> = (0..400)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 400.0;
                DVec2::new(10.0 + 8.0 * a.cos(), 10.0 + 8.0 * a.sin())
            })
            .collect();
        for far in [None, Some(DVec2::new(3e3, 2e3))] {
            if let Some(p) = far {
                ring.push(p);
            }
            let mut g = CellGrid::new(0.5);
            g.build(&ring, &(0..ring.len() as u32).collect::<Vec<_>>());
            g.mark_blocks();
            assert_eq!(g.is_sparse(), far.is_some());
            let queries = random_points(5000, 81, -2.0, 22.0);
            let mut skipped = 0;
            for q in queries {
                let near = ring.iter().any(|p| (*p - q).length_squared() < 0.25);
                if !g.block_has_points(q) {
                    assert!(!near, "{q} has a neighbour but was skipped");
                    skipped += 1;
                }
            }
            assert!(
                skipped > 2000,
                "the bits must skip the empty inside ({skipped})"
            );
        }
    }

    #[test]
    fn rows_span_covers_the_box() {
        let pts = random_points(800, 61, 0.0, 8.0);
        let mut g = CellGrid::new(0.5);
        g.build(&pts, &(0..800).collect::<Vec<_>>());
        let (lo, hi) = (DVec2::new(2.0, 3.0), DVec2::new(5.0, 4.5));
        let span = g.rows_span(lo, hi);
        for s in 0..800 {
            let p = pts[g.source(s)];
            if p.cmpge(lo).all() && p.cmple(hi).all() {
                assert!(span.contains(&s));
            }
        }
        assert!(g
            .rows_span(DVec2::new(20.0, 20.0), DVec2::new(21.0, 21.0))
            .is_empty());
    }
}
