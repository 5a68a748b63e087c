//! Axis-aligned boxes (the domain, bounding boxes and their reach) and periodic wrapping.

use crate::real::{Real, Vector};

/// The closed box lo <= p <= hi (component-wise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb<T: Real> {
    /// Lower corner.
    pub lo: T::V,
    /// Upper corner.
    pub hi: T::V,
}

impl<T: Real> Aabb<T> {
    /// The box with corners `lo` and `hi`.
    pub fn new(lo: T::V, hi: T::V) -> Self {
        Self { lo, hi }
    }

    /// True when `p` is inside or on the boundary.
    #[inline(always)]
    pub fn contains(&self, p: T::V) -> bool {
        p.x() >= self.lo.x() && p.y() >= self.lo.y() && p.x() <= self.hi.x() && p.y() <= self.hi.y()
    }

    /// The box grown by `r` on every side.
    pub fn grown(&self, r: T) -> Self {
        let d = T::V::new(r, r);
        Self {
            lo: self.lo - d,
            hi: self.hi + d,
        }
    }
}

/// The box `b` with infinite extent along the periodic axes (a periodic axis has no far
/// side). `periods` holds (lower edge, period) per periodic axis.
pub fn unbounded_along<T: Real>(b: Aabb<T>, periods: &[Option<(f64, f64)>; 2]) -> Aabb<T> {
    let big = T::from_f64(f64::MAX);
    let (mut lo, mut hi) = ([b.lo.x(), b.lo.y()], [b.hi.x(), b.hi.y()]);
    for axis in 0..2 {
        if periods[axis].is_some() {
            lo[axis] = -big;
            hi[axis] = big;
        }
    }
    Aabb::new(T::V::new(lo[0], lo[1]), T::V::new(hi[0], hi[1]))
}

/// `x` wrapped into the period [lo, lo + period) along the periodic axes.
#[inline(always)]
pub fn wrap<T: Real>(x: T::V, periods: &[Option<(f64, f64)>; 2]) -> T::V {
    let w = |v: T, p: Option<(f64, f64)>| match p {
        None => v,
        Some((lo, period)) => {
            let (lo, period) = (T::from_f64(lo), T::from_f64(period));
            let d = v - lo;
            if d >= T::ZERO && d < period {
                v
            } else {
                let k = (d / period).floor();
                let r = d - k * period;
                // rounding can leave r == period; the period's upper edge is its lower one
                lo + if r >= period || r < T::ZERO {
                    T::ZERO
                } else {
                    r
                }
            }
        }
    };
    T::V::new(w(x.x(), periods[0]), w(x.y(), periods[1]))
}
