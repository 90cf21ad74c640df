//! What the caller fills each frame: plain data in world coordinates (x forward, y left, z up,
//! metres). No renderer reads simulator or link types; the app converts into these.

use nalgebra::{Isometry3, Matrix3, Point3, UnitQuaternion, Vector3};

/// An RGBA colour, linear components in [0, 1] (the targets are sRGB, so blending is linear).
pub type Rgba = [f32; 4];

/// A colour as the vertex buffers carry it: RGBA8, unorm, clamped.
pub(crate) fn rgba8(c: Rgba) -> [u8; 4] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// How points are coloured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointColoring {
    /// One colour for all.
    Flat(Rgba),
    /// A colormap over height between `z_min_m` and `z_max_m`.
    Height {
        /// Height mapped to the low end.
        z_min_m: f32,
        /// Height mapped to the high end.
        z_max_m: f32,
    },
    /// Fading with age: a point's `value` is its capture time; it vanishes after `decay_s`.
    Age {
        /// Base colour.
        color: Rgba,
        /// Seconds until a point has faded out.
        decay_s: f32,
    },
}

/// How big points are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointSize {
    /// Constant on screen.
    Pixels(f32),
    /// Constant in the world.
    Metres(f32),
}

/// One point: position and a value (capture time for [`PointColoring::Age`]). 16 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Point {
    /// World position.
    pub position: [f32; 3],
    /// Capture time, or anything the colouring ignores.
    pub value: f32,
}

const _: () = assert!(std::mem::size_of::<Point>() == 16);

/// One occupied voxel: centre and edge length. 16 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Voxel {
    /// Centre.
    pub center: [f32; 3],
    /// Edge length.
    pub size_m: f32,
}

const _: () = assert!(std::mem::size_of::<Voxel>() == 16);

/// One half of a super-ellipsoid (semi-axes along the shell's local x, y, z, exponent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfShell {
    /// Along local x.
    pub a_m: f64,
    /// Along local y.
    pub b_m: f64,
    /// Along local z.
    pub c_m: f64,
    /// Exponent.
    pub n: f64,
}

/// What an SEPF was built on, for its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShellKind {
    /// Operator command direction.
    Command,
    /// Vehicle motion direction.
    Motion,
    /// A moving obstacle.
    Moving,
}

/// One SEPF as the assist reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShellGeometry {
    /// What it was built on.
    pub kind: ShellKind,
    /// Centre (the vehicle).
    pub center: Point3<f64>,
    /// Columns: local axes in world.
    pub world_from_local: Matrix3<f64>,
    /// Inner front, inner back, outer front, outer back.
    pub inner_front: HalfShell,
    /// Inner back.
    pub inner_back: HalfShell,
    /// Outer front.
    pub outer_front: HalfShell,
    /// Outer back.
    pub outer_back: HalfShell,
}

/// An arrow from `origin` along `vector` (length = speed in m/s, drawn in metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrow {
    /// Tail.
    pub origin: Point3<f64>,
    /// Direction and length.
    pub vector: Vector3<f64>,
    /// Colour.
    pub color: Rgba,
    /// Thickness relative to the usual (1): an arrow that often lies along another (the
    /// vehicle's velocity along the reference it tracks) is drawn wider, so the thinner one
    /// shows inside it and both read.
    pub width: f64,
}

/// Thesis colours: command red, velocity blue; reference green.
pub mod colors {
    use super::Rgba;
    /// `V_in`.
    pub const COMMAND: Rgba = [0.9, 0.1, 0.1, 1.0];
    /// `v_r`.
    pub const VELOCITY: Rgba = [0.1, 0.3, 0.95, 1.0];
    /// `V_ref`.
    pub const REFERENCE: Rgba = [0.1, 0.75, 0.2, 1.0];
    /// A rangefinder's beam and the surface it reads.
    pub const RANGEFINDER: Rgba = [0.95, 0.7, 0.15, 1.0];
}

/// A straight line from `a` to `b` (world frame), one pixel wide, drawn with the grid and the
/// path: a marker that needs no mesh (the rangefinders' beams).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// One end.
    pub a: Point3<f64>,
    /// The other end.
    pub b: Point3<f64>,
    /// Colour.
    pub color: Rgba,
}

/// A solid obstacle shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolidShape {
    /// Half extents.
    Box {
        /// Half extents along local x, y, z.
        half_extents_m: Vector3<f64>,
    },
    /// Radius.
    Sphere {
        /// Radius.
        radius_m: f64,
    },
    /// Standing on local z.
    Cylinder {
        /// Radius.
        radius_m: f64,
        /// Half the height.
        half_height_m: f64,
    },
}

/// A translucent obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solid {
    /// Shape.
    pub shape: SolidShape,
    /// `world_from_solid`.
    pub pose: Isometry3<f64>,
    /// Colour with alpha.
    pub color: Rgba,
}

/// The vehicle model: body, four rotor discs, heading mark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// Centre.
    pub position: Point3<f64>,
    /// `world_from_body`.
    pub attitude: UnitQuaternion<f64>,
    /// `R_U`, sizes the model.
    pub radius_m: f64,
}

/// A ground grid with axes at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Half the side of the grid.
    pub half_extent_m: f64,
    /// Line spacing.
    pub spacing_m: f64,
}

/// Everything drawn in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneFrame {
    /// Clock for age fading.
    pub time_s: f32,
    /// The cloud.
    pub points: Vec<Point>,
    /// Its colouring.
    pub point_coloring: PointColoring,
    /// Its size.
    pub point_size: PointSize,
    /// Occupied voxels.
    pub voxels: Vec<Voxel>,
    /// Voxel colormap range (height).
    pub voxel_z_range_m: (f32, f32),
    /// SEPFs.
    pub shells: Vec<ShellGeometry>,
    /// Also draw shells as wireframe.
    pub shell_wireframe: bool,
    /// Arrows.
    pub arrows: Vec<Arrow>,
    /// The flown path.
    pub path: Vec<Point3<f64>>,
    /// Line markers.
    pub segments: Vec<Segment>,
    /// Obstacles.
    pub solids: Vec<Solid>,
    /// The vehicle.
    pub vehicle: Option<Vehicle>,
    /// Ground grid.
    pub grid: Option<Grid>,
    /// Background colour.
    pub background: Rgba,
    /// Flat items over the picture (a legend), drawn last, in order.
    pub overlay: Vec<Overlay>,
}

/// A flat item drawn over the picture, in pixels from the target's top-left corner.
#[derive(Debug, Clone, PartialEq)]
pub enum Overlay {
    /// A solid rectangle (alpha blends it).
    Panel {
        /// Top-left corner.
        min_px: [f32; 2],
        /// Width and height.
        size_px: [f32; 2],
        /// Colour.
        color: Rgba,
    },
    /// One line of text.
    Text {
        /// Top-left corner of the line.
        at_px: [f32; 2],
        /// The text.
        text: String,
        /// Line height.
        height_px: f32,
        /// Colour.
        color: Rgba,
    },
}

impl Default for SceneFrame {
    fn default() -> Self {
        Self {
            time_s: 0.0,
            points: Vec::new(),
            point_coloring: PointColoring::Height { z_min_m: 0.0, z_max_m: 3.0 },
            point_size: PointSize::Pixels(3.0),
            voxels: Vec::new(),
            voxel_z_range_m: (0.0, 3.0),
            shells: Vec::new(),
            shell_wireframe: false,
            arrows: Vec::new(),
            path: Vec::new(),
            segments: Vec::new(),
            solids: Vec::new(),
            vehicle: None,
            grid: Some(Grid { half_extent_m: 20.0, spacing_m: 1.0 }),
            background: [0.012, 0.014, 0.02, 1.0],
            overlay: Vec::new(),
        }
    }
}
