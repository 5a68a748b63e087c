//! Particle sampling of scene geometry: fluid blocks and the seed's tank walls.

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
