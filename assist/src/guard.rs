//! The forbidden-region guard (our addition, part of mode `sepf+guard`).
//!
//! Given the reference `v0` and the unit directions `n_i` toward points inside an inner shell,
//! it returns the closest vector to `v0` with no component toward any of them: the projection
//! of `v0` onto the cone `C = { v : v . n_i <= 0 for all i }`. By Moreau's decomposition that
//! is `v0 - P(v0)`, where `P` projects onto the cone spanned by the `n_i`, which is a
//! non-negative least-squares problem `min |N lambda - v0|, lambda >= 0`. It is solved with
//! Lawson and Hanson's active-set method; in three dimensions at most three directions are
//! active, so each iteration is one pass over the points and a 3x3 solve at most.
//!
//! Plain cyclic projection onto the half-spaces also reaches the cone but not the nearest
//! point of it: against a wall sampled bottom-up it leaves a spurious vertical drift.

use nalgebra::Vector3;

use crate::qp::{solve_gram, ActiveSet};

/// Most outer iterations; each adds one direction, and in 3-D the solution has at most three.
const MAX_ITERATIONS: usize = 32;
/// Components toward a direction below this are treated as zero.
const TOLERANCE: f64 = 1e-12;

/// `v0` projected onto `{ v : v . n <= 0 for every n in normals }`; `normals` must be unit.
pub fn project_out(v0: &Vector3<f64>, normals: &[Vector3<f64>]) -> Vector3<f64> {
    project_out_in(v0, normals, &mut ActiveSet::default())
}

/// [`project_out`] working in `set`'s buffers.
pub fn project_out_in(v0: &Vector3<f64>, normals: &[Vector3<f64>], set: &mut ActiveSet) -> Vector3<f64> {
    set.clear();
    let ActiveSet { active, weights: lambda, solved: z } = set;
    let mut residual = *v0;
    for _ in 0..MAX_ITERATIONS {
        let Some((best, toward)) = most_violated(&residual, normals, active) else { break };
        if toward <= TOLERANCE {
            break;
        }
        active.push(best);
        lambda.push(0.0);
        loop {
            // Unconstrained least squares of `v0` on the active directions.
            if !solve_gram(normals, active, v0, z) {
                // Dependent directions: drop the newest and stop, the others still hold.
                active.pop();
                lambda.pop();
                break;
            }
            if z.iter().all(|&zj| zj > TOLERANCE) {
                lambda.copy_from_slice(z);
                break;
            }
            // Step from lambda toward z as far as feasibility allows, then drop what hit zero.
            let alpha = lambda
                .iter()
                .zip(z.iter())
                .filter(|(_, &zj)| zj <= TOLERANCE)
                .map(|(&lj, &zj)| lj / (lj - zj))
                .fold(1.0f64, f64::min);
            for (lj, zj) in lambda.iter_mut().zip(z.iter()) {
                *lj += alpha * (zj - *lj);
            }
            let mut k = 0;
            while k < active.len() {
                if lambda[k] <= TOLERANCE {
                    active.remove(k);
                    lambda.remove(k);
                } else {
                    k += 1;
                }
            }
            if active.is_empty() {
                break;
            }
        }
        residual = v0 - active.iter().zip(lambda.iter()).map(|(&i, &l)| normals[i] * l).sum::<Vector3<f64>>();
    }
    residual
}

/// The direction (not yet active) that the residual points toward most.
fn most_violated(residual: &Vector3<f64>, normals: &[Vector3<f64>], active: &[usize]) -> Option<(usize, f64)> {
    normals
        .iter()
        .enumerate()
        .filter(|(i, _)| !active.contains(i))
        .map(|(i, n)| (i, residual.dot(n)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn unit(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z).normalize()
    }

    #[test]
    fn leaves_a_feasible_reference_alone() {
        let v = Vector3::new(-1.0, 0.5, 0.0);
        assert_eq!(project_out(&v, &[Vector3::x()]), v);
        assert_eq!(project_out(&v, &[]), v);
    }

    #[test]
    fn removes_the_normal_part_and_keeps_the_tangential() {
        let v = project_out(&Vector3::new(2.0, 1.0, 0.0), &[Vector3::x()]);
        assert!((v - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn a_wall_sampled_bottom_up_leaves_no_vertical_drift() {
        let normals: Vec<_> =
            (-5..=5).flat_map(|k| (-5..=5).map(move |j| unit(0.5, j as f64 * 0.1, k as f64 * 0.1))).collect();
        let v = project_out(&Vector3::new(1.5, 0.0, 0.0), &normals);
        assert!(v.norm() < 1e-9, "{v}");
        let v = project_out(&Vector3::new(1.5, 0.7, 0.0), &normals);
        assert!(v.x.abs() < 1e-9 && v.z.abs() < 1e-9 && v.y > 0.0, "slides sideways: {v}");
    }

    #[test]
    fn stops_in_a_corner() {
        let v = project_out(&Vector3::new(1.9, -0.7, 0.0), &[Vector3::x(), -Vector3::y()]);
        assert!(v.norm() < 1e-12, "{v}");
    }

    proptest! {
        #[test]
        fn result_is_feasible_and_no_farther_than_any_feasible_candidate(
            v in prop::array::uniform3(-2.0f64..2.0),
            raw in prop::collection::vec(prop::array::uniform3(-1.0f64..1.0), 1..12),
        ) {
            let v0 = Vector3::from(v);
            let normals: Vec<_> = raw.into_iter().map(Vector3::from).filter(|n| n.norm() > 0.1).map(|n| n.normalize()).collect();
            let p = project_out(&v0, &normals);
            for n in &normals {
                prop_assert!(p.dot(n) <= 1e-7, "infeasible: {} along {}", p.dot(n), n);
            }
            // Every face, edge and the apex of the cone is a candidate; the answer beats them all.
            let mut candidates = vec![Vector3::zeros()];
            for (i, a) in normals.iter().enumerate() {
                candidates.push(v0 - a * v0.dot(a));
                for b in &normals[i + 1..] {
                    let d = a.cross(b);
                    if d.norm() > 1e-6 {
                        let d = d.normalize();
                        candidates.push(d * v0.dot(&d));
                    }
                }
            }
            for c in candidates.iter().filter(|c| normals.iter().all(|n| c.dot(n) <= 1e-9)) {
                prop_assert!((p - v0).norm() <= (c - v0).norm() + 1e-7);
            }
        }
    }
}
