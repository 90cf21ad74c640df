//! CPU tessellation of the shapes the primitives draw: unit cube, sphere, cylinder and cone
//! for instanced meshes, and super-ellipsoid halves for the SEPF shells.

use bytemuck::{Pod, Zeroable};
use nalgebra::Vector3;

/// A mesh vertex: position and normal. 24 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct MeshVertex {
    /// Position.
    pub position: [f32; 3],
    /// Unit normal.
    pub normal: [f32; 3],
}

const _: () = assert!(std::mem::size_of::<MeshVertex>() == 24);

impl MeshVertex {
    const ATTRIBUTES: [wgpu::VertexAttribute; 2] = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];

    /// Vertex buffer layout at locations 0 (position) and 1 (normal), shared by every pipeline
    /// that draws the unit meshes.
    pub fn layout() -> wgpu::VertexBufferLayout<'static> {
        wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Self>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &Self::ATTRIBUTES,
        }
    }
}

fn v(p: Vector3<f64>, n: Vector3<f64>) -> MeshVertex {
    let n = if n.norm() > 1e-12 { n.normalize() } else { Vector3::z() };
    MeshVertex { position: [p.x as f32, p.y as f32, p.z as f32], normal: [n.x as f32, n.y as f32, n.z as f32] }
}

/// The cube `[-1, 1]^3` as a triangle list.
pub fn cube() -> Vec<MeshVertex> {
    let mut out = Vec::with_capacity(36);
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let n = Vector3::from_fn(|i, _| if i == axis { sign } else { 0.0 });
            let (u, w) = (
                Vector3::from_fn(|i, _| if i == (axis + 1) % 3 { 1.0 } else { 0.0 }),
                Vector3::from_fn(|i, _| if i == (axis + 2) % 3 { 1.0 } else { 0.0 }),
            );
            let (u, w) = if sign > 0.0 { (u, w) } else { (w, u) };
            let corner = |a: f64, b: f64| v(n + u * a + w * b, n);
            out.extend([
                corner(-1.0, -1.0),
                corner(1.0, -1.0),
                corner(1.0, 1.0),
                corner(-1.0, -1.0),
                corner(1.0, 1.0),
                corner(-1.0, 1.0),
            ]);
        }
    }
    out
}

/// A surface `f(theta, phi) -> (position, normal)` over a latitude-longitude grid.
fn grid(
    slices: usize,
    stacks: usize,
    phi_range: (f64, f64),
    f: impl Fn(f64, f64) -> (Vector3<f64>, Vector3<f64>),
) -> Vec<MeshVertex> {
    let mut out = Vec::with_capacity(slices * stacks * 6);
    let at = |i: usize, j: usize| {
        let theta = std::f64::consts::TAU * i as f64 / slices as f64;
        let phi = phi_range.0 + (phi_range.1 - phi_range.0) * j as f64 / stacks as f64;
        let (p, n) = f(theta, phi);
        v(p, n)
    };
    for i in 0..slices {
        for j in 0..stacks {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            out.extend([a, b, c, a, c, d]);
        }
    }
    out
}

/// The unit sphere.
pub fn sphere(slices: usize, stacks: usize) -> Vec<MeshVertex> {
    grid(slices, stacks, (0.0, std::f64::consts::PI), |theta, phi| {
        let p = Vector3::new(phi.sin() * theta.cos(), phi.sin() * theta.sin(), phi.cos());
        (p, p)
    })
}

/// The cylinder of radius 1 from z = -1 to z = 1, with caps.
pub fn cylinder(slices: usize) -> Vec<MeshVertex> {
    let mut out = Vec::new();
    let ring = |i: usize| {
        let t = std::f64::consts::TAU * i as f64 / slices as f64;
        Vector3::new(t.cos(), t.sin(), 0.0)
    };
    for i in 0..slices {
        let (r0, r1) = (ring(i), ring(i + 1));
        let z = Vector3::z();
        let (a, b, c, d) = (v(r0 - z, r0), v(r1 - z, r1), v(r1 + z, r1), v(r0 + z, r0));
        out.extend([a, b, c, a, c, d]);
        out.extend([v(z, z), v(r0 + z, z), v(r1 + z, z)]);
        out.extend([v(-z, -z), v(r1 - z, -z), v(r0 - z, -z)]);
    }
    out
}

/// The cone with base radius 1 at z = 0 and apex at z = 1.
pub fn cone(slices: usize) -> Vec<MeshVertex> {
    let mut out = Vec::new();
    for i in 0..slices {
        let t0 = std::f64::consts::TAU * i as f64 / slices as f64;
        let t1 = std::f64::consts::TAU * (i + 1) as f64 / slices as f64;
        let r0 = Vector3::new(t0.cos(), t0.sin(), 0.0);
        let r1 = Vector3::new(t1.cos(), t1.sin(), 0.0);
        let apex = Vector3::z();
        out.extend([v(r0, r0 + apex), v(r1, r1 + apex), v(apex, (r0 + r1) * 0.5 + apex)]);
        out.extend([v(Vector3::zeros(), -apex), v(r1, -apex), v(r0, -apex)]);
    }
    out
}

/// The point of a super-ellipsoid with semi-axes `(a, b, c)` and exponent `n` along the unit
/// direction `u`: `u R(u)` with the corrected (3.1.6).
pub fn super_ellipsoid_point(a: f64, b: f64, c: f64, n: f64, u: &Vector3<f64>) -> Vector3<f64> {
    let s = (u.x / a).abs().powf(n) + (u.y / b).abs().powf(n) + (u.z / c).abs().powf(n);
    u * s.powf(-1.0 / n)
}

/// Half a super-ellipsoid (`front`: local x >= 0) with semi-axes `(a, b, c)` and exponent `n`,
/// in its local frame. Radii follow the corrected (3.1.6); normals the implicit function's
/// gradient. Degenerate sizes give an empty mesh.
pub fn super_ellipsoid_half(
    a: f64,
    b: f64,
    c: f64,
    n: f64,
    front: bool,
    slices: usize,
    stacks: usize,
) -> Vec<MeshVertex> {
    let valid = [a, b, c, n].iter().all(|x| x.is_finite() && *x > 0.0);
    if !valid {
        return Vec::new();
    }
    let sign = if front { 1.0 } else { -1.0 };
    // theta around local x, phi from +x (front) or -x (back) to the rim at phi = 90 degrees.
    grid(slices, stacks, (0.0, std::f64::consts::FRAC_PI_2), |theta, phi| {
        let u = Vector3::new(sign * phi.cos(), phi.sin() * theta.cos(), phi.sin() * theta.sin());
        let p = super_ellipsoid_point(a, b, c, n, &u);
        let grad = |x: f64, k: f64| x.signum() * (x / k).abs().powf(n - 1.0) / k;
        (p, Vector3::new(grad(p.x, a), grad(p.y, b), grad(p.z, c)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_shapes_are_closed_triangle_lists_with_unit_normals() {
        for mesh in [cube(), sphere(12, 8), cylinder(12), cone(12)] {
            assert_eq!(mesh.len() % 3, 0);
            assert!(mesh.iter().all(|m| (Vector3::from(m.normal).norm() - 1.0).abs() < 1e-5));
        }
        assert_eq!(cube().len(), 36);
    }

    #[test]
    fn super_ellipsoid_tips_reach_the_semi_axes() {
        let front = super_ellipsoid_half(5.0, 1.5, 1.0, 4.0, true, 16, 8);
        let max_x = front.iter().map(|m| m.position[0]).fold(f32::MIN, f32::max);
        assert!((max_x - 5.0).abs() < 1e-4);
        let back = super_ellipsoid_half(1.5, 1.5, 1.0, 4.0, false, 16, 8);
        let min_x = back.iter().map(|m| m.position[0]).fold(f32::MAX, f32::min);
        assert!((min_x + 1.5).abs() < 1e-4);
        assert!(super_ellipsoid_half(0.0, 1.0, 1.0, 4.0, true, 8, 4).is_empty());
        assert!(super_ellipsoid_half(f64::NAN, 1.0, 1.0, 4.0, true, 8, 4).is_empty());
    }
}
