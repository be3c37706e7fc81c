//! What the renderer draws, as plain vertex data: meshes with an `f64` origin in the world
//! and `f32` vertices relative to it (the GPU gets the origin minus the camera, so the
//! picture is as steady 20 km out as at the origin; the track's come from
//! [`crate::scenery`]), and the cars: their car model's parts where the page has it (see
//! [`crate::models`]), else a box, a glass house and wheels sized from the vehicle.

use glam::{DVec3, Vec3};
use sim_core::model::{CarModel as FileModel, Light, Material, PartKind};
use sim_core::vehicle::Vehicle;

/// One vertex: position, normal, colour (rgb multiplies the material's base colour; a, its
/// roughness), texture coordinates and tangent (xyz, and w the bitangent's sign).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub color: [f32; 4],
    pub uv: [f32; 2],
    pub tangent: [f32; 4],
}

impl Vertex {
    /// An untextured vertex in `color` (the built-in models: their material is the
    /// vertex colour alone).
    pub fn plain(position: Vec3, normal: Vec3, color: [f32; 4]) -> Vertex {
        // Any tangent across the normal: no normal map reads it.
        let tangent = normal.any_orthonormal_vector();
        Vertex {
            position: position.to_array(),
            normal: normal.to_array(),
            color,
            uv: [0.0; 2],
            tangent: [tangent.x, tangent.y, tangent.z, 1.0],
        }
    }
}

/// `vertices` (three a triangle) as each distinct vertex once and the triangles' indices
/// into them: what the GPU draws, its vertex shader run once a vertex rather than three
/// times a triangle (a model read from glTF and expanded comes back to its own indices).
pub fn indexed(vertices: &[Vertex]) -> (Vec<Vertex>, Vec<u32>) {
    let bits = |v: &Vertex| -> [u32; 16] {
        let mut out = [0; 16];
        let all = v
            .position
            .iter()
            .chain(&v.normal)
            .chain(&v.color)
            .chain(&v.uv)
            .chain(&v.tangent);
        for (o, f) in out.iter_mut().zip(all) {
            *o = f.to_bits();
        }
        out
    };
    let mut seen = std::collections::HashMap::new();
    let mut unique = Vec::new();
    let indices = vertices
        .iter()
        .map(|v| {
            *seen.entry(bits(v)).or_insert_with(|| {
                unique.push(*v);
                unique.len() as u32 - 1
            })
        })
        .collect();
    (unique, indices)
}

/// Triangles around `origin` (world m) in one material; vertices are relative to it.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub origin: DVec3,
    /// Index into the scenery's materials.
    pub material: usize,
    pub vertices: Vec<Vertex>,
    /// Scenery (from a node named `Scenery…`): drawn, never driven on; left out when the
    /// display's scenery is off.
    pub scenic: bool,
    /// Drawn into the sun's shadow maps (ground is not: see [`crate::scenery::GROUND`]).
    pub casts_shadow: bool,
}

/// A box of half extents `half` around `centre`, in `color` (the car models' box, as
/// vertices three a triangle).
pub fn cuboid(centre: Vec3, half: Vec3, color: [f32; 4]) -> Vec<Vertex> {
    let mut prim = sim_core::model::Primitive::default();
    sim_core::model::authoring::body::cuboid(&mut prim, centre, half);
    prim.indices
        .iter()
        .map(|&i| Vertex::plain(prim.positions[i as usize], prim.normals[i as usize], color))
        .collect()
}

/// A wheel: a 16-sided cylinder of `radius` and `width` about the x axis, centred on the
/// origin, with a lighter band so its spin shows.
pub fn wheel(radius: f32, width: f32) -> Vec<Vertex> {
    const SIDES: usize = 16;
    let mut out = Vec::new();
    let rubber = [0.05, 0.05, 0.05, 0.9];
    let rim = [0.6, 0.6, 0.62, 0.3];
    let at = |k: usize| {
        let a = k as f32 / SIDES as f32 * std::f32::consts::TAU;
        (libm::cosf(a), libm::sinf(a))
    };
    for k in 0..SIDES {
        let ((c0, s0), (c1, s1)) = (at(k), at(k + 1));
        let p = |x: f32, c: f32, s: f32| Vec3::new(x, c * radius, s * radius);
        let h = width / 2.0;
        let color = if k % 4 == 0 { rim } else { rubber };
        let n = Vec3::new(0.0, (c0 + c1) / 2.0, (s0 + s1) / 2.0).normalize();
        for q in [
            p(-h, c0, s0),
            p(h, c0, s0),
            p(h, c1, s1),
            p(-h, c0, s0),
            p(h, c1, s1),
            p(-h, c1, s1),
        ] {
            out.push(Vertex::plain(q, n, color));
        }
        // The two faces.
        for (x, nx) in [(-h, -1.0f32), (h, 1.0)] {
            let tri = [Vec3::new(x, 0.0, 0.0), p(x, c0, s0), p(x, c1, s1)];
            let tri = if nx > 0.0 {
                tri
            } else {
                [tri[0], tri[2], tri[1]]
            };
            for q in tri {
                out.push(Vertex::plain(q, Vec3::new(nx, 0.0, 0.0), rim));
            }
        }
    }
    out
}

/// A car as drawn: its parts in the body frame (a wheel's round its centre), the materials
/// they use, and where its wheels are.
#[derive(Clone, Debug)]
pub struct CarModel {
    /// The car model file it is drawn from (None: the built-in box).
    pub file: Option<String>,
    pub parts: Vec<ModelPart>,
    /// Index 0 is [`vertex_material`]: the built-in models' colours are in their vertices.
    pub materials: Vec<Material>,
    /// Each wheel's hub in the body frame at the static ride height.
    pub hubs: Vec<Vec3>,
}

/// Triangles of one part in one material.
#[derive(Clone, Debug)]
pub struct ModelPart {
    pub place: Place,
    /// Index into [`CarModel::materials`].
    pub material: usize,
    /// Three a triangle.
    pub vertices: Vec<Vertex>,
}

/// Where a part goes on the car.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    Body,
    /// See-through, after everything solid.
    Glass,
    /// With wheel `k` of the vehicle: steered, spun and on its suspension.
    Wheel(usize),
    /// Glows while its light is on.
    Light(Light),
}

/// Which of a car's lights are on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Lights {
    pub brake: bool,
    pub reverse: bool,
    /// Head and tail lights.
    pub head: bool,
}

impl Lights {
    /// The brake and reverse lights `vehicle` shows now: its driver on the brake, its
    /// gearbox in reverse.
    pub fn of(vehicle: &Vehicle) -> Lights {
        Lights {
            brake: vehicle.input.brake > BRAKE_LIGHT_AT,
            reverse: vehicle.state.gearbox.gear < 0,
            head: false,
        }
    }

    /// The brake and reverse lights a car's snapshot shows (another car, online).
    pub fn of_snapshot(car: &sim_core::snapshot::CarSnapshot) -> Lights {
        Lights {
            brake: car.brake,
            reverse: car.gear < 0,
            head: false,
        }
    }

    /// Whether `light` is on.
    pub fn on(&self, light: Light) -> bool {
        match light {
            Light::Brake => self.brake,
            Light::Reverse => self.reverse,
            Light::Head | Light::Tail => self.head,
        }
    }
}

/// A paint given as sRGB bytes (a colour picker's, the protocol's) in the linear colour a
/// material takes.
pub fn paint(srgb: [u8; 3]) -> [f32; 3] {
    srgb.map(|c| {
        let c = f32::from(c) / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            libm::powf((c + 0.055) / 1.055, 2.4)
        }
    })
}

/// `#rrggbb` (a colour input's value) as sRGB bytes.
pub fn parse_paint(hex: &str) -> Option<[u8; 3]> {
    let hex = hex.strip_prefix('#')?;
    if hex.len() != 6 || !hex.is_ascii() {
        return None;
    }
    let byte = |k: usize| u8::from_str_radix(&hex[k..k + 2], 16).ok();
    Some([byte(0)?, byte(2)?, byte(4)?])
}

pub use sim_core::snapshot::BRAKE_LIGHT_AT;

/// The material of the built-in models: white, not metallic, its roughness 1 (the
/// vertices' colour and roughness are what shows).
pub fn vertex_material() -> Material {
    Material {
        name: "vertex colour".into(),
        metallic: 0.0,
        ..Material::default()
    }
}

impl CarModel {
    /// The lowest and highest corner of everything but the wheels, body frame, m.
    pub fn body_bounds(&self) -> (Vec3, Vec3) {
        self.parts
            .iter()
            .filter(|p| !matches!(p.place, Place::Wheel(_)))
            .flat_map(|p| p.vertices.iter())
            .fold(
                (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
                |(lo, hi), v| {
                    let p = Vec3::from_array(v.position);
                    (lo.min(p), hi.max(p))
                },
            )
    }

    /// The middle of each of the model's `light`s, left and right apart (body frame, m).
    pub fn light_centres(&self, light: Light) -> Vec<Vec3> {
        [-1.0f32, 1.0]
            .iter()
            .filter_map(|&side| {
                let points: Vec<Vec3> = self
                    .parts
                    .iter()
                    .filter(|p| p.place == Place::Light(light))
                    .flat_map(|p| p.vertices.iter().map(|v| Vec3::from_array(v.position)))
                    .filter(|p| p.x * side > 0.0)
                    .collect();
                (!points.is_empty()).then(|| points.iter().sum::<Vec3>() / points.len() as f32)
            })
            .collect()
    }

    /// The model of `vehicle` drawn from `model` (a file's, see [`sim_core::model`]), its
    /// paint in `paint`; a wheel of the model the vehicle lacks is left out.
    pub fn from_file(model: &FileModel, vehicle: &Vehicle, paint: [f32; 3]) -> CarModel {
        let mut materials = model.materials.clone();
        for m in &mut materials {
            if m.name == sim_core::model::PAINT {
                m.base_color = [paint[0], paint[1], paint[2], m.base_color[3]];
            }
        }
        let mut parts = Vec::new();
        for part in &model.parts {
            let place = match part.kind {
                PartKind::Body => Place::Body,
                PartKind::Glass => Place::Glass,
                PartKind::Light(l) => Place::Light(l),
                PartKind::Wheel => match vehicle.wheels.iter().position(|w| w.name == part.name) {
                    Some(k) => Place::Wheel(k),
                    None => continue,
                },
            };
            for prim in &part.primitives {
                let vertices = prim
                    .indices
                    .iter()
                    .map(|&i| {
                        let i = i as usize;
                        Vertex::plain(prim.positions[i], prim.normals[i], [1.0; 4])
                    })
                    .collect();
                parts.push(ModelPart {
                    place,
                    material: prim.material,
                    vertices,
                });
            }
        }
        CarModel {
            file: vehicle.model.clone(),
            parts,
            materials,
            hubs: rest_hubs(vehicle),
        }
    }
}

/// One wheel as drawn: its centre in the body frame, its steering angle about the joint
/// axis and its spin angle, rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelPose {
    pub hub: Vec3,
    pub steer: f32,
    pub spin: f32,
}

/// Wheel `k` of `vehicle` with its joint `length` (m, the suspension's travel), `steer`
/// and `spin` (rad): its centre on the joint axis, as the physics has it.
pub fn wheel_pose(vehicle: &Vehicle, k: usize, length: f32, steer: f32, spin: f32) -> WheelPose {
    let s = &vehicle.wheels[k].suspension;
    WheelPose {
        hub: s.mount + s.axis * length,
        steer,
        spin,
    }
}

/// Every wheel of `vehicle` as its state has it: travel, steering and spin.
pub fn wheel_poses(vehicle: &Vehicle) -> Vec<WheelPose> {
    vehicle
        .state
        .wheels
        .iter()
        .enumerate()
        .map(|(k, w)| wheel_pose(vehicle, k, w.length, w.steer, w.angle))
        .collect()
}

/// Each wheel's hub in the body frame, a little into its travel (where the built-in box
/// sits on them).
fn rest_hubs(vehicle: &Vehicle) -> Vec<Vec3> {
    vehicle
        .wheels
        .iter()
        .map(|w| w.suspension.mount + w.suspension.axis * w.suspension.spring_length * 0.8)
        .collect()
}

/// The model of `vehicle` in `paint`: its car model (the assembly's `<Car model>`) where the
/// page has loaded it ([`crate::models`]), else a body box spanning the wheels (plus
/// overhangs) with a glass house on it.
pub fn car_model(vehicle: &Vehicle, paint: [f32; 3]) -> CarModel {
    if let Some(model) = vehicle.model.as_deref().and_then(crate::models::get) {
        return CarModel::from_file(&model, vehicle, paint);
    }
    let hubs = rest_hubs(vehicle);
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for h in &hubs {
        lo = lo.min(*h);
        hi = hi.max(*h);
    }
    let radius = vehicle.wheels.first().map_or(0.3, |w| w.tyre.radius);
    let width = vehicle.wheels.first().map_or(0.2, |w| w.width.max(0.15));
    let floor = lo.z - radius * 0.3;
    let centre = Vec3::new((lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0, floor + 0.35);
    let half = Vec3::new((hi.x - lo.x) / 2.0 + 0.05, (hi.y - lo.y) / 2.0 + 0.8, 0.35);
    let body = cuboid(centre, half, [paint[0], paint[1], paint[2], 0.35]);
    let glass = cuboid(
        centre + Vec3::new(0.0, -0.1 * half.y, half.z + 0.25),
        Vec3::new(half.x * 0.8, half.y * 0.4, 0.25),
        [0.1, 0.14, 0.18, 0.05],
    );
    let mut parts = vec![
        ModelPart {
            place: Place::Body,
            material: 0,
            vertices: body,
        },
        ModelPart {
            place: Place::Glass,
            material: 1,
            vertices: glass,
        },
    ];
    let drawn = wheel(radius, width);
    parts.extend((0..hubs.len()).map(|k| ModelPart {
        place: Place::Wheel(k),
        material: 0,
        vertices: drawn.clone(),
    }));
    CarModel {
        file: None,
        parts,
        materials: vec![
            vertex_material(),
            Material {
                base_color: [1.0, 1.0, 1.0, 0.45],
                blend: true,
                ..vertex_material()
            },
        ],
        hubs,
    }
}

/// A speed-limit sign for `kmh` as a model (body only, no wheels): a grey post 2.2 m tall
/// and a disc 0.8 m across at its top, a red ring round a white face with the number in
/// black seven-segment digits, facing a driver who comes along the model's +y.
pub fn speed_sign(kmh: f32) -> CarModel {
    const RED: [f32; 4] = [0.75, 0.05, 0.05, 0.6];
    const WHITE: [f32; 4] = [0.95, 0.95, 0.95, 0.8];
    const BLACK: [f32; 4] = [0.03, 0.03, 0.03, 0.8];
    const GREY: [f32; 4] = [0.5, 0.5, 0.52, 0.7];
    let centre = Vec3::new(0.0, 0.0, 2.0);
    let mut body = cuboid(Vec3::new(0.0, 0.02, 1.0), Vec3::new(0.04, 0.04, 1.0), GREY);
    // A flat shape in the sign's plane, `y` in front of the post (towards the driver, -y),
    // seen from both sides.
    let flat = |out: &mut Vec<Vertex>, points: &[Vec3], y: f32, color: [f32; 4]| {
        // Points anticlockwise in (x, z) are anticlockwise seen from -y: that winding faces
        // the driver, the reverse faces away.
        for k in 1..points.len() - 1 {
            let tri = [points[0], points[k], points[k + 1]].map(|p| p + Vec3::new(0.0, y, 0.0));
            for p in tri {
                out.push(Vertex::plain(p, Vec3::NEG_Y, color));
            }
            for p in [tri[0], tri[2], tri[1]] {
                out.push(Vertex::plain(p, Vec3::Y, color));
            }
        }
    };
    let disc = |r: f32| -> Vec<Vec3> {
        (0..24)
            .map(|k| {
                let a = k as f32 / 24.0 * std::f32::consts::TAU;
                centre + Vec3::new(r * a.cos(), 0.0, r * a.sin())
            })
            .collect()
    };
    flat(&mut body, &disc(0.4), -0.001, RED);
    flat(&mut body, &disc(0.4), 0.001, GREY);
    flat(&mut body, &disc(0.32), -0.01, WHITE);
    // Segments a to g of a digit 0.3 m tall and 0.15 m wide centred at `x`.
    let digits = format!("{}", kmh.round().clamp(0.0, 999.0) as u32);
    let (h, w, t) = (0.3f32, 0.15f32, 0.035f32);
    let gap = 0.05;
    let n = digits.len() as f32;
    for (i, ch) in digits.chars().enumerate() {
        let x = (i as f32 - (n - 1.0) / 2.0) * (w + gap);
        let on: &[u8] = match ch {
            '0' => b"abcdef",
            '1' => b"bc",
            '2' => b"abdeg",
            '3' => b"abcdg",
            '4' => b"bcfg",
            '5' => b"acdfg",
            '6' => b"acdefg",
            '7' => b"abc",
            '8' => b"abcdefg",
            _ => b"abcdfg",
        };
        for &seg in on {
            // Each segment as (centre x, centre z, half width, half height) on the face.
            let (cx, cz, hx, hz) = match seg {
                b'a' => (0.0, h / 2.0, w / 2.0, t / 2.0),
                b'd' => (0.0, -h / 2.0, w / 2.0, t / 2.0),
                b'g' => (0.0, 0.0, w / 2.0, t / 2.0),
                b'b' => (w / 2.0, h / 4.0, t / 2.0, h / 4.0),
                b'c' => (w / 2.0, -h / 4.0, t / 2.0, h / 4.0),
                b'e' => (-w / 2.0, -h / 4.0, t / 2.0, h / 4.0),
                _ => (-w / 2.0, h / 4.0, t / 2.0, h / 4.0),
            };
            let c = centre + Vec3::new(x + cx, 0.0, cz);
            let quad = [
                c + Vec3::new(-hx, 0.0, -hz),
                c + Vec3::new(hx, 0.0, -hz),
                c + Vec3::new(hx, 0.0, hz),
                c + Vec3::new(-hx, 0.0, hz),
            ];
            flat(&mut body, &quad, -0.02, BLACK);
        }
    }
    CarModel {
        file: None,
        parts: vec![ModelPart {
            place: Place::Body,
            material: 0,
            vertices: body,
        }],
        materials: vec![vertex_material()],
        hubs: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cuboid_faces_outwards_with_counter_clockwise_triangles() {
        let b = cuboid(Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 2.0, 0.5), [1.0; 4]);
        assert_eq!(b.len(), 36);
        for tri in b.chunks(3) {
            let p: Vec<Vec3> = tri.iter().map(|v| Vec3::from_array(v.position)).collect();
            let winding = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
            let n = Vec3::from_array(tri[0].normal);
            assert!(winding.dot(n) > 0.99, "{winding} vs {n}");
            // Each face sits at the box's extent along its normal.
            let centre = Vec3::new(1.0, 2.0, 3.0);
            let d = (p[0] - centre).dot(n);
            assert!((d - (Vec3::new(1.0, 2.0, 0.5) * n.abs()).length()).abs() < 1e-5);
        }
    }

    #[test]
    fn a_mesh_indexed_draws_the_same_triangles_from_its_distinct_vertices() {
        let b = cuboid(Vec3::ZERO, Vec3::ONE, [1.0; 4]);
        let (unique, indices) = indexed(&b);
        // Six faces of four corners (a corner's normal differs face to face).
        assert_eq!((unique.len(), indices.len()), (24, 36));
        let back: Vec<Vertex> = indices.iter().map(|&i| unique[i as usize]).collect();
        assert_eq!(back, b);
    }

    #[test]
    fn a_paint_is_read_from_its_hex_and_made_linear() {
        assert_eq!(parse_paint("#cc1409"), Some([204, 20, 9]));
        assert_eq!(parse_paint("#CC1409"), Some([204, 20, 9]));
        for bad in ["cc1409", "#cc140", "#cc14099", "#gg1409", "#é1409"] {
            assert_eq!(parse_paint(bad), None, "{bad}");
        }
        // sRGB 0.5 is linear 0.214; the ends stay where they are.
        let [a, b, c] = paint([128, 0, 255]);
        assert!((a - 0.2158).abs() < 1e-3 && b == 0.0 && (c - 1.0).abs() < 1e-6);
    }

    #[test]
    fn a_car_model_sits_on_its_wheels() {
        let assembly = sim_core::blueprint::builtin_car("p917").unwrap();
        let model = car_model(&Vehicle::of_assembly(&assembly), [0.8, 0.1, 0.1]);
        assert_eq!(model.hubs.len(), 4);
        // No model loaded: the box, its glass house and a wheel at each hub.
        assert_eq!(model.parts[0].vertices.len(), 36);
        let wheels: Vec<Place> = model
            .parts
            .iter()
            .map(|p| p.place)
            .filter(|p| matches!(p, Place::Wheel(_)))
            .collect();
        assert_eq!(wheels, (0..4).map(Place::Wheel).collect::<Vec<_>>());
        // Front wheels ahead of the rear ones (+y forward), left and right apart.
        let ys: Vec<f32> = model.hubs.iter().map(|h| h.y).collect();
        assert!(
            ys.iter().cloned().fold(f32::MIN, f32::max)
                - ys.iter().cloned().fold(f32::MAX, f32::min)
                > 2.0
        );
    }

    #[test]
    fn a_speed_sign_shows_its_number_in_seven_segment_digits_on_both_faces() {
        let black = |m: &CarModel| {
            m.parts[0]
                .vertices
                .iter()
                .filter(|v| v.color[0] < 0.1 && v.color[1] < 0.1)
                .count()
        };
        // 80: 7 + 6 segments; 120: 2 + 5 + 6. Each segment is two triangles a face.
        assert_eq!(black(&speed_sign(80.0)), 13 * 2 * 2 * 3);
        assert_eq!(black(&speed_sign(120.0)), 13 * 2 * 2 * 3);
        assert_eq!(black(&speed_sign(30.0)), 11 * 2 * 2 * 3);
        let sign = speed_sign(60.0);
        assert!(
            sign.parts.len() == 1 && sign.parts[0].place == Place::Body && sign.hubs.is_empty()
        );
        // Its face is at the top of the post, 2 m up, 0.8 m across.
        let top = sign.parts[0]
            .vertices
            .iter()
            .map(|v| v.position[2])
            .fold(f32::MIN, f32::max);
        assert!((top - 2.4).abs() < 1e-3, "{top}");
    }
}
