//! Particle sampling of scene geometry: fluid blocks, the seed's tank walls, and the walls and
//! solid obstacles of scene files (polylines and polygons).

use std::collections::HashMap;

use crate::error::SphError;
use crate::particles::MAX_PARTICLES;

/// Number of lattice steps of `dx` in `length`, when `length` is a whole multiple of `dx`.
fn steps(length: f64, dx: f64, name: &'static str) -> Result<usize, SphError> {
    if !(length.is_finite() && length > 0.0) {
        return Err(SphError::invalid(
            name,
            format!("must be positive and finite, got {length}"),
        ));
    }
    let n = length / dx;
    let r = n.round();
    if (n - r).abs() > 1e-6 * r.max(1.0) || r < 1.0 {
        return Err(SphError::invalid(
            name,
            format!("{length} is not a whole multiple of the spacing {dx} ({n} spacings)"),
        ));
    }
    if r > 1e8 {
        return Err(SphError::invalid(
            name,
            format!("{length} is over 1e8 spacings of {dx}"),
        ));
    }
    Ok(r as usize)
}

fn check_spacing(dx: f64) -> Result<(), SphError> {
    if dx.is_finite() && dx > 0.0 {
        Ok(())
    } else {
        Err(SphError::invalid(
            "spacing",
            format!("must be positive and finite, got {dx}"),
        ))
    }
}

/// The square lattice of spacing `dx` that fills the box [lo, lo + size]: one particle at the
/// centre of each dx x dx cell, (lo.x + (i + 1/2) dx, lo.y + (j + 1/2) dx), row by row. The box
/// sides must be whole multiples of dx. With dx = 0.5 in unit cells this is the seed's 2 x 2
/// particles per cell at offsets 0.25 and 0.75.
pub fn lattice(lo: [f64; 2], size: [f64; 2], dx: f64) -> Result<Vec<[f64; 2]>, SphError> {
    check_spacing(dx)?;
    if !(lo[0].is_finite() && lo[1].is_finite()) {
        return Err(SphError::invalid("lower", "must be finite"));
    }
    let nx = steps(size[0], dx, "size")?;
    let ny = steps(size[1], dx, "size")?;
    let n = nx
        .checked_mul(ny)
        .filter(|&n| n <= MAX_PARTICLES)
        .ok_or_else(|| {
            SphError::invalid(
                "size",
                format!("{nx} x {ny} particles is over the limit of {MAX_PARTICLES}"),
            )
        })?;
    let mut out = Vec::with_capacity(n);
    for j in 0..ny {
        for i in 0..nx {
            out.push([lo[0] + (i as f64 + 0.5) * dx, lo[1] + (j as f64 + 0.5) * dx]);
        }
    }
    Ok(out)
}

/// The walls of the box [lo, lo + size] as in the seed's initScene: `layers` layers of
/// particles of spacing dx lining the inside of the box, on the lattice of [`lattice`]: the
/// floor and roof span the whole width, the side walls the height between them. With
/// `layers = 1` and dx = 0.5 this is exactly the seed's single layer at 0.25 from each edge.
pub fn box_walls(
    lo: [f64; 2],
    size: [f64; 2],
    dx: f64,
    layers: usize,
) -> Result<Vec<[f64; 2]>, SphError> {
    check_spacing(dx)?;
    if !(lo[0].is_finite() && lo[1].is_finite()) {
        return Err(SphError::invalid("lower", "must be finite"));
    }
    let nx = steps(size[0], dx, "size")?;
    let ny = steps(size[1], dx, "size")?;
    if layers == 0 {
        return Err(SphError::invalid("layers", "must be at least 1"));
    }
    // at least one free lattice row and column inside (no overflow: layers < n / 2 first)
    if layers >= nx.div_ceil(2) || layers >= ny.div_ceil(2) {
        return Err(SphError::invalid(
            "layers",
            format!(
                "{layers} layers of {dx} leave no room inside a {} x {} box",
                size[0], size[1]
            ),
        ));
    }
    if 2 * layers * (nx + ny) > MAX_PARTICLES {
        return Err(SphError::invalid(
            "size",
            format!("the walls would exceed {MAX_PARTICLES} particles"),
        ));
    }
    let at = |i: usize, j: usize| [lo[0] + (i as f64 + 0.5) * dx, lo[1] + (j as f64 + 0.5) * dx];
    let mut out = Vec::with_capacity(2 * layers * (nx + ny));
    for l in 0..layers {
        for i in 0..nx {
            out.push(at(i, l)); // floor
            out.push(at(i, ny - 1 - l)); // roof
        }
    }
    for j in layers..ny - layers {
        for l in 0..layers {
            out.push(at(l, j)); // left wall
            out.push(at(nx - 1 - l, j)); // right wall
        }
    }
    Ok(out)
}

/// How far from the origin, in spacings, a polyline or polygon point may lie. Far below 2^50,
/// so that x / spacing is exact to well under a cell: the de-duplication grid of
/// [`polyline`] then finds every near neighbour in the 3 x 3 cells around a point, and the
/// lattice of [`polygon`] (anchored at the origin) keeps its spacing.
const MAX_SPACINGS_FROM_ORIGIN: f64 = 1e12;

/// Checks a polyline's or polygon's vertices: at least `min` of them, finite, and within
/// [`MAX_SPACINGS_FROM_ORIGIN`] spacings of the origin.
fn check_points(points: &[[f64; 2]], spacing: f64, min: usize, what: &str) -> Result<(), SphError> {
    if points.len() < min {
        return Err(SphError::invalid(
            "points",
            format!("{what} needs at least {min} points, got {}", points.len()),
        ));
    }
    for (i, p) in points.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(SphError::invalid(
                "points",
                format!("point {i} ({}, {}) is not finite", p[0], p[1]),
            ));
        }
        if p[0].abs().max(p[1].abs()) / spacing > MAX_SPACINGS_FROM_ORIGIN {
            return Err(SphError::invalid(
                "points",
                format!(
                    "point {i} ({}, {}) is over {MAX_SPACINGS_FROM_ORIGIN:e} spacings of \
                     {spacing} from the origin",
                    p[0], p[1]
                ),
            ));
        }
    }
    Ok(())
}

/// Greedy thinning: a point is kept when no point kept before it lies within `radius`
/// (hypot of the coordinate differences <= radius), in the order the points are offered.
/// A hash grid of cells of side 2 radius finds the candidates: a point within `radius` of p
/// lies in the 3 x 3 cells around p's, with half a cell to spare against the rounding of
/// x / cell. Each cell holds a linked list of its kept points. (The map is only looked up,
/// never iterated, so its random hasher does not change the result.)
struct Thinning {
    radius: f64,
    cell: f64,
    kept: Vec<[f64; 2]>,
    /// Per kept point, the next kept point of its cell (`usize::MAX` ends the list).
    next: Vec<usize>,
    /// Per occupied cell, its most recently kept point.
    head: HashMap<(i64, i64), usize>,
}

impl Thinning {
    fn new(radius: f64, capacity: usize) -> Self {
        Thinning {
            radius,
            cell: 2.0 * radius,
            kept: Vec::with_capacity(capacity),
            next: Vec::with_capacity(capacity),
            head: HashMap::new(),
        }
    }

    /// Keeps p unless a kept point q lies within the radius, hypot(q - p) <= radius (the
    /// coordinates are within 2^50 cells of the origin: the cell index does not saturate).
    fn offer(&mut self, p: [f64; 2]) {
        let cx = (p[0] / self.cell).floor() as i64;
        let cy = (p[1] / self.cell).floor() as i64;
        for dy in -1..=1 {
            for dx in -1..=1 {
                let mut k = self.head.get(&(cx + dx, cy + dy)).copied();
                while let Some(i) = k {
                    let q = self.kept[i];
                    if (q[0] - p[0]).hypot(q[1] - p[1]) <= self.radius {
                        return;
                    }
                    k = Some(self.next[i]).filter(|&n| n != usize::MAX);
                }
            }
        }
        let i = self.kept.len();
        self.next
            .push(self.head.insert((cx, cy), i).unwrap_or(usize::MAX));
        self.kept.push(p);
    }
}

/// Wall particles along the polyline through `points` (at least 2 vertices, in length
/// units): `layers` rows of particles at (l + 1/2) `spacing` to the left of the direction of
/// travel (l = 0 .. layers - 1), so that the polyline is the wall's fluid-side face when the
/// fluid lies to its right. Each segment of length L is split into k = max(1, round(L /
/// spacing)) equal parts (round half to even) with a particle at the middle of each;
/// zero-length segments are skipped. The rows are listed segment by segment, layer by layer,
/// and a point within spacing / 2 of one kept before it (at the joints) is dropped.
///
/// The arithmetic is that of the NumPy implementation this replaces, operation for
/// operation, so scene files give the same particles bit for bit.
pub fn polyline(
    points: &[[f64; 2]],
    spacing: f64,
    layers: usize,
) -> Result<Vec<[f64; 2]>, SphError> {
    check_spacing(spacing)?;
    if layers == 0 {
        return Err(SphError::invalid("layers", "must be at least 1"));
    }
    check_points(points, spacing, 2, "a polyline")?;
    // First the segments and the particle count, to refuse a huge wall before allocating.
    let mut segments = Vec::with_capacity(points.len() - 1);
    let mut total = 0usize;
    for (i, w) in points.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let length = d[0].hypot(d[1]);
        if length == 0.0 {
            continue;
        }
        // Python's round(): ties to even (an overflowed, infinite length is refused here)
        let parts = (length / spacing).round_ties_even();
        if parts > MAX_PARTICLES as f64 {
            return Err(SphError::invalid(
                "points",
                format!("segment {i} is {length} long: over {MAX_PARTICLES} spacings of {spacing}"),
            ));
        }
        let k = (parts as usize).max(1);
        total = k
            .checked_mul(layers)
            .and_then(|n| n.checked_add(total))
            .filter(|&n| n <= MAX_PARTICLES)
            .ok_or_else(|| {
                SphError::invalid(
                    "points",
                    format!("the wall would exceed {MAX_PARTICLES} particles"),
                )
            })?;
        segments.push((a, d, length, k));
    }
    let mut thin = Thinning::new(0.5 * spacing, total);
    for (a, d, length, k) in segments {
        let t = [d[0] / length, d[1] / length];
        let normal = [-t[1], t[0]]; // the unit normal to the left of travel
        for layer in 0..layers {
            let depth = layer as f64 + 0.5;
            let offset = [normal[0] * depth * spacing, normal[1] * depth * spacing];
            for i in 0..k {
                let s = (i as f64 + 0.5) / k as f64;
                thin.offer([a[0] + s * d[0] + offset[0], a[1] + s * d[1] + offset[1]]);
            }
        }
    }
    Ok(thin.kept)
}

/// NumPy's `np.arange(start, stop, step)` for floats, bit for bit: ceil((stop - start) /
/// step) values start, start + step, then start + i ((start + step) - start) (NumPy's fill
/// loop), which is not always start + i step. The caller has bounded the count.
fn arange(start: f64, stop: f64, step: f64) -> Vec<f64> {
    let len = ((stop - start) / step).ceil();
    if len.is_nan() || len <= 0.0 {
        return Vec::new();
    }
    let next = start + step;
    let delta = next - start;
    (0..len as usize)
        .map(|i| match i {
            0 => start,
            1 => next,
            _ => start + i as f64 * delta,
        })
        .collect()
}

/// Even-odd ray casting: whether p lies inside the polygon (closed from the last vertex back
/// to the first). The crossing abscissa is computed only for edges that straddle p's height.
fn inside(p: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let mut inside = false;
    for (i, &[x1, y1]) in poly.iter().enumerate() {
        let [x2, y2] = poly[(i + 1) % poly.len()];
        if (y1 > p[1]) != (y2 > p[1]) {
            let xc = x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1);
            if p[0] < xc {
                inside = !inside;
            }
        }
    }
    inside
}

/// The distance from p to the polygon's edges (closed), as the NumPy implementation computed
/// it. Its dot products went through OpenBLAS, whose x86-64 kernels fuse the last
/// multiply-add: `(points - a) @ ab` (dgemv) gives fma(q0, ab0, q1 ab1) for two or more
/// points, but fma(q1, ab1, q0 ab0) for a single point (NumPy calls ddot then), and `ab @ ab`
/// (ddot) gives fma(ab1, ab1, ab0 ab0). A NaN propagates as in np.minimum.
fn edge_distance(p: [f64; 2], poly: &[[f64; 2]], single: bool) -> f64 {
    let mut d = f64::INFINITY;
    for (i, &a) in poly.iter().enumerate() {
        let b = poly[(i + 1) % poly.len()];
        let ab = [b[0] - a[0], b[1] - a[1]];
        let q = [p[0] - a[0], p[1] - a[1]];
        let along = if single {
            q[1].mul_add(ab[1], q[0] * ab[0])
        } else {
            q[0].mul_add(ab[0], q[1] * ab[1])
        };
        let len2 = ab[1].mul_add(ab[1], ab[0] * ab[0]);
        let len2 = if 1e-300 > len2 { 1e-300 } else { len2 }; // Python's max(len2, 1e-300)
        let t = (along / len2).clamp(0.0, 1.0);
        let r = (p[0] - (a[0] + t * ab[0])).hypot(p[1] - (a[1] + t * ab[1]));
        d = if d.is_nan() || r.is_nan() {
            f64::NAN
        } else {
            d.min(r)
        };
    }
    d
}

/// Solid-obstacle particles: the points of the lattice of spacing `spacing` anchored at the
/// origin (cell centres ((i + 1/2) spacing, (j + 1/2) spacing)) that lie inside the polygon
/// `points` (at least 3 vertices, in length units, either orientation, closed from the last
/// vertex back to the first; even-odd rule), row by row from the bottom. With `layers`, only
/// those within `layers` spacings of its edges: a hollow solid whose wall is that thick.
///
/// The arithmetic is that of the NumPy implementation this replaces, operation for
/// operation (see [`arange`] and [`edge_distance`]), so scene files give the same particles
/// bit for bit.
pub fn polygon(
    points: &[[f64; 2]],
    spacing: f64,
    layers: Option<usize>,
) -> Result<Vec<[f64; 2]>, SphError> {
    check_spacing(spacing)?;
    if layers == Some(0) {
        return Err(SphError::invalid(
            "layers",
            "must be at least 1 (or None to fill)",
        ));
    }
    check_points(points, spacing, 3, "a polygon")?;
    let (mut min, mut max) = (points[0], points[0]);
    for p in points {
        for c in 0..2 {
            min[c] = min[c].min(p[c]);
            max[c] = max[c].max(p[c]);
        }
    }
    // the lattice cells covering the bounding box
    let lo = [0, 1].map(|c| (min[c] / spacing).floor() * spacing);
    let hi = [0, 1].map(|c| (max[c] / spacing).ceil() * spacing);
    let cells = [0, 1].map(|c| ((hi[c] - lo[c]) / spacing).ceil());
    if cells[0] * cells[1] > MAX_PARTICLES as f64 {
        return Err(SphError::invalid(
            "points",
            format!(
                "the polygon's bounding box spans {} x {} lattice cells of {spacing}, over the \
                 limit of {MAX_PARTICLES}",
                cells[0], cells[1]
            ),
        ));
    }
    let half = 0.5 * spacing;
    let xs: Vec<f64> = arange(lo[0], hi[0], spacing)
        .iter()
        .map(|x| x + half)
        .collect();
    let ys: Vec<f64> = arange(lo[1], hi[1], spacing)
        .iter()
        .map(|y| y + half)
        .collect();
    let single = xs.len() * ys.len() == 1;
    let reach = layers.map(|l| l as f64 * spacing);
    let mut out = Vec::new();
    for &y in &ys {
        for &x in &xs {
            let p = [x, y];
            if inside(p, points) && reach.is_none_or(|r| edge_distance(p, points, single) <= r) {
                out.push(p);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_walls_single_layer() {
        // the seed's initScene for a 4 x 3 tank: floor and roof at y = 0.25 and 2.75 for
        // x = i + 0.25, i + 0.75; side walls at x = 0.25 and 3.75 for y = 0.75 .. 2.25
        let w = box_walls([0.0, 0.0], [4.0, 3.0], 0.5, 1).unwrap();
        let mut got: Vec<(i64, i64)> = w
            .iter()
            .map(|p| ((p[0] * 4.0) as i64, (p[1] * 4.0) as i64))
            .collect();
        got.sort_unstable();
        let mut want = Vec::new();
        for i in 0..4 {
            for o in [1, 3] {
                want.push((4 * i + o, 1));
                want.push((4 * i + o, 11));
            }
        }
        for y in [3, 5, 7, 9] {
            want.push((1, y));
            want.push((15, y));
        }
        want.sort_unstable();
        assert_eq!(got, want);
    }

    #[test]
    fn walls_have_no_duplicates_and_right_count() {
        let w = box_walls([1.0, -2.0], [6.0, 4.0], 0.25, 3).unwrap();
        let (nx, ny, l) = (24, 16, 3);
        assert_eq!(w.len(), 2 * l * nx + 2 * l * (ny - 2 * l));
        let mut keys: Vec<(i64, i64)> = w
            .iter()
            .map(|p| ((p[0] * 8.0) as i64, (p[1] * 8.0) as i64))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), w.len());
    }

    #[test]
    fn lattice_block_seed_offsets() {
        let b = lattice([0.0, 0.0], [1.0, 1.0], 0.5).unwrap();
        assert_eq!(
            b,
            vec![[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]]
        );
    }

    /// The greedy thinning done the slow way, as the seed's Python did: every pair.
    fn thin_brute(points: &[[f64; 2]], radius: f64) -> Vec<[f64; 2]> {
        let mut kept: Vec<[f64; 2]> = Vec::new();
        for &p in points {
            if kept
                .iter()
                .all(|q| (q[0] - p[0]).hypot(q[1] - p[1]) > radius)
            {
                kept.push(p);
            }
        }
        kept
    }

    /// A small fixed-seed generator (xorshift64*), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12
    }

    #[test]
    fn straight_wall_has_length_over_spacing_points_per_layer() {
        // a wall of length 3 along +x with spacing 0.5: 6 points per layer at the middles of
        // the six parts, layer l at (l + 1/2) spacing to the left (+y)
        let w = polyline(&[[1.0, 2.0], [4.0, 2.0]], 0.5, 2).unwrap();
        assert_eq!(w.len(), 12);
        for l in 0..2 {
            for i in 0..6 {
                let want = [1.0 + (i as f64 + 0.5) * 0.5, 2.0 + (l as f64 + 0.5) * 0.5];
                assert!(close(w[6 * l + i], want), "{:?} != {want:?}", w[6 * l + i]);
            }
        }
        // travelled the other way, the layers lie below
        let back = polyline(&[[4.0, 2.0], [1.0, 2.0]], 0.5, 1).unwrap();
        assert_eq!(back.len(), 6);
        assert!(back.iter().all(|p| (p[1] - 1.75).abs() < 1e-12));
    }

    #[test]
    fn segment_parts_round_half_to_even() {
        // 2.5 spacings rounds to 2 parts, 3.5 to 4 (Python's round), 0.2 to at least 1
        assert_eq!(
            polyline(&[[0.0, 0.0], [1.25, 0.0]], 0.5, 1).unwrap().len(),
            2
        );
        assert_eq!(
            polyline(&[[0.0, 0.0], [1.75, 0.0]], 0.5, 1).unwrap().len(),
            4
        );
        assert_eq!(
            polyline(&[[0.0, 0.0], [0.1, 0.0]], 0.5, 1).unwrap().len(),
            1
        );
        // zero-length segments are skipped; all of them give no wall
        assert_eq!(
            polyline(&[[1.0, 1.0], [1.0, 1.0], [3.0, 1.0]], 0.5, 1)
                .unwrap()
                .len(),
            4
        );
        assert!(polyline(&[[1.0, 1.0], [1.0, 1.0]], 0.5, 3)
            .unwrap()
            .is_empty());
    }

    #[test]
    fn l_shaped_wall_has_no_near_duplicates_at_the_corner() {
        let dx = 0.5;
        let w = polyline(&[[0.0, 4.0], [0.0, 0.0], [4.0, 0.0]], dx, 3).unwrap();
        for (i, p) in w.iter().enumerate() {
            for q in &w[..i] {
                assert!(
                    (q[0] - p[0]).hypot(q[1] - p[1]) > 0.5 * dx,
                    "{p:?} near {q:?}"
                );
            }
        }
        // down the left side, then right along the floor: the layers lie to the left of
        // travel, inside the corner, where the second leg's first 3 x 3 points repeat the
        // first leg's last ones and are dropped
        assert!(w.iter().all(|p| p[0] > 0.0 && p[1] > 0.0));
        assert_eq!(w.len(), 2 * 3 * 8 - 3 * 3);
    }

    #[test]
    fn thinning_matches_brute_force() {
        // random clouds, and shuffled lattices whose neighbours sit exactly at the radius
        // (ties are rejected), against the all-pairs scan
        let mut rng = Rng(0x5eed_1234_abcd_0001);
        for case in 0..30 {
            let radius = [0.25, 0.05, 0.185, 1.0 / 6.0][case % 4];
            let pts: Vec<[f64; 2]> = if case % 2 == 0 {
                (0..400)
                    .map(|_| [rng.uniform() * 8.0 - 4.0, rng.uniform() * 8.0 - 4.0])
                    .collect()
            } else {
                let mut lat: Vec<[f64; 2]> = (0..400)
                    .map(|i| [(i % 20) as f64 * radius, (i / 20) as f64 * radius - 1.0])
                    .collect();
                for i in (1..lat.len()).rev() {
                    lat.swap(i, (rng.uniform() * (i + 1) as f64) as usize);
                }
                lat
            };
            let mut grid = Thinning::new(radius, 0);
            for &p in &pts {
                grid.offer(p);
            }
            assert_eq!(grid.kept, thin_brute(&pts, radius), "case {case}");
        }
    }

    #[test]
    fn square_polygon_fills_to_the_lattice_count() {
        let square = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        let filled = polygon(&square, 0.5, None).unwrap();
        assert_eq!(filled, lattice([0.0, 0.0], [4.0, 4.0], 0.5).unwrap());
        // the other orientation and a shifted start vertex give the same points
        let cw = [[0.0, 4.0], [4.0, 4.0], [4.0, 0.0], [0.0, 0.0]];
        assert_eq!(polygon(&cw, 0.5, None).unwrap(), filled);
        // off the lattice: the cell centres inside [0.3, 2.3] x [0.3, 1.3] at spacing 0.5
        // are x in {0.75, 1.25, 1.75, 2.25}, y in {0.75, 1.25}
        let off = polygon(&[[0.3, 0.3], [2.3, 0.3], [2.3, 1.3], [0.3, 1.3]], 0.5, None).unwrap();
        assert_eq!(off.len(), 8);
        assert!(close(off[0], [0.75, 0.75]) && close(off[7], [2.25, 1.25]));
    }

    #[test]
    fn concave_polygon_fills_its_three_squares() {
        // an L of three 2 x 2 squares, spacing 0.5: 3 x 16 points, none in the notch
        let l = [
            [0.0, 0.0],
            [4.0, 0.0],
            [4.0, 2.0],
            [2.0, 2.0],
            [2.0, 4.0],
            [0.0, 4.0],
        ];
        let p = polygon(&l, 0.5, None).unwrap();
        assert_eq!(p.len(), 48);
        assert!(!p.iter().any(|q| q[0] > 2.0 && q[1] > 2.0));
    }

    #[test]
    fn hollow_polygon_keeps_layers_along_the_edges() {
        // an 8 x 8 lattice square: 1 layer leaves the outer ring of 28, 2 layers 48, and 4
        // layers reach the middle (all 64)
        let square = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        let count = |l| polygon(&square, 0.5, Some(l)).unwrap().len();
        assert_eq!((count(1), count(2), count(4)), (28, 48, 64));
        let ring = polygon(&square, 0.5, Some(1)).unwrap();
        assert!(ring
            .iter()
            .all(|p| p[0].min(p[1]).min(4.0 - p[0]).min(4.0 - p[1]) < 0.5));
        // a triangle: every kept point is inside and within the thickness of an edge
        let tri = [[0.0, 0.0], [6.0, 0.0], [3.0, 5.0]];
        let full = polygon(&tri, 0.25, None).unwrap();
        let hollow = polygon(&tri, 0.25, Some(2)).unwrap();
        assert!(hollow.len() < full.len() && hollow.iter().all(|p| full.contains(p)));
    }

    #[test]
    fn degenerate_polygons_are_empty() {
        let flat = [[0.0, 1.0], [3.0, 1.0], [1.5, 1.0]];
        assert!(polygon(&flat, 0.5, None).unwrap().is_empty());
        let tiny = [[0.1, 0.1], [0.2, 0.1], [0.15, 0.2]]; // misses the one cell centre
        assert!(polygon(&tiny, 0.5, Some(1)).unwrap().is_empty());
    }

    #[test]
    fn arange_is_numpys_fill() {
        // NumPy: 0.1, 0.1 + 0.3, then 0.1 + i ((0.1 + 0.3) - 0.1)
        let a = arange(0.1, 3.0, 0.3);
        assert_eq!(a.len(), 10);
        let delta = (0.1 + 0.3) - 0.1;
        assert_eq!(a[1], 0.1 + 0.3);
        assert_eq!(a[7], 0.1 + 7.0 * delta);
        assert!(arange(1.0, 1.0, 0.5).is_empty());
    }

    #[test]
    fn rejects_bad_polylines_and_polygons() {
        let seg = [[0.0, 0.0], [1.0, 0.0]];
        let tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let name = |e: SphError| match e {
            SphError::InvalidArgument { name, .. } => name,
            e => panic!("{e}"),
        };
        assert_eq!(name(polyline(&seg, 0.0, 1).unwrap_err()), "spacing");
        assert_eq!(name(polyline(&seg, f64::NAN, 1).unwrap_err()), "spacing");
        assert_eq!(name(polyline(&seg, 0.5, 0).unwrap_err()), "layers");
        assert_eq!(name(polyline(&seg[..1], 0.5, 1).unwrap_err()), "points");
        assert_eq!(
            name(polyline(&[[0.0, 0.0], [f64::INFINITY, 0.0]], 0.5, 1).unwrap_err()),
            "points"
        );
        assert_eq!(
            name(polyline(&[[0.0, 0.0], [1e11, 0.0]], 0.5, 1).unwrap_err()),
            "points"
        );
        assert_eq!(
            name(polyline(&[[0.0, 0.0], [1e13, 0.0]], 1.0, 1).unwrap_err()),
            "points"
        );
        assert_eq!(
            name(polyline(&[[0.0, 0.0], [1e6, 0.0]], 0.01, 1000).unwrap_err()),
            "points"
        );
        assert_eq!(name(polygon(&tri, -1.0, None).unwrap_err()), "spacing");
        assert_eq!(name(polygon(&tri, 0.5, Some(0)).unwrap_err()), "layers");
        assert_eq!(name(polygon(&tri[..2], 0.5, None).unwrap_err()), "points");
        assert_eq!(
            name(polygon(&[[0.0, 0.0], [1.0, f64::NAN], [0.0, 1.0]], 0.5, None).unwrap_err()),
            "points"
        );
        assert_eq!(
            name(polygon(&[[0.0, 0.0], [1e5, 0.0], [0.0, 1e5]], 0.001, Some(1)).unwrap_err()),
            "points"
        );
    }

    #[test]
    fn rejects_bad_geometry() {
        assert!(lattice([0.0, 0.0], [1.1, 1.0], 0.5).is_err());
        assert!(lattice([0.0, 0.0], [1.0, 1.0], 0.0).is_err());
        assert!(box_walls([0.0, 0.0], [2.0, 2.0], 0.5, 2).is_err());
        assert!(box_walls([0.0, 0.0], [2.0, 2.0], 0.5, 0).is_err());
        assert!(box_walls([0.0, 0.0], [2.5, 2.5], 0.5, 2).is_ok()); // one free row and column
        assert!(box_walls([0.0, 0.0], [2.0, 2.0], 0.5, usize::MAX).is_err());
        assert!(lattice([0.0, 0.0], [1e7, 1e7], 0.001).is_err()); // 1e20 particles
    }
}
