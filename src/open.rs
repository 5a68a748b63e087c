//! Open boundaries: outlets that remove the fluid particles entering them, emitters that feed
//! rows of new particles in, and the stable ids that keep the fluid arrays meaningful while
//! particles come and go.
//!
//! An emitter is a line segment with a velocity that crosses it. It emits a row of particles
//! on the line, one spacing apart along it, moving at the velocity; the next row follows once
//! the last one has moved one spacing on across the line, placed exactly one spacing behind it
//! (ahead of the line by what the last row moved beyond one spacing), so that the emitted
//! fluid is a lattice of the spacing whatever the time step.
//!
//! The rows within `depth` (one support radius) of the line are the emitter's buffer: they
//! take part in every phase as fluid (density, pressure, forces on their neighbours) but move
//! at the emitter's velocity whatever force they feel, as the inflow buffer layers of open
//! boundaries in SPH do (Lastiwka, Basa & Quinlan 2009, "Permeable and non-reflecting boundary
//! conditions in SPH", Int. J. Numer. Meth. Fluids 61; Tafuni et al. 2018, "A versatile
//! algorithm for the treatment of open boundary conditions in SPH GPU models", CMAME 342).
//! A row leaves the buffer, as ordinary fluid, once it is one support radius past the line:
//! by then it has fluid all round it (the buffer behind), so the free fluid never meets a
//! row with half its neighbourhood missing, and the inflow is exactly rows x particles per
//! row per spacing / speed, whatever pressure the fluid ahead has (a row that met it freely
//! would be pushed back by the hydrostatic pressure of the fluid it feeds, and stall).

use crate::error::SphError;
use std::borrow::Cow;
use std::ops::Range;

/// An emitting line: rows of particles on the segment `start`..`end`, `spacing` apart along
/// it, moving at `velocity` (world coordinates).
#[derive(Clone, Debug, PartialEq)]
pub struct Emitter {
    /// One end of the line.
    pub start: [f64; 2],
    /// The other end.
    pub end: [f64; 2],
    /// The emitted particles' velocity (its component across the line is positive).
    pub velocity: [f64; 2],
    /// Spacing of the particles along the line and of the rows across it.
    pub spacing: f64,
    /// How far past the line a row moves at the emitter's velocity (the buffer's depth).
    pub depth: f64,
    /// The rows in the buffer, oldest first: their ids and how far past the line they are.
    pub rows: Vec<Row>,
}

/// A row of emitted particles in its emitter's buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The row's ids.
    pub ids: Range<u64>,
    /// How far past the line it is, along the normal.
    pub across: f64,
}

impl Emitter {
    /// An emitter, checked: a line of positive length (or a point, which emits one particle
    /// per row), a finite velocity that crosses it, a positive spacing, a buffer `depth`. No
    /// rows until the world emits the first.
    pub fn new(
        start: [f64; 2],
        end: [f64; 2],
        velocity: [f64; 2],
        spacing: f64,
        depth: f64,
    ) -> Result<Self, SphError> {
        for (name, p) in [("start", start), ("end", end), ("velocity", velocity)] {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(SphError::invalid(
                    name,
                    format!("must be two finite numbers, got {p:?}"),
                ));
            }
        }
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(SphError::invalid(
                "spacing",
                format!("must be positive and finite, got {spacing}"),
            ));
        }
        let e = Self {
            start,
            end,
            velocity,
            spacing,
            depth,
            rows: Vec::new(),
        };
        let speed = velocity[0].hypot(velocity[1]);
        let across = dot(velocity, e.normal());
        // a velocity within 1 degree of the line's direction would take 57 x longer per row
        // than its speed says, and emit rows that overlap the last sideways
        if !(speed > 0.0 && across >= speed * 1f64.to_radians().sin()) {
            return Err(SphError::invalid(
                "velocity",
                format!(
                    "must cross the line from {start:?} to {end:?} (its component across the \
                     line is {across}, its speed {speed})"
                ),
            ));
        }
        Ok(e)
    }

    /// The unit normal of the line along which the rows move (towards the velocity's side;
    /// for a point, the velocity's direction).
    pub fn normal(&self) -> [f64; 2] {
        let d = [self.end[0] - self.start[0], self.end[1] - self.start[1]];
        let len = d[0].hypot(d[1]);
        let v = self.velocity;
        if len == 0.0 {
            let s = v[0].hypot(v[1]);
            return if s > 0.0 {
                [v[0] / s, v[1] / s]
            } else {
                [0.0, 0.0]
            };
        }
        let n = [-d[1] / len, d[0] / len];
        if dot(n, v) < 0.0 {
            [-n[0], -n[1]]
        } else {
            n
        }
    }

    /// The row's points on the line: floor(length / spacing) of them (at least one), spacing
    /// apart and centred on the line, so that a line as long as a channel is wide puts them at
    /// the lattice's positions (half a spacing from each end).
    pub fn points(&self) -> Vec<[f64; 2]> {
        let d = [self.end[0] - self.start[0], self.end[1] - self.start[1]];
        let len = d[0].hypot(d[1]);
        let n = ((len / self.spacing) * (1.0 + 1e-12)).floor().max(1.0) as usize;
        let (u, first) = if len > 0.0 {
            let u = [d[0] / len, d[1] / len];
            (u, 0.5 * (len - (n - 1) as f64 * self.spacing))
        } else {
            ([0.0, 0.0], 0.0)
        };
        (0..n)
            .map(|k| {
                let s = first + k as f64 * self.spacing;
                [self.start[0] + s * u[0], self.start[1] + s * u[1]]
            })
            .collect()
    }

    /// The speed across the line.
    pub fn speed_across(&self) -> f64 {
        dot(self.velocity, self.normal())
    }

    /// Moves the buffer's rows on by dt at the emitter's velocity; returns how many of the
    /// oldest rows have left the buffer (they are dropped from it).
    pub fn advance(&mut self, dt: f64) -> usize {
        let step = self.speed_across() * dt;
        for r in &mut self.rows {
            r.across += step;
        }
        let gone = self
            .rows
            .iter()
            .take_while(|r| r.across >= self.depth)
            .count();
        self.rows.drain(..gone);
        gone
    }

    /// The offsets across the line of the rows to emit now, the earliest first: one row one
    /// spacing behind the last each time it has moved a spacing (several if it moved several
    /// in one step), or one on the line without a row in the buffer.
    pub fn offsets(&self) -> Vec<f64> {
        let mut out = Vec::new();
        let mut d = self.rows.last().map_or(self.spacing, |r| r.across);
        while d >= self.spacing && out.len() < 1024 {
            d -= self.spacing;
            out.push(d);
        }
        out
    }
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// An outlet: the box whose fluid particles are removed at the end of each step.
#[derive(Clone, Debug, PartialEq)]
pub struct Outlet {
    /// Lower corner (world coordinates).
    pub lower: [f64; 2],
    /// Upper corner.
    pub upper: [f64; 2],
    /// Particles it has removed.
    pub removed: u64,
}

impl Outlet {
    /// An outlet, checked: finite corners, lower below upper on both axes.
    pub fn new(lower: [f64; 2], upper: [f64; 2]) -> Result<Self, SphError> {
        for (name, p) in [("lower", lower), ("upper", upper)] {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(SphError::invalid(
                    name,
                    format!("must be two finite numbers, got {p:?}"),
                ));
            }
        }
        if !(lower[0] < upper[0] && lower[1] < upper[1]) {
            return Err(SphError::invalid(
                "upper",
                format!("must be above lower on both axes, got lower {lower:?}, upper {upper:?}"),
            ));
        }
        Ok(Self {
            lower,
            upper,
            removed: 0,
        })
    }
}

/// The stable ids of the live fluid particles, by insertion rank (ascending: ids are handed
/// out in order and never reused, so the order of ranks is the order of ids), and the counts
/// of particles removed and emitted. While no particle has been removed the ids are the ranks,
/// 0..next, and are not stored: a closed world pays nothing for them (8 bytes a particle).
#[derive(Clone, Debug)]
pub struct Ids {
    /// The ids by rank once they differ from the ranks; empty while `dense`.
    ids: Vec<u64>,
    /// The live particles' ids are 0..next.
    dense: bool,
    next: u64,
    /// Particles removed so far (outlets, and the domain with `outside = "remove"`).
    pub removed: u64,
    /// Particles emitted so far.
    pub emitted: u64,
}

impl Default for Ids {
    fn default() -> Self {
        Self {
            ids: Vec::new(),
            dense: true,
            next: 0,
            removed: 0,
            emitted: 0,
        }
    }
}

/// Equal ids and counts, however they are stored.
impl PartialEq for Ids {
    fn eq(&self, other: &Self) -> bool {
        (self.next, self.removed, self.emitted) == (other.next, other.removed, other.emitted)
            && self.as_slice() == other.as_slice()
    }
}

impl Ids {
    /// The ids by rank (made from the ranks while they are the ranks).
    pub fn as_slice(&self) -> Cow<'_, [u64]> {
        if self.dense {
            Cow::Owned((0..self.next).collect())
        } else {
            Cow::Borrowed(&self.ids)
        }
    }

    /// The id the next particle gets.
    pub fn next(&self) -> u64 {
        self.next
    }

    /// Ids for `n` new particles (the next ranks).
    pub fn push(&mut self, n: usize) -> Range<u64> {
        let r = self.next..self.next + n as u64;
        if !self.dense {
            self.ids.extend(r.clone());
        }
        self.next = r.end;
        r
    }

    /// The stable id of the particle of rank `rank`.
    pub fn id(&self, rank: u32) -> u64 {
        match self.dense {
            true => rank as u64,
            false => self.ids.get(rank as usize).copied().unwrap_or(rank as u64),
        }
    }

    /// The ranks of the live particles whose ids are in `ids`.
    pub fn ranks(&self, ids: &Range<u64>) -> Range<usize> {
        if self.dense {
            let at = |id: u64| id.min(self.next) as usize;
            return at(ids.start)..at(ids.end);
        }
        self.ids.partition_point(|&i| i < ids.start)..self.ids.partition_point(|&i| i < ids.end)
    }

    /// Drops the ranks flagged in `dead` (one flag per rank); returns each old rank's new
    /// rank (the survivors keep their order).
    pub fn remove(&mut self, dead: &[bool]) -> Vec<u32> {
        if self.dense {
            self.ids = (0..self.next).collect();
            self.dense = false;
        }
        debug_assert_eq!(dead.len(), self.ids.len());
        let mut new_rank = Vec::with_capacity(dead.len());
        let mut next = 0u32;
        for &d in dead {
            new_rank.push(next);
            next += u32::from(!d);
        }
        let mut k = 0;
        self.ids.retain(|_| {
            k += 1;
            !dead[k - 1]
        });
        self.removed += (dead.len() - self.ids.len()) as u64;
        new_rank
    }

    /// Restores saved ids (strictly ascending, below `next`, one per live particle `n`) and
    /// counts. On error nothing changes.
    pub fn restore(
        &mut self,
        ids: &[u64],
        next: u64,
        removed: u64,
        emitted: u64,
        n: usize,
    ) -> Result<(), SphError> {
        if ids.len() != n {
            return Err(SphError::invalid(
                "fluid_ids",
                format!("has {} ids for {n} fluid particles", ids.len()),
            ));
        }
        if let Some(w) = ids.windows(2).find(|w| w[0] >= w[1]) {
            return Err(SphError::invalid(
                "fluid_ids",
                format!("must be strictly ascending, got {} then {}", w[0], w[1]),
            ));
        }
        if ids.last().is_some_and(|&l| l >= next) {
            return Err(SphError::invalid(
                "next_id",
                format!("must be above every id, got {next} with id {}", ids[n - 1]),
            ));
        }
        // strictly ascending, n of them, all below next = n: exactly 0..n, kept as ranks
        self.dense = ids.len() as u64 == next;
        self.ids = if self.dense { Vec::new() } else { ids.to_vec() };
        self.next = next;
        self.removed = removed;
        self.emitted = emitted;
        Ok(())
    }
}

/// Keeps the elements of `v` whose flag in `keep` is set, in order.
pub fn retain_flagged<X>(v: &mut Vec<X>, keep: &[bool]) {
    let mut k = 0;
    v.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_spans_the_line_at_the_lattice_positions() {
        let e = Emitter::new([0.0, 0.0], [0.0, 1.0], [2.0, 0.5], 0.25, 1.0).unwrap();
        let p = e.points();
        assert_eq!(p.len(), 4);
        for (k, q) in p.iter().enumerate() {
            assert!((q[1] - (0.125 + 0.25 * k as f64)).abs() < 1e-15 && q[0] == 0.0);
        }
        assert_eq!(e.normal(), [1.0, 0.0]);
        // the other way round the normal still follows the velocity
        let back = Emitter::new([0.0, 1.0], [0.0, 0.0], [2.0, 0.5], 0.25, 1.0).unwrap();
        assert_eq!(back.normal(), [1.0, 0.0]);
        // a point emits one particle per row
        let dot = Emitter::new([1.0, 1.0], [1.0, 1.0], [0.0, -3.0], 0.1, 1.0).unwrap();
        assert_eq!(dot.points(), vec![[1.0, 1.0]]);
        assert_eq!(dot.normal(), [0.0, -1.0]);
    }

    #[test]
    fn rows_follow_one_spacing_behind_the_last() {
        let mut e = Emitter::new([0.0, 0.0], [0.0, 1.0], [1.0, 0.0], 0.1, 0.25).unwrap();
        assert_eq!(e.offsets(), vec![0.0]);
        let row = |across| Row { ids: 0..1, across };
        e.rows = vec![row(0.099)];
        assert!(e.offsets().is_empty());
        e.rows = vec![row(0.13)];
        let one = e.offsets();
        assert_eq!(one.len(), 1);
        assert!((one[0] - 0.03).abs() < 1e-15);
        e.rows = vec![row(0.25)];
        let two = e.offsets();
        assert_eq!(two.len(), 2);
        assert!((two[0] - 0.15).abs() < 1e-15 && (two[1] - 0.05).abs() < 1e-15);
        // rows leave the buffer one depth past the line
        e.rows = vec![row(0.2), row(0.1), row(0.0)];
        assert_eq!(e.advance(0.06), 1);
        assert_eq!(e.rows.len(), 2);
        assert!((e.rows[0].across - 0.16).abs() < 1e-15);
    }

    #[test]
    fn bad_emitters_and_outlets_are_named() {
        let name = |r: Result<Emitter, SphError>| match r {
            Err(SphError::InvalidArgument { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(
            name(Emitter::new([0.0, 0.0], [1.0, 0.0], [1.0, 0.0], 0.1, 1.0)),
            "velocity"
        );
        assert_eq!(
            name(Emitter::new([0.0, 0.0], [1.0, 0.0], [0.0, 0.0], 0.1, 1.0)),
            "velocity"
        );
        assert_eq!(
            name(Emitter::new(
                [0.0, f64::NAN],
                [1.0, 0.0],
                [0.0, 1.0],
                0.1,
                1.0
            )),
            "start"
        );
        assert_eq!(
            name(Emitter::new([0.0, 0.0], [1.0, 0.0], [0.0, 1.0], 0.0, 1.0)),
            "spacing"
        );
        assert!(Outlet::new([0.0, 0.0], [1.0, 0.0]).is_err());
        assert!(Outlet::new([0.0, 0.0], [1.0, 1.0]).is_ok());
    }

    #[test]
    fn removal_keeps_the_survivors_in_order() {
        let mut ids = Ids::default();
        assert_eq!(ids.push(5), 0..5);
        let new_rank = ids.remove(&[false, true, false, true, false]);
        assert_eq!(*ids.as_slice(), [0, 2, 4]);
        assert_eq!(new_rank[0], 0);
        assert_eq!(new_rank[2], 1);
        assert_eq!(new_rank[4], 2);
        assert_eq!(ids.removed, 2);
        assert_eq!(ids.push(2), 5..7);
        assert_eq!(ids.ranks(&(4..6)), 2..4);
        assert_eq!(ids.id(3), 5);
        assert!(ids.restore(&[3, 2], 9, 0, 0, 2).is_err());
        assert!(ids.restore(&[2, 3], 3, 0, 0, 2).is_err());
        assert!(ids.restore(&[2, 3], 4, 1, 0, 2).is_ok());
        assert_eq!(*ids.as_slice(), [2, 3]);
    }

    #[test]
    fn ids_that_are_the_ranks_are_not_stored_and_read_alike() {
        // the same history, once kept as ranks (no removal) and once stored (a restore of
        // ids that are not 0..next, then one of ids that are): equal in every answer
        let mut dense = Ids::default();
        dense.push(4);
        dense.push(3);
        assert!(dense.ids.is_empty());
        assert_eq!(*dense.as_slice(), [0, 1, 2, 3, 4, 5, 6]);
        assert_eq!((dense.id(5), dense.next()), (5, 7));
        assert_eq!(dense.ranks(&(2..5)), 2..5);
        assert_eq!(dense.ranks(&(5..40)), 5..7);
        let mut stored = Ids::default();
        assert!(stored.restore(&[1, 2], 3, 1, 0, 2).is_ok());
        assert!(!stored.ids.is_empty());
        assert!(stored.restore(&[0, 1, 2, 3], 4, 0, 0, 4).is_ok());
        assert!(
            stored.ids.is_empty(),
            "0..next restored: kept as ranks again"
        );
        stored.push(3);
        assert_eq!(stored, dense);
        // the first removal stores them
        let new_rank = dense.remove(&[true, false, false, false, false, false, true]);
        assert_eq!(*dense.as_slice(), [1, 2, 3, 4, 5]);
        assert_eq!((new_rank[1], new_rank[6]), (0, 5));
        assert_eq!(dense.ranks(&(2..5)), 1..4);
        assert_eq!(dense.removed, 2);
        assert_ne!(stored, dense);
    }
}
