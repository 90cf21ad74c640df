//! The voxels a ray crosses, by the 3-D DDA of Amanatides and Woo, as OctoMap's
//! `computeRayKeys` walks it: the origin's voxel included, the end's excluded, nothing at all
//! when both lie in one voxel. The arithmetic follows OctoMap's types (single-precision points
//! and direction, double-precision `tMax`), so both walk the same voxels even where a ray
//! grazes an edge.

use super::key::{KeyFrame, OcKey};
use super::morton;

/// Appends the free voxels from `origin` to `end` to `out`; false when either end is outside
/// the key range (nothing is appended then).
pub fn ray_keys(frame: &KeyFrame, origin: [f32; 3], end: [f32; 3], out: &mut Vec<OcKey>) -> bool {
    walk_ray(frame, origin, end, |k, _| out.push(k))
}

/// The bits of a Morton code that hold the x coordinate (y and z: shifted by one and two).
const DILATED_X: u64 = 0x2492_4924_9249;

/// A Morton code with the coordinate of `axis` moved by `step` (+1 or -1): the other axes'
/// bits are filled with ones (or cleared) so the carry (or borrow) runs through them.
#[inline]
fn morton_step(code: u64, axis: usize, step: i32) -> u64 {
    let mask = DILATED_X << axis;
    let one = 1u64 << axis;
    let moved = if step > 0 { (code | !mask).wrapping_add(one) } else { (code & mask).wrapping_sub(one) };
    (moved & mask) | (code & !mask)
}

/// [`ray_keys`], handing each free voxel (its key and Morton code) to `visit` as the walk
/// reaches it. The code follows the walk a step at a time rather than being made per voxel.
#[inline]
pub fn walk_ray(frame: &KeyFrame, origin: [f32; 3], end: [f32; 3], mut visit: impl FnMut(OcKey, u64)) -> bool {
    let (Some(key_origin), Some(key_end)) = (frame.key(origin), frame.key(end)) else { return false };
    if key_origin == key_end {
        return true;
    }
    let mut code = morton(key_origin);
    visit(key_origin, code);
    let mut direction = [end[0] - origin[0], end[1] - origin[1], end[2] - origin[2]];
    let length = (direction[0] * direction[0] + direction[1] * direction[1] + direction[2] * direction[2]).sqrt();
    for d in &mut direction {
        *d /= length;
    }
    let res = frame.resolution();
    let mut step = [0i32; 3];
    let mut t_max = [f64::MAX; 3];
    let mut t_delta = [f64::MAX; 3];
    let mut current = key_origin.0.map(i32::from);
    for i in 0..3 {
        step[i] = if direction[i] > 0.0 {
            1
        } else if direction[i] < 0.0 {
            -1
        } else {
            0
        };
        if step[i] != 0 {
            let border = frame.axis_centre(key_origin.0[i]) + f64::from((f64::from(step[i]) * res * 0.5) as f32);
            t_max[i] = (border - f64::from(origin[i])) / f64::from(direction[i]);
            t_delta[i] = res / f64::from(direction[i].abs());
        }
    }
    let length = f64::from(length);
    loop {
        let dim = if t_max[0] < t_max[1] {
            if t_max[0] < t_max[2] {
                0
            } else {
                2
            }
        } else if t_max[1] < t_max[2] {
            1
        } else {
            2
        };
        current[dim] += step[dim];
        t_max[dim] += t_delta[dim];
        let Some(key) = to_key(current) else { return true };
        if key == key_end {
            return true;
        }
        if t_max[0].min(t_max[1]).min(t_max[2]) > length {
            return true;
        }
        code = morton_step(code, dim, step[dim]);
        visit(key, code);
    }
}

fn to_key(k: [i32; 3]) -> Option<OcKey> {
    let axis = |a: i32| u16::try_from(a).ok();
    Some(OcKey([axis(k[0])?, axis(k[1])?, axis(k[2])?]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_axis_ray_walks_every_voxel_but_the_last() {
        let f = KeyFrame::new(0.1);
        let mut out = Vec::new();
        assert!(ray_keys(&f, [0.05, 0.05, 0.05], [0.55, 0.05, 0.05], &mut out));
        let xs: Vec<u16> = out.iter().map(|k| k.0[0] - 32768).collect();
        assert_eq!(xs, vec![0, 1, 2, 3, 4]);
        assert!(out.iter().all(|k| k.0[1] == 32768 && k.0[2] == 32768));
        out.clear();
        assert!(ray_keys(&f, [0.01, 0.01, 0.01], [0.02, 0.02, 0.02], &mut out));
        assert!(out.is_empty(), "one voxel: nothing free");
        assert!(!ray_keys(&f, [0.0; 3], [5000.0, 0.0, 0.0], &mut out));
    }

    #[test]
    fn a_step_s_morton_code_is_the_code_of_the_moved_key() {
        for key in [[0u16, 0, 0], [7, 65534, 3], [32767, 32768, 1023], [65535, 12, 65535]] {
            for axis in 0..3 {
                for step in [1i32, -1] {
                    let moved = i32::from(key[axis]) + step;
                    let Ok(moved) = u16::try_from(moved) else { continue };
                    let mut next = key;
                    next[axis] = moved;
                    assert_eq!(
                        morton_step(morton(OcKey(key)), axis, step),
                        morton(OcKey(next)),
                        "{key:?} {axis} {step}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_diagonal_ray_is_face_connected_and_ends_next_to_the_end() {
        let f = KeyFrame::new(0.1);
        let mut out = Vec::new();
        let (o, e) = ([0.03f32, 0.07, -0.02], [1.31f32, -0.88, 0.47]);
        assert!(ray_keys(&f, o, e, &mut out));
        assert_eq!(out[0], f.key(o).unwrap());
        for w in out.windows(2) {
            let d: i32 = (0..3).map(|i| (i32::from(w[1].0[i]) - i32::from(w[0].0[i])).abs()).sum();
            assert_eq!(d, 1, "each step crosses one face");
        }
        let end = f.key(e).unwrap();
        assert!(!out.contains(&end));
        let last = out.last().unwrap();
        let d: i32 = (0..3).map(|i| (i32::from(end.0[i]) - i32::from(last.0[i])).abs()).sum();
        assert!(d <= 1, "the walk stops beside the end voxel");
    }
}
