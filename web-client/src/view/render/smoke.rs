//! The smoke pass (`shaders/smoke.wgsl`, an [`Overlay`]): the puffs of [`crate::smoke::Smoke`] blended over
//! the scene after the skid marks, tested against its depth (a car hides the smoke behind
//! it) without writing it.

use super::overlay::Overlay;
use super::{bytes_of, slice_bytes};
use crate::smoke::{MAX_PUFFS, PuffVertex};
use glam::Mat4;

pub struct SmokePass {
    overlay: Overlay,
}

/// `Smoke` in smoke.wgsl.
#[repr(C)]
#[derive(Clone, Copy)]
struct SmokeUniforms {
    view_proj: [[f32; 4]; 4],
    light: [f32; 4],
}

const VERTEX_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: std::mem::size_of::<PuffVertex>() as u64,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x2, 2 => Float32x4],
};

impl SmokePass {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> SmokePass {
        SmokePass {
            overlay: Overlay::new(
                device,
                format,
                "smoke",
                include_str!("../../../../shaders/smoke.wgsl"),
                std::mem::size_of::<SmokeUniforms>(),
                (
                    VERTEX_LAYOUT,
                    MAX_PUFFS * 6 * std::mem::size_of::<PuffVertex>(),
                ),
            ),
        }
    }

    /// Draws `puffs` (camera-relative) seen through `view_proj` over `target`, lit by
    /// `light` (a white puff's colour), against `depth`; the number of puffs drawn.
    pub fn draw(
        &self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        depth: &wgpu::TextureView,
        (view_proj, light): (Mat4, [f32; 3]),
        puffs: &[PuffVertex],
    ) -> usize {
        let puffs = &puffs[..puffs.len().min(MAX_PUFFS * 6)];
        if puffs.is_empty() {
            return 0;
        }
        let u = SmokeUniforms {
            view_proj: view_proj.to_cols_array_2d(),
            light: [light[0], light[1], light[2], 1.0],
        };
        self.overlay.draw(
            queue,
            encoder,
            (target, depth),
            bytes_of(&u),
            (slice_bytes(puffs), puffs.len() as u32),
        );
        puffs.len() / 6
    }
}
