//! The skid pass (`shaders/skid.wgsl`, an [`Overlay`]): the marks of [`crate::skid::SkidMarks`] blended over
//! the scene after the forward pass, tested against its depth (a car hides the marks
//! behind it) without writing it.

use super::overlay::Overlay;
use super::{bytes_of, slice_bytes};
use crate::skid::{MAX_SEGMENTS, MarkVertex};
use glam::Mat4;

/// Rubber on the road: near black, at most this opaque. Raising the opacity darkens
/// the marks of a hard slide.
pub const MARK_COLOUR: [f32; 4] = [0.02, 0.02, 0.02, 0.75];

pub struct SkidPass {
    overlay: Overlay,
}

/// `Skid` in skid.wgsl.
#[repr(C)]
#[derive(Clone, Copy)]
struct SkidUniforms {
    view_proj: [[f32; 4]; 4],
    colour: [f32; 4],
}

const VERTEX_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: std::mem::size_of::<MarkVertex>() as u64,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32],
};

impl SkidPass {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> SkidPass {
        SkidPass {
            overlay: Overlay::new(
                device,
                format,
                "skid marks",
                include_str!("../../../../shaders/skid.wgsl"),
                std::mem::size_of::<SkidUniforms>(),
                (
                    VERTEX_LAYOUT,
                    MAX_SEGMENTS * 6 * std::mem::size_of::<MarkVertex>(),
                ),
            ),
        }
    }

    /// Draws `marks` (camera-relative) seen through `view_proj` over `target`; the number
    /// of triangles drawn.
    pub fn draw(
        &self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        depth: &wgpu::TextureView,
        view_proj: Mat4,
        marks: &[MarkVertex],
    ) -> usize {
        let marks = &marks[..marks.len().min(MAX_SEGMENTS * 6)];
        if marks.is_empty() {
            return 0;
        }
        let u = SkidUniforms {
            view_proj: view_proj.to_cols_array_2d(),
            colour: MARK_COLOUR,
        };
        self.overlay.draw(
            queue,
            encoder,
            (target, depth),
            bytes_of(&u),
            (slice_bytes(marks), marks.len() as u32),
        );
        marks.len() / 3
    }
}
