//! The slab test: where a ray from the origin first lies inside an axis-aligned box. Each axis
//! bounds the ray's parameter to the interval between the box's two planes on it; the ray is
//! inside where all three intervals (and `[0, t_max]`) overlap, and enters at the largest lower
//! bound. Shared by the hazard memory's clearing (single precision, boxes relative to the
//! sensor) and the simulator's box obstacles (double precision, the ray in the box's frame).

use nalgebra::RealField;

/// The smallest `t` in `[0, t_max]` at which the ray `t d` from the origin lies inside the box
/// `[lo, hi]`, or `None` when it never does. A direction component below `parallel_below` in
/// magnitude counts as parallel to that axis's planes: the ray is then inside the slab
/// everywhere or nowhere.
#[inline]
pub fn ray_box_entry<T: RealField + Copy>(
    d: &[T; 3],
    lo: &[T; 3],
    hi: &[T; 3],
    t_max: T,
    parallel_below: T,
) -> Option<T> {
    let (mut t0, mut t1) = (T::zero(), t_max);
    for a in 0..3 {
        if d[a].abs() < parallel_below {
            if lo[a] > T::zero() || hi[a] < T::zero() {
                return None;
            }
            continue;
        }
        let inv = T::one() / d[a];
        let (mut ta, mut tb) = (lo[a] * inv, hi[a] * inv);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    Some(t0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entry_is_the_near_face_and_misses_are_none() {
        let (lo, hi) = ([2.0, -1.0, -1.0], [3.0, 1.0, 1.0]);
        assert_eq!(ray_box_entry(&[1.0, 0.0, 0.0], &lo, &hi, 10.0, 1e-15), Some(2.0));
        assert_eq!(ray_box_entry(&[1.0, 0.0, 0.0], &lo, &hi, 1.5, 1e-15), None, "ends before the box");
        assert_eq!(ray_box_entry(&[-1.0, 0.0, 0.0], &lo, &hi, 10.0, 1e-15), None, "points away");
        assert_eq!(ray_box_entry(&[0.0, 1.0, 0.0], &lo, &hi, 10.0, 1e-15), None, "parallel outside");
        assert_eq!(ray_box_entry(&[1.0f32, 0.0, 0.0], &[-1.0, -1.0, -1.0], &[1.0, 1.0, 1.0], 5.0, 1e-12), Some(0.0));
        let d = nalgebra::Vector3::new(1.0f64, 1.0, 0.0).normalize();
        let t = ray_box_entry(&[d.x, d.y, d.z], &[1.0, 1.0, -1.0], &[2.0, 2.0, 1.0], 10.0, 1e-15).unwrap();
        assert!((t - 2f64.sqrt()).abs() < 1e-12, "{t}");
    }
}
