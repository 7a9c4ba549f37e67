//! Conversions between the f64 nalgebra types of the robot model and rapier's f32 glam types.
//!
//! rapier 0.36 speaks glam (`Vec3`, `Quat`, `Pose3`) at its boundary; the kinematics, IK and
//! experts work in f64 nalgebra. Keeping every crossing in this one module makes the
//! precision loss explicit and the rest of the code free of ad-hoc casts.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};

/// f64 vector to rapier vector.
pub fn vec_to_rapier(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// Rapier vector to f64 vector.
pub fn vec_from_rapier(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// f64 isometry to rapier pose.
pub fn pose_to_rapier(p: &Isometry3<f64>) -> Pose {
    let q = p.rotation.quaternion();
    let rot = Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize();
    Pose::from_parts(vec_to_rapier(&p.translation.vector), rot)
}

/// Rapier pose to f64 isometry.
pub fn pose_from_rapier(p: &Pose) -> Isometry3<f64> {
    let r = p.rotation;
    let q = UnitQuaternion::from_quaternion(Quaternion::new(
        f64::from(r.w),
        f64::from(r.x),
        f64::from(r.y),
        f64::from(r.z),
    ));
    Isometry3::from_parts(Translation3::from(vec_from_rapier(p.translation)), q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_round_trip_through_rapier_within_f32_precision() {
        let p = Isometry3::from_parts(
            Translation3::new(0.5, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0),
        );
        let back = pose_from_rapier(&pose_to_rapier(&p));
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-6);
        let v = Vector3::new(1.0, 2.0, 3.0);
        let w = pose_to_rapier(&p).transform_point(vec_to_rapier(&v));
        assert!((vec_from_rapier(w) - p.transform_point(&v.into()).coords).norm() < 1e-5);
    }
}
