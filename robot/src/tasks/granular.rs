//! Granular materials: almonds for pouring, the four scooping materials.
//!
//! A material is simulated as many small rigid bodies (balls or capsules) with the
//! material's grain size, density, friction and rolling resistance. Grain sizes are those
//! of real kitchen materials scaled up so that a bowl holds 75–220 grains rather than
//! thousands: DESIGN §9 measured 500 balls at 1.3 ms per step, and an episode is ~2400
//! steps, so the counts here are what keeps an episode under 3 s of CPU. What differs
//! between materials — how many grains a scoop holds, how they flow, roll and pile — is
//! kept.
//!
//! Rice is round grains with a high rolling resistance, not capsules: as in discrete-element
//! practice, rolling resistance stands in for the elongated shape (grains that slide and
//! interlock instead of rolling). A bowl of 220 capsules had 1.7× the contacts of a bowl of
//! balls and, rocking on their ends, never fell asleep while settled; its episode took 4.0 s
//! against 2.6 s for lentils (BENCHMARKS.md). Pasta, the test material, keeps capsules: its
//! bowls hold half as many grains.

use std::f64::consts::PI;

use rand_chacha::ChaCha8Rng;
use rand_core::RngCore;

/// The shape of one grain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Grain {
    Ball {
        radius: f64,
    },
    /// A capsule along its local z axis: cylinder of `half_length` plus hemispherical caps.
    Capsule {
        radius: f64,
        half_length: f64,
    },
}

impl Grain {
    pub fn volume(&self) -> f64 {
        match *self {
            Grain::Ball { radius } => 4.0 / 3.0 * PI * radius.powi(3),
            Grain::Capsule {
                radius,
                half_length,
            } => PI * radius * radius * (4.0 / 3.0 * radius + 2.0 * half_length),
        }
    }
    /// Radius of the bounding sphere (lattice spacing for spawning).
    pub fn extent(&self) -> f64 {
        match *self {
            Grain::Ball { radius } => radius,
            Grain::Capsule {
                radius,
                half_length,
            } => radius + half_length,
        }
    }
}

/// A granular material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub name: &'static str,
    pub grain: Grain,
    /// Grain density, kg/m³.
    pub density: f64,
    pub friction: f64,
    pub restitution: f64,
    /// Angular damping of a grain (1/s): how strongly it resists rolling. Round grains of a
    /// material that does not roll (rice) get a high value.
    pub rolling_resistance: f64,
    /// Bulk packing fraction (solid volume / bulk volume) used for capacities.
    pub packing: f64,
}

impl Material {
    /// Mass of one grain, kg.
    pub fn grain_mass(&self) -> f64 {
        self.grain.volume() * self.density
    }

    /// How many grains a bulk volume holds when filled level.
    pub fn grains_in(&self, bulk_volume: f64) -> f64 {
        self.packing * bulk_volume / self.grain.volume()
    }
}

/// Almonds (pouring): ~1 g each, so 50 of them are the paper's 50 g.
pub const ALMONDS: Material = Material {
    name: "almonds",
    grain: Grain::Ball { radius: 0.0062 },
    density: 1000.0,
    friction: 0.45,
    restitution: 0.05,
    rolling_resistance: 0.5,
    packing: 0.6,
};

/// Number of almonds in the pouring task's source cup.
pub const ALMOND_COUNT: usize = 50;

/// Scooping materials, indexed by `ObjectSpec::material` (protocol `SCOOPING_MATERIALS`).
pub const SCOOPING: [Material; 4] = [
    Material {
        name: "lentils",
        grain: Grain::Ball { radius: 0.007 },
        density: 1350.0,
        friction: 0.5,
        restitution: 0.05,
        rolling_resistance: 0.5,
        packing: 0.6,
    },
    Material {
        name: "rice",
        grain: Grain::Ball { radius: 0.0068 },
        density: 1450.0,
        friction: 0.6,
        restitution: 0.05,
        rolling_resistance: 5.0,
        packing: 0.58,
    },
    Material {
        name: "beans",
        grain: Grain::Ball { radius: 0.009 },
        density: 1250.0,
        friction: 0.35,
        restitution: 0.1,
        rolling_resistance: 0.5,
        packing: 0.62,
    },
    Material {
        name: "pasta",
        grain: Grain::Capsule {
            radius: 0.006,
            half_length: 0.009,
        },
        density: 1100.0,
        friction: 0.7,
        restitution: 0.05,
        rolling_resistance: 0.5,
        packing: 0.5,
    },
];

/// Most grains a scooping bowl is filled with.
pub const MAX_BOWL_GRAINS: usize = 220;

/// Why a material could not be looked up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("granular material {0} does not exist (0..4: lentils, rice, beans, pasta)")]
pub struct UnknownMaterial(pub u16);

pub fn scooping_material(index: u16) -> Result<Material, UnknownMaterial> {
    SCOOPING
        .get(usize::from(index))
        .copied()
        .ok_or(UnknownMaterial(index))
}

/// Grain centres filling a vertical cylinder-like region from the bottom up, on a jittered
/// hexagonal-ish lattice: `radius_at(z)` bounds the region at height `z` above `z0`.
/// Returns at most `count` points; fewer if the region (up to `max_height`) is full.
pub fn lattice_fill(
    grain: &Grain,
    count: usize,
    z0: f64,
    max_height: f64,
    radius_at: &dyn Fn(f64) -> f64,
    rng: &mut ChaCha8Rng,
) -> Vec<[f64; 3]> {
    let e = grain.extent();
    let pitch = 2.0 * e * 1.05;
    let mut out = Vec::with_capacity(count);
    let mut layer = 0usize;
    'layers: loop {
        let z = e + pitch * layer as f64;
        if z + e > max_height {
            break;
        }
        let r = radius_at(z) - e * 1.1;
        let offset = if layer.is_multiple_of(2) {
            0.0
        } else {
            pitch / 2.0
        };
        let n = (r / pitch).floor() as i64 + 1;
        for ix in -n..=n {
            for iy in -n..=n {
                let x = ix as f64 * pitch + offset;
                let y = iy as f64 * pitch + offset;
                if (x * x + y * y).sqrt() > r {
                    continue;
                }
                if out.len() >= count {
                    break 'layers;
                }
                let j = |rng: &mut ChaCha8Rng| (unit(rng) - 0.5) * 0.04 * e;
                out.push([x + j(rng), y + j(rng), z0 + z + j(rng)]);
            }
        }
        layer += 1;
    }
    out
}

/// Uniform in [0, 1) from 53 random bits.
pub fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    #[test]
    fn almonds_weigh_about_a_gram_and_fifty_make_fifty_grams() {
        let m = ALMONDS.grain_mass();
        assert!((m - 0.001).abs() < 0.0001, "{m}");
        assert!((m * ALMOND_COUNT as f64 - 0.05).abs() < 0.005);
    }

    #[test]
    fn materials_differ_in_size_density_and_friction() {
        for (i, a) in SCOOPING.iter().enumerate() {
            for b in &SCOOPING[i + 1..] {
                assert!(a.grain.volume() != b.grain.volume());
                assert!(a.density != b.density);
                assert!(a.friction != b.friction);
            }
        }
        assert_eq!(scooping_material(4), Err(UnknownMaterial(4)));
    }

    #[test]
    fn lattice_fill_stays_inside_and_does_not_overlap() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let g = Grain::Ball { radius: 0.005 };
        let pts = lattice_fill(&g, 120, 0.1, 0.05, &|_| 0.04, &mut rng);
        assert_eq!(pts.len(), 120);
        for (i, p) in pts.iter().enumerate() {
            assert!((p[0] * p[0] + p[1] * p[1]).sqrt() + 0.005 <= 0.04);
            assert!(p[2] - 0.005 >= 0.1 - 2e-4);
            for q in &pts[i + 1..] {
                let d =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                assert!(d >= 0.0099, "{d}");
            }
        }
        // A full region returns fewer points than asked.
        let few = lattice_fill(&g, 10_000, 0.0, 0.02, &|_| 0.02, &mut rng);
        assert!(few.len() < 100);
    }
}
