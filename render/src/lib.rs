//! The 3-D view, in wgpu. [`Renderer::draw`] records a frame of a [`SceneFrame`] (plain data:
//! points, voxels, SEPF shells, arrows, path, obstacles, grid and vehicle, and a flat overlay
//! of text and panels) seen by a [`Camera`]
//! into any colour view, so one code path serves the window, an egui paint callback and
//! [`render_to_image`] for off-screen pictures.
//!
//! One primitive is one Rust file and one WGSL file (`shaders/`); every pipeline reads the
//! frame uniforms in bind group 0 ([`frame`]) and is built by `pipeline.rs`.

pub mod camera;
mod context;
mod error;
pub mod frame;
pub mod geometry;
pub mod lines;
pub mod mesh;
mod offscreen;
pub mod pipeline;
pub mod points;
mod renderer;
pub mod scene;
pub mod shells;
pub mod text;
pub mod voxels;

pub use camera::{Camera, CameraMode};
pub use context::{RenderContext, DEPTH_FORMAT, OFFSCREEN_FORMAT};
pub use error::RenderError;
pub use offscreen::{read_texture, render_to_image};
pub use renderer::{
    add_arrow, add_vehicle, pixel_size_m, Renderer, Target, ARROW_MIN_HEAD_PX, ARROW_MIN_SHAFT_PX,
    VEHICLE_MIN_RADIUS_PX,
};
pub use scene::{SceneFrame, Segment};
