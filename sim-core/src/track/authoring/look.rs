//! How the generated tracks look: a glTF metallic-roughness material for each surface and
//! the small tiling textures some of them carry (base colour, metallic-roughness, normal
//! map), made here from a seeded noise and written as PNG. The simulation never reads any
//! of it (it picks surfaces by material name); the writer puts it in the `.glb` and the
//! browser draws it, as it would a track made in Blender.

use crate::track::SurfaceKind;

/// Edge of the generated textures, texels.
pub const TEXTURE_SIZE: u32 = 64;

/// A surface's material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceLook {
    /// Linear base colour (multiplies the texture's).
    pub base_color: [f32; 4],
    /// 0 dielectric .. 1 metal (multiplies the texture's blue channel).
    pub metallic: f32,
    /// 0 mirror .. 1 matte (multiplies the texture's green channel).
    pub roughness: f32,
    /// Metres of ground one repeat of its textures covers.
    pub tile: f32,
    pub base_color_texture: Option<Texture>,
    pub metallic_roughness_texture: Option<Texture>,
    pub normal_texture: Option<Texture>,
    /// How strongly the normal map tilts the surface (glTF `normalTexture.scale`).
    pub normal_scale: f32,
}

/// The generated textures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Texture {
    AsphaltColor,
    AsphaltRoughness,
    AsphaltNormal,
    KerbColor,
    GrassColor,
    GrassNormal,
    GravelColor,
    GravelNormal,
}

impl SurfaceKind {
    /// What a generated track's surface of this kind looks like.
    pub fn look(self) -> SurfaceLook {
        let plain = SurfaceLook {
            base_color: [1.0; 4],
            metallic: 0.0,
            roughness: 1.0,
            tile: 4.0,
            base_color_texture: None,
            metallic_roughness_texture: None,
            normal_texture: None,
            normal_scale: 1.0,
        };
        match self {
            SurfaceKind::Asphalt => SurfaceLook {
                base_color: [0.188, 0.188, 0.2, 1.0],
                roughness: 1.0,
                base_color_texture: Some(Texture::AsphaltColor),
                metallic_roughness_texture: Some(Texture::AsphaltRoughness),
                normal_texture: Some(Texture::AsphaltNormal),
                normal_scale: 0.6,
                ..plain
            },
            // Red and white in 2 m stripes across the diagonal of its 4 m tile.
            SurfaceKind::Kerb => SurfaceLook {
                roughness: 0.6,
                base_color_texture: Some(Texture::KerbColor),
                ..plain
            },
            SurfaceKind::Grass => SurfaceLook {
                base_color: [0.2, 0.425, 0.113, 1.0],
                roughness: 0.95,
                tile: 8.0,
                base_color_texture: Some(Texture::GrassColor),
                normal_texture: Some(Texture::GrassNormal),
                normal_scale: 0.5,
                ..plain
            },
            SurfaceKind::Gravel => SurfaceLook {
                base_color: [0.743, 0.657, 0.514, 1.0],
                tile: 2.0,
                base_color_texture: Some(Texture::GravelColor),
                normal_texture: Some(Texture::GravelNormal),
                ..plain
            },
            // Painted concrete: factors only.
            SurfaceKind::Wall => SurfaceLook {
                base_color: [0.58, 0.58, 0.6, 1.0],
                roughness: 0.7,
                ..plain
            },
            // Road paint, slightly off white.
            SurfaceKind::Paint => SurfaceLook {
                base_color: [0.8, 0.8, 0.78, 1.0],
                roughness: 0.8,
                ..plain
            },
        }
    }
}

impl Texture {
    pub fn name(self) -> &'static str {
        match self {
            Texture::AsphaltColor => "asphalt_color",
            Texture::AsphaltRoughness => "asphalt_metallic_roughness",
            Texture::AsphaltNormal => "asphalt_normal",
            Texture::KerbColor => "kerb_color",
            Texture::GrassColor => "grass_color",
            Texture::GrassNormal => "grass_normal",
            Texture::GravelColor => "gravel_color",
            Texture::GravelNormal => "gravel_normal",
        }
    }

    /// The texture as PNG bytes (RGB, [`TEXTURE_SIZE`] square, tiling seamlessly).
    pub fn png(self) -> Vec<u8> {
        let n = TEXTURE_SIZE;
        let mut rgb = Vec::with_capacity((n * n * 3) as usize);
        // Value noise with a period of the texture's edge, in two octaves.
        let height = |seed: u32, x: u32, y: u32| {
            0.65 * value_noise(seed, x, y, 8) + 0.35 * value_noise(seed + 1, x, y, 2)
        };
        for y in 0..n {
            for x in 0..n {
                let texel: [f32; 3] = match self {
                    // Grey grain that the material's factor tints: the factor is the mean
                    // colour over the texture's mean (0.85, 0.8, 0.7). Asphalt's grain is
                    // fine (a texel or two: 6 to 12 cm) and faint.
                    Texture::AsphaltColor => grey(
                        0.7 + 0.3 * (0.5 * value_noise(1, x, y, 1) + 0.5 * value_noise(2, x, y, 2)),
                    ),
                    Texture::GrassColor => grey(0.6 + 0.4 * height(3, x, y)),
                    Texture::GravelColor => grey(0.4 + 0.6 * value_noise(5, x, y, 2)),
                    // Worn patches are smoother: roughness 0.7 .. 1 in green, no metal.
                    Texture::AsphaltRoughness => [0.0, 0.7 + 0.3 * height(7, x, y), 0.0],
                    Texture::KerbColor => {
                        if (x + y) % n < n / 2 {
                            [0.75, 0.08, 0.06]
                        } else {
                            [0.85, 0.85, 0.82]
                        }
                    }
                    Texture::AsphaltNormal => normal(|x, y| value_noise(11, x, y, 1), x, y, 0.5),
                    Texture::GrassNormal => normal(|x, y| height(13, x, y), x, y, 0.8),
                    Texture::GravelNormal => normal(|x, y| value_noise(17, x, y, 2), x, y, 2.0),
                };
                let encode = match self {
                    // Colours are stored sRGB-encoded; data (roughness, normals) linear.
                    Texture::AsphaltColor
                    | Texture::GrassColor
                    | Texture::GravelColor
                    | Texture::KerbColor => linear_to_srgb,
                    _ => |v: f32| v,
                };
                rgb.extend(texel.map(|v| (encode(v.clamp(0.0, 1.0)) * 255.0 + 0.5) as u8));
            }
        }
        encode_png(n, n, &rgb)
    }
}

fn grey(v: f32) -> [f32; 3] {
    [v; 3]
}

/// A tangent-space normal (z out of the surface) from the slope of `height` at texel
/// (`x`, `y`), wrapping; `strength` scales the slope.
fn normal(height: impl Fn(u32, u32) -> f32, x: u32, y: u32, strength: f32) -> [f32; 3] {
    let n = TEXTURE_SIZE;
    let dx = height((x + 1) % n, y) - height((x + n - 1) % n, y);
    let dy = height(x, (y + 1) % n) - height(x, (y + n - 1) % n);
    let v = glam::Vec3::new(-dx * strength, -dy * strength, 1.0).normalize();
    [v.x * 0.5 + 0.5, v.y * 0.5 + 0.5, v.z * 0.5 + 0.5]
}

/// Smoothly interpolated lattice noise in 0..1 with a lattice cell of `cell` texels,
/// periodic over the texture.
fn value_noise(seed: u32, x: u32, y: u32, cell: u32) -> f32 {
    let period = TEXTURE_SIZE / cell;
    let lattice = |i: u32, j: u32| hash(seed, i % period, j % period);
    let (i, j) = (x / cell, y / cell);
    let (fx, fy) = (
        (x % cell) as f32 / cell as f32,
        (y % cell) as f32 / cell as f32,
    );
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let top = lattice(i, j) * (1.0 - sx) + lattice(i + 1, j) * sx;
    let bottom = lattice(i, j + 1) * (1.0 - sx) + lattice(i + 1, j + 1) * sx;
    top * (1.0 - sy) + bottom * sy
}

/// A well-mixed hash of three integers, in 0..1.
fn hash(seed: u32, i: u32, j: u32) -> f32 {
    let mut h = seed
        .wrapping_mul(0x9e37_79b9)
        .wrapping_add(i.wrapping_mul(0x85eb_ca6b))
        ^ j.wrapping_mul(0xc2b2_ae35);
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^= h >> 16;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

fn linear_to_srgb(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        v * 12.92
    } else {
        1.055 * libm::powf(v, 1.0 / 2.4) - 0.055
    }
}

/// An 8-bit RGB PNG of `rgb` (rows top to bottom), written by the `png` crate.
fn encode_png(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // Writing into memory fails only on data of the wrong size for the image.
    let mut writer = encoder.write_header().expect("a PNG header in memory");
    writer
        .write_image_data(rgb)
        .expect("RGB data of the image's size");
    writer.finish().expect("a PNG in memory");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_texture_is_a_png_of_its_size_that_tiles() {
        let bytes = Texture::AsphaltNormal.png();
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .expect("a PNG");
        let info = reader.info();
        assert_eq!((info.width, info.height), (TEXTURE_SIZE, TEXTURE_SIZE));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        let mut rgb = vec![0; reader.output_buffer_size().expect("a small image")];
        reader.next_frame(&mut rgb).expect("its pixels");
        // A normal map's blue (z, out of the surface) is never below half.
        assert!(rgb.chunks_exact(3).all(|t| t[2] >= 128));
        // Noise wraps: the texel past the last is the first.
        for y in [0, 17, 63] {
            assert!((value_noise(1, TEXTURE_SIZE, y, 8) - value_noise(1, 0, y, 8)).abs() < 1e-6);
        }
    }

    #[test]
    fn a_flat_height_gives_the_straight_up_normal() {
        let n = normal(|_, _| 0.5, 3, 4, 1.0);
        assert_eq!(n, [0.5, 0.5, 1.0]);
    }
}
