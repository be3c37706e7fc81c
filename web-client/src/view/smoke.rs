//! Tyre smoke and dust: a tyre sliding hard on the road gives off puffs of pale smoke, one
//! rolling fast over grass or gravel raises brown dust; each puff rises and drifts a
//! little, grows and thins out over its life. At most [`MAX_PUFFS`] live at once (the
//! oldest go first). The renderer's smoke pass (`render/smoke.rs`) draws them as soft
//! discs facing the camera, blended over the scene.

use crate::skid::Slide;
use glam::{DVec3, Vec3};
use std::collections::{BTreeMap, VecDeque};

/// A wheel on the road smokes past this much of the skid marks' strength (0 just sliding
/// enough to mark, 1 a slip of 0.3 or more). Raising it smokes only harder slides.
pub const SMOKE_AT: f32 = 0.35;
/// A wheel gives off a puff at most this often, s. Raising it thins the smoke.
pub const EMIT_EVERY_S: f64 = 0.06;
/// Most puffs alive: four wheels of eight cars smoking at once fill it in about 2 s.
/// Raising it costs 216 bytes of vertices a puff each frame.
pub const MAX_PUFFS: usize = 500;

/// One kind of cloud: its colour (linear RGB), how long a puff lives (s), its size at
/// birth and at death (m across), how fast it rises (m/s), how opaque it starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cloud {
    pub colour: [f32; 3],
    pub life_s: f64,
    pub size_m: (f32, f32),
    pub rise_ms: f32,
    pub opacity: f32,
}

/// Burnt rubber: pale grey, slow to clear.
pub const SMOKE: Cloud = Cloud {
    colour: [0.85, 0.85, 0.87],
    life_s: 3.0,
    size_m: (0.8, 3.6),
    rise_ms: 0.5,
    opacity: 0.75,
};

/// Dry earth thrown up off the road.
pub const DUST: Cloud = Cloud {
    colour: [0.42, 0.36, 0.26],
    life_s: 1.6,
    size_m: (0.6, 2.6),
    rise_ms: 0.8,
    opacity: 0.6,
};

#[derive(Clone, Copy, Debug, PartialEq)]
struct Puff {
    at: DVec3,
    drift: Vec3,
    born: f64,
    cloud: Cloud,
    /// Its share of the cloud's opacity (how hard the tyre slid, how fast it rolled).
    share: f32,
}

/// A vertex of the smoke pass: camera-relative m, where in its disc (-1 to 1 across), and
/// its colour and opacity.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PuffVertex {
    pub position: [f32; 3],
    pub corner: [f32; 2],
    pub colour: [f32; 4],
}

/// The puffs alive.
#[derive(Clone, Debug, Default)]
pub struct Smoke {
    puffs: VecDeque<Puff>,
    /// When each wheel last gave one off.
    last: BTreeMap<(u32, usize), f64>,
    /// Puffs given off so far (it seeds each one's drift).
    count: u64,
}

impl Smoke {
    /// This frame's `slides` at time `now` (s): each wheel sliding hard on the road, or
    /// rolling fast off it, gives off a puff when its last is [`EMIT_EVERY_S`] old.
    pub fn emit(&mut self, slides: &[Slide], now: f64) {
        for s in slides {
            let (cloud, share) = if s.on_road {
                if s.strength < SMOKE_AT {
                    continue;
                }
                (SMOKE, (s.strength - SMOKE_AT) / (1.0 - SMOKE_AT))
            } else {
                (DUST, (s.speed / 20.0).min(1.0))
            };
            if self
                .last
                .get(&s.key)
                .is_some_and(|&t| now - t < EMIT_EVERY_S && now >= t)
            {
                continue;
            }
            self.last.insert(s.key, now);
            if self.puffs.len() >= MAX_PUFFS {
                self.puffs.pop_front();
            }
            self.count += 1;
            // A repeatable sideways drift of up to 0.6 m/s.
            let h = |k: u64| {
                let x = (self.count.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k)
                    .wrapping_mul(0xBF58_476D_1CE4_E5B9);
                ((x >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
            };
            self.puffs.push_back(Puff {
                at: s.at + DVec3::Z * 0.2,
                drift: Vec3::new(0.6 * h(1), 0.6 * h(2), cloud.rise_ms),
                born: now,
                cloud,
                share: 0.3 + 0.7 * share,
            });
        }
        while self
            .puffs
            .front()
            .is_some_and(|p| now - p.born >= p.cloud.life_s)
        {
            self.puffs.pop_front();
        }
        // Wheels that stopped long ago are forgotten.
        self.last.retain(|_, t| now - *t < 1.0);
    }

    /// How many puffs are alive.
    pub fn len(&self) -> usize {
        self.puffs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.puffs.is_empty()
    }

    /// Two triangles a puff facing the camera at `eye` (its `right` and `up`, unit), far
    /// ones first so the near ones blend over them, at `now`.
    pub fn vertices(&self, eye: DVec3, right: Vec3, up: Vec3, now: f64) -> Vec<PuffVertex> {
        let mut live: Vec<(f32, &Puff, f32)> = self
            .puffs
            .iter()
            .filter_map(|p| {
                let age = now - p.born;
                (age >= 0.0 && age < p.cloud.life_s).then(|| {
                    let t = (age / p.cloud.life_s) as f32;
                    let centre = (p.at - eye).as_vec3() + p.drift * age as f32;
                    (centre.length(), p, t)
                })
            })
            .collect();
        live.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut out = Vec::with_capacity(live.len() * 6);
        for (_, p, t) in live {
            let age = (now - p.born) as f32;
            let centre = (p.at - eye).as_vec3() + p.drift * age;
            let (s0, s1) = p.cloud.size_m;
            let half = (s0 + (s1 - s0) * t.sqrt()) / 2.0;
            // Thickest just after birth, gone at the end.
            let alpha = p.cloud.opacity * p.share * (1.0 - t) * (1.0 - t);
            let c = p.cloud.colour;
            let v = |x: f32, y: f32| PuffVertex {
                position: (centre + (right * x + up * y) * half).to_array(),
                corner: [x, y],
                colour: [c[0], c[1], c[2], alpha],
            };
            out.extend([
                v(-1.0, -1.0),
                v(1.0, -1.0),
                v(1.0, 1.0),
                v(-1.0, -1.0),
                v(1.0, 1.0),
                v(-1.0, 1.0),
            ]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wheel(on_road: bool, strength: f32, speed: f32) -> Slide {
        Slide {
            key: (1, 0),
            at: DVec3::new(10.0, 0.0, 0.0),
            across: Vec3::X,
            strength,
            on_road,
            speed,
        }
    }

    #[test]
    fn a_tyre_sliding_hard_smokes_a_puff_every_emit_interval_and_a_light_slide_does_not() {
        let mut smoke = Smoke::default();
        // One second at 60 frames a second: a puff every fourth frame (the first 0.06 s or
        // more after the last), 15.
        for k in 0..60 {
            smoke.emit(&[wheel(true, 1.0, 20.0)], k as f64 / 60.0);
        }
        assert_eq!(smoke.len(), 15);
        let mut light = Smoke::default();
        for k in 0..60 {
            light.emit(&[wheel(true, SMOKE_AT * 0.9, 20.0)], k as f64 / 60.0);
        }
        assert!(light.is_empty());
    }

    #[test]
    fn a_wheel_on_grass_raises_brown_dust_that_clears_within_its_life() {
        let mut smoke = Smoke::default();
        smoke.emit(&[wheel(false, 0.0, 15.0)], 0.0);
        assert_eq!(smoke.len(), 1);
        let v = smoke.vertices(DVec3::ZERO, Vec3::X, Vec3::Z, 0.1);
        assert_eq!(v.len(), 6);
        assert_eq!(v[0].colour[..3], DUST.colour);
        assert!(v[0].colour[3] > 0.0);
        // Gone once its life is over, and no new ones without a source.
        smoke.emit(&[], DUST.life_s + 0.01);
        assert!(smoke.is_empty());
    }

    #[test]
    fn a_puff_rises_grows_and_thins_out_facing_the_camera() {
        let mut smoke = Smoke::default();
        smoke.emit(&[wheel(true, 1.0, 20.0)], 0.0);
        let at = |now: f64| smoke.vertices(DVec3::ZERO, Vec3::X, Vec3::Z, now);
        let (young, old) = (at(0.1), at(2.0));
        let centre = |v: &[PuffVertex]| {
            v[..6]
                .iter()
                .map(|p| Vec3::from_array(p.position))
                .sum::<Vec3>()
                / 6.0
        };
        let size = |v: &[PuffVertex]| v[1].position[0] - v[0].position[0];
        assert!(centre(&old).z > centre(&young).z + 0.5);
        assert!(size(&old) > 2.0 * size(&young));
        assert!(old[0].colour[3] < young[0].colour[3] / 4.0);
        // Each disc lies in the camera's right-up plane: y (the view direction) is flat.
        for v in young.iter().take(6) {
            assert!((v.position[1] - young[0].position[1]).abs() < 1e-5);
        }
    }

    #[test]
    fn the_puffs_are_bounded_however_many_wheels_smoke() {
        let mut smoke = Smoke::default();
        for k in 0..100 {
            let wheels: Vec<Slide> = (0..40)
                .map(|w| Slide {
                    key: (w, 0),
                    ..wheel(true, 1.0, 20.0)
                })
                .collect();
            smoke.emit(&wheels, k as f64 * 0.01);
        }
        assert_eq!(smoke.len(), MAX_PUFFS);
    }

    #[test]
    fn far_puffs_come_first_so_near_ones_blend_over_them() {
        let mut smoke = Smoke::default();
        let near = Slide {
            key: (1, 0),
            at: DVec3::new(5.0, 0.0, 0.0),
            ..wheel(true, 1.0, 20.0)
        };
        let far = Slide {
            key: (2, 0),
            at: DVec3::new(50.0, 0.0, 0.0),
            ..wheel(true, 1.0, 20.0)
        };
        smoke.emit(&[near, far], 0.0);
        let v = smoke.vertices(DVec3::ZERO, Vec3::Y, Vec3::Z, 0.1);
        assert!(v[0].position[0] > 40.0 && v[6].position[0] < 10.0);
    }
}
