//! Cameras (seed 4.2.3): a chase camera that follows the car from behind and above on a
//! spring, a cockpit camera at the driver's eyes, a trackside TV camera (from the posts of
//! [`crate::tv`]) and a free-fly camera for spectators;
//! and the matrices the renderer needs, all relative to the camera's own position (the
//! renderer subtracts it from every origin in `f64` first).

use glam::camera::rh::proj::directx;
use glam::camera::rh::view::look_to_mat4;
use glam::{DMat3, DVec3, Mat4, Vec3};

/// Which camera is looking.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraMode {
    Chase,
    Cockpit,
    Tv,
    Free,
}

impl CameraMode {
    /// The next one, for the camera key.
    pub fn next(self) -> CameraMode {
        match self {
            CameraMode::Chase => CameraMode::Cockpit,
            CameraMode::Cockpit => CameraMode::Tv,
            CameraMode::Tv => CameraMode::Free,
            CameraMode::Free => CameraMode::Chase,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            CameraMode::Chase => "chase",
            CameraMode::Cockpit => "cockpit",
            CameraMode::Tv => "tv",
            CameraMode::Free => "free",
        }
    }
}

/// The shake's direction and size at time `t` s, each axis within ±1: sums of sines at
/// frequencies no multiple of each other (a smooth tremble, not a repeating wobble; the
/// same on every run).
fn shake(t: f64) -> DVec3 {
    let wave = |a: f64, b: f64| ((a * t).sin() + 0.5 * (b * t).sin()) / 1.5;
    DVec3::new(wave(37.1, 61.3), wave(41.9, 67.7), wave(43.7, 71.9))
}

/// Where the camera is and where it looks.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub mode: CameraMode,
    /// World m.
    pub eye: DVec3,
    /// Unit view direction.
    pub forward: Vec3,
    /// Vertical field of view, rad: [`Camera::base_fov_y`] widened with the followed car's
    /// speed.
    pub fov_y: f32,
    /// The vertical field of view at rest, rad (the settings' field of view).
    pub base_fov_y: f32,
    /// The followed car's position the last frame and its speed since, m/s.
    last: Option<DVec3>,
    pub speed: f64,
    /// The free camera's yaw and pitch, rad.
    pub yaw: f32,
    pub pitch: f32,
    /// Seconds followed so far: the clock of the shake.
    clock: f64,
    /// The TV camera's post this frame (the caller's choice, from [`crate::tv::TvPosts`]);
    /// without one the TV camera chases.
    pub post: Option<DVec3>,
}

/// The chase camera's spring: how far behind and above the car, m, and how fast it closes
/// on that point (1/s; raising it makes the camera stiffer).
pub const CHASE_BACK: f64 = 7.0;
pub const CHASE_UP: f64 = 2.4;
pub const CHASE_RATE: f64 = 6.0;
/// How much wider the view is at [`SPEED_FOV_AT`] and above, rad (10 degrees): the road
/// rushing past the edges is much of what speed looks like. Raising it exaggerates speed.
pub const SPEED_FOV: f32 = 10.0 * std::f32::consts::PI / 180.0;
/// The speed at which the view is widest, m/s (250 km/h).
pub const SPEED_FOV_AT: f64 = 250.0 / 3.6;
/// How far the chase and cockpit cameras shake at [`SPEED_FOV_AT`] and above, m: the road
/// felt through the car, growing with the square of the speed. Raising it shakes more.
pub const SHAKE_M: f64 = 0.02;

/// The TV camera zooms so that its view spans about this much at the car, m: raising it
/// shows more around the car. Its widest is the settings' field of view, its narrowest
/// [`TV_NARROWEST`].
pub const TV_FRAME_M: f64 = 14.0;
/// The TV camera's longest lens, as a vertical field of view, rad (4 degrees).
pub const TV_NARROWEST: f32 = 4.0 * std::f32::consts::PI / 180.0;

impl Camera {
    pub fn new() -> Camera {
        Camera {
            mode: CameraMode::Chase,
            eye: DVec3::ZERO,
            forward: Vec3::Y,
            fov_y: 60f32.to_radians(),
            base_fov_y: 60f32.to_radians(),
            last: None,
            speed: 0.0,
            yaw: 0.0,
            pitch: -0.2,
            post: None,
            clock: 0.0,
        }
    }

    /// Follows a car at `position` with body rotation `rotation` over `dt` seconds.
    pub fn follow(&mut self, position: DVec3, rotation: glam::Quat, dt: f64) {
        // The speed from frame to frame, eased over a few frames (a jump, a reset, is not
        // speed).
        if let Some(last) = self.last
            && dt > 0.0
        {
            let v = last.distance(position) / dt;
            let v = if v > 150.0 { self.speed } else { v };
            let k = 1.0 - (-4.0 * dt).exp();
            self.speed += (v - self.speed) * k;
        }
        self.last = Some(position);
        let fast = (self.speed / SPEED_FOV_AT).clamp(0.0, 1.0) as f32;
        self.fov_y = self.base_fov_y + SPEED_FOV * fast;
        self.clock += dt;
        let shake = shake(self.clock) * SHAKE_M * f64::from(fast * fast);
        let forward = (rotation * Vec3::Y).as_dvec3();
        let flat = DVec3::new(forward.x, forward.y, 0.0).normalize_or(DVec3::Y);
        let mode = match self.mode {
            CameraMode::Tv if self.post.is_none() => CameraMode::Chase,
            mode => mode,
        };
        match mode {
            CameraMode::Tv => {
                let post = self.post.unwrap_or(position);
                let target = position + DVec3::Z * 0.6;
                let d = target - post;
                self.eye = post;
                self.forward = d.normalize_or(flat).as_vec3();
                let fov = 2.0 * (TV_FRAME_M / 2.0 / d.length().max(1.0)).atan();
                self.fov_y = (fov as f32).clamp(TV_NARROWEST, self.base_fov_y);
            }
            CameraMode::Chase => {
                let want = position - flat * CHASE_BACK + DVec3::Z * CHASE_UP;
                // A camera far from where it should be (the first frame, a reset) jumps.
                if self.eye.distance(want) > 50.0 {
                    self.eye = want;
                } else {
                    let k = 1.0 - (-CHASE_RATE * dt).exp();
                    self.eye += (want - self.eye) * k;
                }
                let target = position + DVec3::Z * 1.0 + flat * 2.0;
                self.forward = (target - self.eye).normalize_or(flat).as_vec3();
                self.eye += shake;
            }
            CameraMode::Cockpit => {
                let m = DMat3::from_quat(rotation.as_dquat());
                self.eye = position + m * DVec3::new(-0.35, -0.2, 0.75) + shake;
                self.forward = forward.as_vec3();
            }
            CameraMode::Free => {
                self.forward = Vec3::new(
                    -libm::sinf(self.yaw) * libm::cosf(self.pitch),
                    libm::cosf(self.yaw) * libm::cosf(self.pitch),
                    libm::sinf(self.pitch),
                );
            }
        }
    }

    /// Switches to the next camera; the free one starts looking where the last one did.
    pub fn cycle(&mut self) -> CameraMode {
        self.mode = self.mode.next();
        if self.mode == CameraMode::Free {
            self.yaw = libm::atan2f(-self.forward.x, self.forward.y);
        }
        self.mode
    }

    /// Moves the free camera `ahead`, `right`, `up` metres and turns it.
    pub fn fly(&mut self, ahead: f64, right: f64, up: f64, yaw: f32, pitch: f32) {
        self.yaw += yaw;
        self.pitch = (self.pitch + pitch).clamp(-1.5, 1.5);
        let f = self.forward.as_dvec3();
        let r = f.cross(DVec3::Z).normalize_or(DVec3::X);
        self.eye += f * ahead + r * right + DVec3::Z * up;
    }

    /// Camera-relative world to clip space: reversed depth, infinite far plane.
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        // Depth 0..1 and y up in clip space: WebGPU's conventions (glam's "directx" ones).
        let view = look_to_mat4(Vec3::ZERO, self.forward, Vec3::Z);
        let proj = directx::perspective_infinite_reverse(self.fov_y, aspect, 0.1);
        proj * view
    }

    /// The picture's right and up, world (unit): what faces the camera lies in their
    /// plane.
    pub fn right_up(&self) -> (Vec3, Vec3) {
        let right = self.forward.cross(Vec3::Z).normalize_or(Vec3::X);
        (right, right.cross(self.forward).normalize_or(Vec3::Z))
    }

    /// `p` (world m) relative to the eye, ready for `f32`.
    pub fn relative(&self, p: DVec3) -> Vec3 {
        (p - self.eye).as_vec3()
    }
}

impl Default for Camera {
    fn default() -> Self {
        Camera::new()
    }
}

/// The sun's view of a shadow cascade: an orthographic box `radius` m around the point
/// `centre` (camera-relative), looking along `-sun`, depth 0 to 1 over ±`depth` m. The
/// box is snapped to whole shadow-map texels (`texels` across) so that the shadows do not
/// shimmer as the camera moves.
pub fn cascade(sun: Vec3, centre: Vec3, radius: f32, depth: f32, texels: u32) -> Mat4 {
    let up = if sun.z.abs() > 0.99 { Vec3::Y } else { Vec3::Z };
    let view = look_to_mat4(Vec3::ZERO, -sun, up);
    let texel = 2.0 * radius / texels as f32;
    let c = view.transform_point3(centre);
    let snapped = Vec3::new(
        (c.x / texel).round() * texel,
        (c.y / texel).round() * texel,
        c.z,
    );
    let proj = directx::orthographic(
        snapped.x - radius,
        snapped.x + radius,
        snapped.y - radius,
        snapped.y + radius,
        -snapped.z - depth,
        -snapped.z + depth,
    );
    proj * view
}

/// Whether a sphere (centre in the space `clip` maps from, radius, m) can show through
/// `clip`, a projection to clip space with depth 0..w (perspective or orthographic): false
/// when it lies wholly outside one of the six planes. A plane at infinity (the reversed,
/// infinite perspective's far one) never culls.
pub fn sphere_visible(clip: &Mat4, centre: Vec3, radius: f32) -> bool {
    let rows = clip.transpose();
    let (x, y, z, w) = (rows.x_axis, rows.y_axis, rows.z_axis, rows.w_axis);
    [w + x, w - x, w + y, w - y, z, w - z].iter().all(|p| {
        let n = p.truncate();
        n.dot(centre) + p.w >= -radius * n.length()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec4Swizzles};

    #[test]
    fn the_cockpit_camera_shakes_a_little_at_speed_and_not_at_rest() {
        let mut cam = Camera::new();
        cam.cycle();
        assert_eq!(cam.mode, CameraMode::Cockpit);
        let seat = DVec3::new(-0.35, -0.2, 0.75);
        // At rest: exactly at the driver's eyes.
        for _ in 0..30 {
            cam.follow(DVec3::ZERO, Quat::IDENTITY, 1.0 / 60.0);
            assert_eq!(cam.eye, seat);
        }
        // At 300 km/h for two seconds: off the eyes by up to SHAKE_M, and moving.
        let v = 300.0 / 3.6;
        let mut off = Vec::new();
        for k in 1..=120 {
            let at = DVec3::new(0.0, v * k as f64 / 60.0, 0.0);
            cam.follow(at, Quat::IDENTITY, 1.0 / 60.0);
            off.push((cam.eye - at - seat).length());
        }
        let late = &off[60..];
        assert!(
            late.iter().all(|&d| d <= SHAKE_M * 3f64.sqrt() + 1e-12),
            "{late:?}"
        );
        assert!(late.iter().any(|&d| d > SHAKE_M / 4.0), "{late:?}");
    }

    #[test]
    fn the_tv_camera_looks_from_its_post_at_the_car_and_zooms_with_distance() {
        let mut cam = Camera::new();
        while cam.mode != CameraMode::Tv {
            cam.cycle();
        }
        let car = DVec3::new(100.0, 50.0, 2.0);
        // No post: it chases.
        cam.follow(car, Quat::IDENTITY, 1.0);
        assert!(cam.eye.distance(car) < CHASE_BACK + CHASE_UP + 1.0);
        for far in [5.0, 80.0, 400.0] {
            let post = car + DVec3::new(far, 0.0, 6.0);
            cam.post = Some(post);
            cam.follow(car, Quat::IDENTITY, 1.0 / 60.0);
            assert_eq!(cam.eye, post);
            let to_car = (car + DVec3::Z * 0.6 - post).normalize().as_vec3();
            assert!(cam.forward.dot(to_car) > 0.9999, "{far} m: {}", cam.forward);
            // The view spans TV_FRAME_M at the car, within the lens's range.
            let span = 2.0 * post.distance(car) * f64::from(cam.fov_y / 2.0).tan();
            match far {
                5.0 => assert_eq!(cam.fov_y, cam.base_fov_y, "as wide as it goes"),
                80.0 => assert!((span - TV_FRAME_M).abs() < 0.5, "{span}"),
                _ => assert_eq!(cam.fov_y, TV_NARROWEST, "as long as it goes"),
            }
        }
    }

    #[test]
    fn a_sphere_is_culled_only_when_wholly_outside_the_view() {
        let mut cam = Camera::new();
        cam.follow(DVec3::new(5_000.0, 0.0, 0.0), Quat::IDENTITY, 1.0);
        for _ in 0..600 {
            cam.follow(DVec3::new(5_000.0, 0.0, 0.0), Quat::IDENTITY, 1.0 / 60.0);
        }
        let vp = cam.view_proj(16.0 / 9.0);
        let ahead = cam.forward;
        let right = ahead.cross(Vec3::Z).normalize();
        // Ahead, near or 5 km off: seen.
        assert!(sphere_visible(&vp, ahead * 20.0, 1.0));
        assert!(sphere_visible(&vp, ahead * 5_000.0, 10.0));
        // Behind the camera, or far out to the side: not.
        assert!(!sphere_visible(&vp, -ahead * 20.0, 1.0));
        assert!(!sphere_visible(&vp, ahead * 20.0 + right * 200.0, 5.0));
        // Behind, but big enough to reach round the camera: seen.
        assert!(sphere_visible(&vp, -ahead * 20.0, 30.0));
        // Half out of the side: seen.
        let edge = ahead * 20.0 + right * 20.0 * (cam.fov_y / 2.0).tan() * 16.0 / 9.0;
        assert!(sphere_visible(&vp, edge + right * 1.0, 2.0));
        // A cascade: inside its square and depth range, or not.
        let sun = Vec3::new(0.3, -0.4, 0.8).normalize();
        let m = cascade(sun, Vec3::ZERO, 50.0, 500.0, 2048);
        assert!(sphere_visible(&m, Vec3::new(40.0, 0.0, 0.0), 1.0));
        assert!(!sphere_visible(&m, Vec3::new(400.0, 0.0, 0.0), 10.0));
    }

    #[test]
    fn the_chase_camera_settles_behind_and_above_and_looks_at_the_car() {
        let mut cam = Camera::new();
        let car = DVec3::new(10_000.0, -20_000.0, 5.0);
        // Heading west: the car's +y points to -x.
        let rotation = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
        for _ in 0..600 {
            cam.follow(car, rotation, 1.0 / 60.0);
        }
        let offset = cam.eye - car;
        assert!(
            (offset.x - CHASE_BACK).abs() < 1e-3 && (offset.z - CHASE_UP).abs() < 1e-6,
            "{offset}"
        );
        // The car is ahead of the camera and on screen, below the middle.
        let vp = cam.view_proj(16.0 / 9.0);
        let clip = vp * cam.relative(car).extend(1.0);
        let ndc = clip.xyz() / clip.w;
        assert!(ndc.x.abs() < 0.01 && ndc.y < 0.0 && ndc.y > -0.9, "{ndc}");
        // Reversed depth: nearer is larger, inside 0..1.
        assert!(ndc.z > 0.0 && ndc.z < 1.0);
    }

    #[test]
    fn the_view_widens_with_speed_from_its_base_to_ten_degrees_more() {
        let mut cam = Camera::new();
        cam.base_fov_y = 70f32.to_radians();
        let q = glam::Quat::IDENTITY;
        // Standing: the base field of view.
        for _ in 0..10 {
            cam.follow(DVec3::ZERO, q, 0.1);
        }
        assert!((cam.fov_y - 70f32.to_radians()).abs() < 1e-6);
        // 40 m/s for 3 s (eased over a quarter of a second): 40 / 69.4 of the 10 degrees.
        let mut p = DVec3::ZERO;
        for _ in 0..30 {
            p.y += 4.0;
            cam.follow(p, q, 0.1);
        }
        let wider = (cam.fov_y - cam.base_fov_y).to_degrees();
        assert!((wider - 10.0 * 40.0 / 69.44).abs() < 0.1, "{wider}");
        // A reset 1 km away is not speed; and no faster than 250 km/h widens it more.
        cam.follow(p + DVec3::new(1000.0, 0.0, 0.0), q, 0.1);
        assert!(((cam.fov_y - cam.base_fov_y).to_degrees() - wider).abs() < 1e-3);
        for _ in 0..60 {
            p.y += 12.0;
            cam.follow(p + DVec3::new(1000.0, 0.0, 0.0), q, 0.1);
        }
        assert!(((cam.fov_y - cam.base_fov_y).to_degrees() - 10.0).abs() < 1e-3);
    }

    #[test]
    fn a_cascade_covers_its_radius_and_snaps_to_texels() {
        let sun = Vec3::new(0.3, -0.4, 0.8).normalize();
        let m = cascade(sun, Vec3::ZERO, 50.0, 500.0, 2048);
        for p in [
            Vec3::new(30.0, 0.0, 0.0),
            Vec3::new(0.0, -30.0, 2.0),
            Vec3::new(-20.0, 20.0, 0.0),
        ] {
            let q = m.project_point3(p);
            assert!(
                q.x.abs() <= 1.0 && q.y.abs() <= 1.0 && (0.0..=1.0).contains(&q.z),
                "{p} -> {q}"
            );
        }
        // Moving the centre by a fraction of a texel moves no point across the map (only
        // the depth range follows it).
        let texel = 100.0 / 2048.0;
        let a = cascade(sun, Vec3::new(0.0, 0.0, 0.0), 50.0, 500.0, 2048);
        let b = cascade(sun, Vec3::new(0.2 * texel, 0.0, 0.0), 50.0, 500.0, 2048);
        for p in [Vec3::new(3.0, 4.0, 0.0), Vec3::new(-17.0, 2.5, 1.0)] {
            let (qa, qb) = (a.project_point3(p), b.project_point3(p));
            assert!((qa.truncate() - qb.truncate()).length() < 1e-6, "{qa} {qb}");
        }
    }
}
