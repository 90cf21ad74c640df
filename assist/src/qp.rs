//! The closest point of a polyhedron `{ v : n_i . v <= b_i }` to `v0`, in three dimensions:
//! Goldfarb and Idnani's dual active-set method for `min 1/2 |v - v0|^2`.
//!
//! It starts from the unconstrained minimum `v0`, takes the most violated constraint, and moves
//! `v` along that constraint's normal projected onto the null space of the active ones, so the
//! active constraints stay tight, until the new one is tight too (a full step) or an active
//! multiplier reaches zero and that constraint leaves (a partial step). Every iterate satisfies
//! the optimality conditions on its active set, so when nothing is violated the answer is exact.
//! With the identity Hessian the step directions are plain projections; at most three
//! constraints can be active in 3-D, so each solve is a 3x3 at most and each iteration one pass
//! over the constraints to find the next violated one.

use nalgebra::{DMatrix, DVector, Matrix4, Vector3, Vector4};

/// Violations below this count as satisfied.
const TOLERANCE: f64 = 1e-10;
/// Iteration cap; each full step adds a constraint, each partial step drops one.
const MAX_ITERATIONS: usize = 64;

/// The answer and whether the constraints had a common point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// The closest feasible vector, or the last iterate when `feasible` is false.
    pub v: Vector3<f64>,
    /// False when the method proved the constraints inconsistent or ran out of iterations.
    pub feasible: bool,
}

/// What the small active-set solves work in (this one and the forbidden-region guard's,
/// `guard.rs`): the active set, its multipliers and the last Gram solve. Kept by the caller
/// between solves, so a warm control cycle allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct ActiveSet {
    pub(crate) active: Vec<usize>,
    pub(crate) weights: Vec<f64>,
    pub(crate) solved: Vec<f64>,
}

impl ActiveSet {
    /// Empties it for a new solve, keeping its memory.
    pub(crate) fn clear(&mut self) {
        self.active.clear();
        self.weights.clear();
        self.solved.clear();
    }
}

/// Active sets up to this size are solved on the stack (in 3-D at most three are active).
const ON_STACK: usize = 4;

/// Solves `G r = rhs` by Cholesky into `solved` (cleared first), where `G` is the Gram matrix
/// of the `active` normals and `rhs_i = normals[active[i]] . n`; `false` when `G` is not
/// positive definite (dependent normals). Up to [`ON_STACK`] normals `G` is padded to 4 x 4
/// with the identity: the padding only ever adds or multiplies zeros, so the factor's and the
/// solution's first entries are a k x k solve's to the bit, without a heap matrix.
pub(crate) fn solve_gram(normals: &[Vector3<f64>], active: &[usize], n: &Vector3<f64>, solved: &mut Vec<f64>) -> bool {
    solved.clear();
    let k = active.len();
    let gram = |r: usize, c: usize| normals[active[r]].dot(&normals[active[c]]);
    let rhs = |r: usize| normals[active[r]].dot(n);
    if k <= ON_STACK {
        let padded = Matrix4::from_fn(|r, c| {
            if r < k && c < k {
                gram(r, c)
            } else if r == c {
                1.0
            } else {
                0.0
            }
        });
        let Some(cholesky) = padded.cholesky() else { return false };
        let mut b = Vector4::from_fn(|r, _| if r < k { rhs(r) } else { 0.0 });
        cholesky.solve_mut(&mut b);
        solved.extend_from_slice(&b.as_slice()[..k]);
    } else {
        let Some(cholesky) = DMatrix::from_fn(k, k, gram).cholesky() else { return false };
        solved.extend(cholesky.solve(&DVector::from_fn(k, |r, _| rhs(r))).iter());
    }
    true
}

/// The direction `n` projected onto the null space of the active normals, with the Gram
/// solve in `set.solved`.
fn directions(normals: &[Vector3<f64>], set: &mut ActiveSet, n: &Vector3<f64>) -> Option<Vector3<f64>> {
    if set.active.is_empty() {
        set.solved.clear();
        return Some(*n);
    }
    if !solve_gram(normals, &set.active, n, &mut set.solved) {
        return None;
    }
    Some(n - set.active.iter().zip(set.solved.iter()).map(|(&i, &ri)| normals[i] * ri).sum::<Vector3<f64>>())
}

/// The closest point to `v0` of `{ v : normals[i] . v <= bounds[i] }`.
pub fn closest_feasible(v0: &Vector3<f64>, normals: &[Vector3<f64>], bounds: &[f64]) -> Projection {
    closest_feasible_in(v0, normals, bounds, &mut ActiveSet::default())
}

/// [`closest_feasible`] working in `set`'s buffers.
pub fn closest_feasible_in(
    v0: &Vector3<f64>,
    normals: &[Vector3<f64>],
    bounds: &[f64],
    set: &mut ActiveSet,
) -> Projection {
    debug_assert_eq!(normals.len(), bounds.len());
    set.clear();
    let mut v = *v0;
    let violation = |v: &Vector3<f64>, i: usize| normals[i].dot(v) - bounds[i];
    let mut iterations = 0;
    loop {
        let next = (0..normals.len())
            .filter(|i| !set.active.contains(i))
            .map(|i| (i, violation(&v, i)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((p, s)) = next else { return Projection { v, feasible: true } };
        if s <= TOLERANCE {
            return Projection { v, feasible: true };
        }
        let mut u_p = 0.0;
        loop {
            iterations += 1;
            if iterations > MAX_ITERATIONS {
                return Projection { v, feasible: false };
            }
            let Some(z) = directions(normals, set, &normals[p]) else {
                return Projection { v, feasible: false };
            };
            let ActiveSet { active, weights: u, solved: r } = set;
            // Largest step before an active multiplier would turn negative.
            let blocking = r
                .iter()
                .enumerate()
                .filter(|(_, &rj)| rj > TOLERANCE)
                .map(|(j, &rj)| (j, u[j] / rj))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let zz = z.norm_squared();
            let full = if zz > TOLERANCE { Some(violation(&v, p) / zz) } else { None };
            let (t, drop) = match (full, blocking) {
                (None, None) => return Projection { v, feasible: false },
                (Some(t2), Some((j, t1))) if t1 < t2 => (t1, Some(j)),
                (Some(t2), _) => (t2, None),
                (None, Some((j, t1))) => (t1, Some(j)),
            };
            v -= z * t;
            for (uj, rj) in u.iter_mut().zip(r.iter()) {
                *uj -= t * rj;
            }
            u_p += t;
            match drop {
                Some(j) => {
                    active.remove(j);
                    u.remove(j);
                }
                None => {
                    active.push(p);
                    u.push(u_p);
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn feasible_start_is_kept_and_a_plane_is_projected_on() {
        let v0 = Vector3::new(1.0, 2.0, 0.0);
        assert_eq!(closest_feasible(&v0, &[Vector3::x()], &[1.5]).v, v0);
        let p = closest_feasible(&v0, &[Vector3::x()], &[0.5]);
        assert!(p.feasible && (p.v - Vector3::new(0.5, 2.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn opposite_planes_that_do_not_meet_are_reported() {
        let p = closest_feasible(&Vector3::zeros(), &[Vector3::x(), -Vector3::x()], &[-1.0, -1.0]);
        assert!(!p.feasible);
    }

    #[test]
    fn a_corner_and_a_vertex() {
        let v0 = Vector3::new(2.0, 2.0, 2.0);
        let normals = [Vector3::x(), Vector3::y(), Vector3::z()];
        let p = closest_feasible(&v0, &normals, &[1.0, 0.5, -0.5]);
        assert!((p.v - Vector3::new(1.0, 0.5, -0.5)).norm() < 1e-12);
    }

    fn brute_force(v0: &Vector3<f64>, planes: &[(Vector3<f64>, f64)]) -> Option<Vector3<f64>> {
        let mut candidates = vec![*v0];
        for (i, (a, ba)) in planes.iter().enumerate() {
            candidates.push(v0 - a * (v0.dot(a) - ba));
            for (j, (b, bb)) in planes.iter().enumerate().skip(i + 1) {
                let m = nalgebra::Matrix2::new(a.dot(a), a.dot(b), a.dot(b), b.dot(b));
                if let Some(inv) = m.try_inverse() {
                    let l = inv * nalgebra::Vector2::new(a.dot(v0) - ba, b.dot(v0) - bb);
                    candidates.push(v0 - a * l.x - b * l.y);
                }
                for (c, bc) in planes.iter().skip(j + 1) {
                    let m = nalgebra::Matrix3::from_rows(&[a.transpose(), b.transpose(), c.transpose()]);
                    if let Some(inv) = m.try_inverse() {
                        candidates.push(inv * Vector3::new(*ba, *bb, *bc));
                    }
                }
            }
        }
        candidates
            .into_iter()
            .filter(|c| planes.iter().all(|(n, b)| c.dot(n) <= b + 1e-9))
            .min_by(|a, b| (a - v0).norm().total_cmp(&(b - v0).norm()))
    }

    proptest! {
        #[test]
        fn matches_brute_force_on_small_cases(
            v in prop::array::uniform3(-2.0f64..2.0),
            raw in prop::collection::vec((prop::array::uniform3(-1.0f64..1.0), -0.5f64..1.5), 1..9),
        ) {
            let v0 = Vector3::from(v);
            let planes: Vec<(Vector3<f64>, f64)> =
                raw.into_iter().map(|(n, b)| (Vector3::from(n), b)).filter(|(n, _)| n.norm() > 0.1).map(|(n, b)| (n.normalize(), b)).collect();
            let (normals, bounds): (Vec<_>, Vec<_>) = planes.iter().copied().unzip();
            let got = closest_feasible(&v0, &normals, &bounds);
            match brute_force(&v0, &planes) {
                Some(best) => {
                    prop_assert!(got.feasible, "a feasible point exists: {}", best);
                    for (n, b) in &planes {
                        prop_assert!(got.v.dot(n) <= b + 1e-7, "infeasible: {} > {}", got.v.dot(n), b);
                    }
                    prop_assert!((got.v - v0).norm() <= (best - v0).norm() + 1e-7, "{} beats {}", best, got.v);
                }
                None => prop_assert!(!got.feasible, "no feasible vertex, yet {} was returned", got.v),
            }
        }
    }
}
