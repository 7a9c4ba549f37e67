//! The camera: a deterministic CPU ray caster producing the RGB observation.
//!
//! One ray per pixel through rapier's query pipeline (the same BVH the physics uses, so no
//! second scene representation can drift out of sync), Lambert shading with one directional
//! light plus ambient, the collider colours kept by [`World`], the lab's white balance, and a
//! cheap square-root gamma. Everything is plain f32 arithmetic in a fixed order, so one build
//! renders the same state to the same bytes every time; sensor noise is drawn from a seeded
//! ChaCha8 stream, never from a clock. PNG writing is here too so a person can look at a scene
//! (`rb2 sim render`).

use std::io::Write;

use rand_chacha::ChaCha8Rng;
use rand_core::RngCore;
use rapier3d::prelude::*;

use crate::error::RobotError;
use crate::profile::{CameraSpec, LabProfile};
use crate::sim::World;

/// The RB2 observation size: 120 rows × 160 columns.
pub const DEFAULT_HEIGHT: u32 = 120;
pub const DEFAULT_WIDTH: u32 = 160;
/// Largest image side the renderer accepts.
pub const MAX_SIDE: u32 = 4096;
/// Rays that travel further than this hit nothing (m).
const MAX_DISTANCE: f32 = 10.0;

/// An 8-bit RGB image, row-major, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    /// `width * height * 3` bytes.
    pub rgb: Vec<u8>,
}

impl Image {
    /// The pixel at column `x`, row `y` (None outside the image).
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        Some([self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]])
    }

    /// Writes the image as an 8-bit RGB PNG.
    pub fn write_png<W: Write>(&self, out: W) -> Result<(), RobotError> {
        let err = |e: png::EncodingError| RobotError::Image(e.to_string());
        let mut encoder = png::Encoder::new(out, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(err)?;
        writer.write_image_data(&self.rgb).map_err(err)?;
        writer.finish().map_err(err)
    }

    /// The PNG encoding as bytes.
    pub fn to_png(&self) -> Result<Vec<u8>, RobotError> {
        let mut buf = Vec::new();
        self.write_png(&mut buf)?;
        Ok(buf)
    }
}

/// Checks an image size before anything is allocated for it.
pub fn check_size(width: u32, height: u32) -> Result<(), RobotError> {
    let reason = if width == 0 || height == 0 {
        "zero-sized"
    } else if width > MAX_SIDE || height > MAX_SIDE {
        "larger than 4096 pixels on a side"
    } else {
        return Ok(());
    };
    Err(RobotError::InvalidImageSize {
        width,
        height,
        reason,
    })
}

fn v3(a: [f64; 3]) -> Vector {
    Vector::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

/// A pinhole camera with precomputed per-pixel ray directions.
#[derive(Debug, Clone)]
pub struct Camera {
    pub width: u32,
    pub height: u32,
    eye: Vector,
    dirs: Vec<Vector>,
    /// The camera's basis and focal length (pixels), for projecting points.
    forward: Vector,
    right: Vector,
    down: Vector,
    focal: f32,
}

impl Camera {
    /// The camera of `spec` at `width × height` pixels (square pixels, centred principal
    /// point, focal length from the vertical field of view).
    pub fn new(spec: &CameraSpec, width: u32, height: u32) -> Result<Camera, RobotError> {
        check_size(width, height)?;
        let eye = v3(spec.eye);
        let forward = (v3(spec.target) - eye).normalize_or_zero();
        let right = forward.cross(v3(spec.up)).normalize_or_zero();
        if forward == Vector::ZERO
            || right == Vector::ZERO
            || !forward.is_finite()
            || !right.is_finite()
            || !(spec.fov_y_deg > 1.0 && spec.fov_y_deg < 179.0)
        {
            return Err(RobotError::InvalidProfile(format!(
                "camera eye {:?}, target {:?}, up {:?}, fov {}",
                spec.eye, spec.target, spec.up, spec.fov_y_deg
            )));
        }
        let down = forward.cross(right);
        let f = 0.5 * height as f32 / (0.5 * (spec.fov_y_deg as f32).to_radians()).tan();
        let (cx, cy) = (0.5 * width as f32, 0.5 * height as f32);
        let mut dirs = Vec::with_capacity(width as usize * height as usize);
        for y in 0..height {
            for x in 0..width {
                let u = (x as f32 + 0.5 - cx) / f;
                let v = (y as f32 + 0.5 - cy) / f;
                dirs.push((forward + right * u + down * v).normalize());
            }
        }
        Ok(Camera {
            width,
            height,
            eye,
            dirs,
            forward,
            right,
            down,
            focal: f,
        })
    }

    /// The pixel rectangle `[x0, x1) × [y0, y1)` that contains every pixel whose ray can
    /// meet `aabb` (a conservative bound: the projected corners' bounding box plus one pixel);
    /// the whole image when part of the box is behind or beside the camera's plane.
    fn footprint(&self, aabb: &Aabb) -> [u32; 4] {
        let all = [0, self.width, 0, self.height];
        let (mut u0, mut u1, mut v0, mut v1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
        for i in 0..8 {
            let c = Vector::new(
                if i & 1 == 0 { aabb.mins.x } else { aabb.maxs.x },
                if i & 2 == 0 { aabb.mins.y } else { aabb.maxs.y },
                if i & 4 == 0 { aabb.mins.z } else { aabb.maxs.z },
            ) - self.eye;
            let z = c.dot(self.forward);
            if z.is_nan() || z <= 1e-3 {
                return all;
            }
            let u = self.focal * c.dot(self.right) / z + 0.5 * self.width as f32;
            let v = self.focal * c.dot(self.down) / z + 0.5 * self.height as f32;
            (u0, u1, v0, v1) = (u0.min(u), u1.max(u), v0.min(v), v1.max(v));
        }
        if !(u0.is_finite() && u1.is_finite() && v0.is_finite() && v1.is_finite()) {
            return all;
        }
        let clamp = |x: f32, hi: u32| x.clamp(0.0, hi as f32) as u32;
        [
            clamp(u0.floor() - 1.0, self.width),
            clamp(u1.ceil() + 1.0, self.width),
            clamp(v0.floor() - 1.0, self.height),
            clamp(v1.ceil() + 1.0, self.height),
        ]
    }

    /// The camera centre.
    pub fn eye(&self) -> Vector {
        self.eye
    }

    /// The unit ray direction through the centre of pixel `(x, y)`.
    pub fn ray_dir(&self, x: u32, y: u32) -> Option<Vector> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.dirs
            .get(y as usize * self.width as usize + x as usize)
            .copied()
    }
}

/// What the fixed bodies of one world look like through one renderer's camera: per pixel,
/// the distance to the nearest fixed surface and its final 8-bit colour. Filled by the first
/// [`Renderer::render_layered`] call.
#[derive(Debug, Clone, Default)]
pub struct StaticLayer {
    pixels: Vec<(f32, [u8; 3])>,
}

/// Renders a [`World`] as a lab's camera sees it.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: Camera,
    light_dir: Vector,
    intensity: f32,
    ambient: f32,
    tint: [f32; 3],
    background: [f32; 3],
    /// Sensor noise offset by the sum of four random bytes (empty: no noise), see [`add_noise`].
    noise_offsets: Vec<i32>,
}

impl Renderer {
    /// The renderer of `profile`'s camera and lighting at `width × height`.
    pub fn new(profile: &LabProfile, width: u32, height: u32) -> Result<Renderer, RobotError> {
        let camera = Camera::new(&profile.camera, width, height)?;
        let l = &profile.lighting;
        let light_dir = v3(l.direction).normalize_or_zero();
        if light_dir == Vector::ZERO || !light_dir.is_finite() {
            return Err(RobotError::InvalidProfile("light direction".into()));
        }
        Ok(Renderer {
            camera,
            light_dir,
            intensity: l.intensity as f32,
            ambient: l.ambient as f32,
            tint: l.tint.map(|t| t as f32),
            background: profile.background.map(|t| t as f32),
            noise_offsets: noise_offsets(profile.image_noise_std as f32),
        })
    }

    pub fn width(&self) -> u32 {
        self.camera.width
    }

    pub fn height(&self) -> u32 {
        self.camera.height
    }

    /// Renders without sensor noise. Call [`World::refresh_queries`] first if bodies were
    /// moved since the last physics step.
    pub fn render(&self, world: &World) -> Image {
        let filter = QueryFilter::default().exclude_sensors();
        let qp = world.query_pipeline(filter);
        let mut rgb = Vec::with_capacity(3 * self.camera.dirs.len());
        for dir in &self.camera.dirs {
            let ray = Ray::new(self.camera.eye, *dir);
            let hit = qp.cast_ray_and_get_normal(&ray, MAX_DISTANCE, true);
            let linear = self.shade(world, dir, hit.map(|(h, i)| (h, i.normal)));
            rgb.extend_from_slice(&self.encode_pixel(linear));
        }
        self.image(rgb)
    }

    /// The same image as [`Self::render`], faster for a sequence of frames of one episode:
    /// what the fixed bodies (table, containers) look like is cast once and kept in `layer`,
    /// and each frame casts rays only through the pixels that a moving collider's bounding
    /// box can cover, against the moving colliders, keeping the nearer of the two hits.
    /// `layer` must be fresh ([`StaticLayer::default`]) for every new world; fixed bodies
    /// must not be added or moved once it is filled.
    pub fn render_layered(&self, world: &World, layer: &mut StaticLayer) -> Image {
        let cam = &self.camera;
        let n = cam.dirs.len();
        if layer.pixels.len() != n {
            let filter = QueryFilter::from(
                QueryFilterFlags::EXCLUDE_SENSORS
                    | QueryFilterFlags::EXCLUDE_DYNAMIC
                    | QueryFilterFlags::EXCLUDE_KINEMATIC,
            );
            let qp = world.query_pipeline(filter);
            layer.pixels = cam
                .dirs
                .iter()
                .map(|dir| {
                    let ray = Ray::new(cam.eye, *dir);
                    let hit = qp.cast_ray_and_get_normal(&ray, MAX_DISTANCE, true);
                    let toi = hit.map_or(MAX_DISTANCE, |(_, i)| i.time_of_impact);
                    let linear = self.shade(world, dir, hit.map(|(h, i)| (h, i.normal)));
                    (toi, self.encode_pixel(linear))
                })
                .collect();
        }
        // Pixels some moving collider may cover.
        let mut mask = vec![false; n];
        let w = cam.width as usize;
        for (_, c) in world.physics.colliders.iter() {
            if c.is_sensor()
                || c.parent()
                    .is_none_or(|b| world.physics.bodies[b].is_fixed())
            {
                continue;
            }
            let [x0, x1, y0, y1] = cam.footprint(&c.compute_aabb());
            for y in y0 as usize..y1 as usize {
                mask[y * w + x0 as usize..y * w + x1 as usize].fill(true);
            }
        }
        let filter =
            QueryFilter::from(QueryFilterFlags::EXCLUDE_SENSORS | QueryFilterFlags::EXCLUDE_FIXED);
        let qp = world.query_pipeline(filter);
        let mut rgb = Vec::with_capacity(3 * n);
        for ((dir, &(toi, fixed)), &moving) in cam.dirs.iter().zip(&layer.pixels).zip(&mask) {
            let hit = if moving {
                let ray = Ray::new(cam.eye, *dir);
                qp.cast_ray_and_get_normal(&ray, toi, true)
                    .filter(|(_, i)| i.time_of_impact < toi)
            } else {
                None
            };
            let pixel = match hit {
                Some((h, i)) => self.encode_pixel(self.shade(world, dir, Some((h, i.normal)))),
                None => fixed,
            };
            rgb.extend_from_slice(&pixel);
        }
        self.image(rgb)
    }

    /// Linear colour of a ray's hit (collider and surface normal), or the background.
    fn shade(
        &self,
        world: &World,
        dir: &Vector,
        hit: Option<(ColliderHandle, Vector)>,
    ) -> [f32; 3] {
        match hit {
            Some((handle, n)) => {
                let c = world.colour(handle).0;
                // Two-sided Lambert: thin shells (cups, bowls) are lit from inside too.
                let facing = if n.dot(*dir) > 0.0 { -n } else { n };
                let shade = self.ambient + self.intensity * facing.dot(-self.light_dir).max(0.0);
                [c[0] * shade, c[1] * shade, c[2] * shade]
            }
            None => self.background,
        }
    }

    /// A shaded linear colour as the camera's 8-bit output, white balance applied.
    fn encode_pixel(&self, linear: [f32; 3]) -> [u8; 3] {
        [0, 1, 2].map(|k| encode(linear[k] * self.tint[k]))
    }

    fn image(&self, rgb: Vec<u8>) -> Image {
        Image {
            width: self.camera.width,
            height: self.camera.height,
            rgb,
        }
    }

    /// [`Self::render_layered`] plus the profile's sensor noise, drawn from `rng`.
    pub fn render_layered_noisy(
        &self,
        world: &World,
        layer: &mut StaticLayer,
        rng: &mut ChaCha8Rng,
    ) -> Image {
        let mut img = self.render_layered(world, layer);
        add_noise(&mut img.rgb, &self.noise_offsets, rng);
        img
    }

    /// Renders and adds the profile's sensor noise, drawn from `rng`.
    pub fn render_noisy(&self, world: &World, rng: &mut ChaCha8Rng) -> Image {
        let mut img = self.render(world);
        add_noise(&mut img.rgb, &self.noise_offsets, rng);
        img
    }
}

/// Linear intensity to an 8-bit value with a square-root gamma.
fn encode(v: f32) -> u8 {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    (v.sqrt() * 255.0 + 0.5) as u8
}

/// Possible sums of four random bytes, 0..=1020: the length of a noise table.
const NOISE_SUMS: usize = 4 * 255 + 1;

/// The noise offsets of [`add_noise`] for a standard deviation of `std` of full scale: the
/// noise of one byte is a function of the sum (0..=1020) of four uniform random bytes, so it
/// is tabulated once rather than computed per byte. Empty when there is no noise.
fn noise_offsets(std: f32) -> Vec<i32> {
    if !(std > 0.0 && std.is_finite()) {
        return Vec::new();
    }
    // The sum of 4 uniforms on [-0.5, 0.5] has variance 4/12 = 1/3.
    let scale = std * 255.0 * 3.0f32.sqrt();
    (0..NOISE_SUMS)
        .map(|s| {
            ((s as f32 / 255.0 - 2.0) * scale)
                .round()
                .clamp(-1024.0, 1024.0) as i32
        })
        .collect()
}

/// Adds approximately Gaussian noise (the sum of four uniforms, scaled by `offsets` from
/// [`noise_offsets`]) to every byte, one `u32` of `rng` per byte; nothing when `offsets` is
/// empty.
fn add_noise(bytes: &mut [u8], offsets: &[i32], rng: &mut ChaCha8Rng) {
    if offsets.len() != NOISE_SUMS {
        return;
    }
    for b in bytes.iter_mut() {
        let r = rng.next_u32();
        let s = (r & 0xff) + ((r >> 8) & 0xff) + ((r >> 16) & 0xff) + (r >> 24);
        *b = (i32::from(*b) + offsets[s as usize]).clamp(0, 255) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::franka;
    use crate::sim::{ArmConfig, Colour, SimArm};
    use rand_core::SeedableRng;

    fn scene(profile: &LabProfile) -> World {
        let mut world = World::new();
        world.add_table(profile);
        SimArm::build(&mut world, &franka::HOME, &ArmConfig::default()).unwrap();
        let b = world
            .physics
            .insert_body(RigidBodyBuilder::fixed().translation(Vector::new(0.55, 0.0, 0.05)));
        let c = world
            .physics
            .insert_collider(ColliderBuilder::cuboid(0.05, 0.05, 0.05), Some(b));
        world.paint(c, Colour([0.9, 0.1, 0.1]));
        world.refresh_queries();
        world
    }

    #[test]
    fn renders_the_scene_deterministically_at_the_requested_size() {
        let profile = LabProfile::lab_a();
        let world = scene(&profile);
        let r = Renderer::new(&profile, 40, 30).unwrap();
        let a = r.render(&world);
        assert_eq!((a.width, a.height, a.rgb.len()), (40, 30, 40 * 30 * 3));
        assert_eq!(a, r.render(&world));
        let mut r1 = ChaCha8Rng::seed_from_u64(3);
        let mut r2 = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(
            r.render_noisy(&world, &mut r1),
            r.render_noisy(&world, &mut r2)
        );
    }

    #[test]
    fn the_red_box_at_the_workspace_centre_is_red_in_the_middle_of_the_image() {
        let profile = LabProfile::lab_a();
        let world = scene(&profile);
        let r = Renderer::new(&profile, 64, 48).unwrap();
        let img = r.render(&world);
        // lab-a looks at (0.5, 0, 0.12), just above the box: its top face is at the image centre.
        let [red, green, blue] = img.pixel(32, 24).unwrap().map(u16::from);
        assert!(
            red > 2 * green.max(blue) && red > 120,
            "{red} {green} {blue}"
        );
        // The table fills the image bottom; the top corner sees it or the background, never red.
        let [r0, g0, _] = img.pixel(0, 0).unwrap().map(u16::from);
        assert!(r0 < 2 * g0.max(1));
    }

    #[test]
    fn layered_rendering_equals_full_rendering_while_things_move() {
        use rb2_protocol::task::{Split, Task};
        let profile = LabProfile::lab_b();
        let r = Renderer::new(&profile, 80, 60).unwrap();
        for task in Task::ALL {
            let inst = task.protocol().instances(Split::Train, 0)[0].clone();
            let mut world = World::new();
            let mut arm = SimArm::build(&mut world, &franka::HOME, &ArmConfig::default()).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let mut scene =
                crate::tasks::build_scene(&mut world, &arm, &inst, &profile, &mut rng).unwrap();
            world.refresh_queries();
            let mut layer = StaticLayer::default();
            let mut target = franka::HOME;
            for frame in 0..4 {
                assert_eq!(
                    r.render_layered(&world, &mut layer),
                    r.render(&world),
                    "{task} frame {frame}"
                );
                target[0] += 0.15;
                target[3] += 0.1;
                arm.set_joint_targets(target).unwrap();
                for _ in 0..24 {
                    scene.pre_step(&mut world, &arm);
                    arm.step(&mut world).unwrap();
                }
            }
        }
    }

    #[test]
    fn profiles_change_the_image() {
        let a = LabProfile::lab_a();
        let b = LabProfile::lab_b();
        let world = scene(&a);
        let ia = Renderer::new(&a, 32, 24).unwrap().render(&world);
        let ib = Renderer::new(&b, 32, 24).unwrap().render(&world);
        let diff = ia
            .rgb
            .iter()
            .zip(&ib.rgb)
            .filter(|(x, y)| x.abs_diff(**y) > 10)
            .count();
        assert!(diff > ia.rgb.len() / 4, "{diff}");
    }

    #[test]
    fn noise_has_roughly_the_requested_spread() {
        let mut bytes = vec![128u8; 30_000];
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        add_noise(&mut bytes, &noise_offsets(0.02), &mut rng);
        let mean = bytes.iter().map(|&b| f64::from(b)).sum::<f64>() / bytes.len() as f64;
        let var = bytes
            .iter()
            .map(|&b| (f64::from(b) - mean).powi(2))
            .sum::<f64>()
            / bytes.len() as f64;
        let std = var.sqrt() / 255.0;
        assert!((mean - 128.0).abs() < 0.5, "{mean}");
        assert!((std - 0.02).abs() < 0.004, "{std}");
    }

    #[test]
    fn bad_sizes_and_cameras_are_errors_and_png_round_trips_its_header() {
        let p = LabProfile::lab_a();
        assert!(Renderer::new(&p, 0, 10).is_err());
        assert!(Renderer::new(&p, 10, 5000).is_err());
        let mut bad = p.clone();
        bad.camera.up = [0.0, 0.0, 0.0];
        assert!(Renderer::new(&bad, 10, 10).is_err());
        let img = Image {
            width: 2,
            height: 1,
            rgb: vec![255, 0, 0, 0, 255, 0],
        };
        let bytes = img.to_png().unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let reader = decoder.read_info().unwrap();
        assert_eq!((reader.info().width, reader.info().height), (2, 1));
        assert_eq!(img.pixel(1, 0), Some([0, 255, 0]));
        assert_eq!(img.pixel(2, 0), None);
    }
}
