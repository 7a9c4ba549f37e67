//! The dynamic movement primitive of NDP, integrated with plain tensor ops so gradients flow
//! from the trajectory back into the goal and forcing weights the network predicts.
//!
//! Canonical system `x ← x + (−a_x x / τ) dt`, `x₀ = 1`. Basis `ψᵢ = exp(−hᵢ (x − cᵢ)²)` with
//! `cᵢ = exp(−a_x · linspace(0, 1, N)ᵢ)` and `hᵢ = N^1.5 / cᵢ / a_x`. Forcing
//! `f = (Σ wᵢ ψᵢ / Σ ψᵢ) · x · (g − y₀)`. Transformation system, explicit Euler:
//! `dz = [a_z (b_z (g − y) − z) + f] / τ`, `y += (z / τ) dt`, `z += dz dt`, with
//! `b_z = a_z / 4` (critically damped), `z₀ = τ · dy₀`. T outputs use `dt = 1 / T` and T + 1
//! integration points of which the first (y₀) is dropped; step k uses `x_k`.

use tch::{Device, Kind, Tensor};

use crate::config::DmpConfig;

/// A DMP of `steps` outputs.
#[derive(Debug)]
pub struct Dmp {
    pub a_z: f64,
    pub b_z: f64,
    pub tau: f64,
    pub dt: f64,
    pub dy0: f64,
    steps: i64,
    /// Canonical phase x_k for k = 0..steps, as f64 (small; used as scalars).
    x: Vec<f64>,
    c: Tensor,
    h: Tensor,
}

impl Dmp {
    pub fn new(cfg: &DmpConfig, steps: i64, kind: Kind, device: Device) -> Dmp {
        let n = cfg.basis;
        let dt = 1.0 / steps.max(1) as f64;
        let mut x = Vec::with_capacity(steps as usize + 1);
        let mut xk = 1.0;
        for _ in 0..=steps {
            x.push(xk);
            xk += (-cfg.a_x * xk / cfg.tau) * dt;
        }
        let lin: Vec<f64> = (0..n)
            .map(|i| {
                if n > 1 {
                    i as f64 / (n - 1) as f64
                } else {
                    0.0
                }
            })
            .collect();
        let c: Vec<f64> = lin.iter().map(|l| (-cfg.a_x * l).exp()).collect();
        let h: Vec<f64> = c
            .iter()
            .map(|ci| (n as f64).powf(1.5) / ci / cfg.a_x)
            .collect();
        Dmp {
            a_z: cfg.a_z,
            b_z: cfg.a_z / 4.0,
            tau: cfg.tau,
            dt,
            dy0: cfg.dy0,
            steps,
            x,
            c: Tensor::from_slice(&c).to_kind(kind).to_device(device),
            h: Tensor::from_slice(&h).to_kind(kind).to_device(device),
        }
    }

    pub fn steps(&self) -> i64 {
        self.steps
    }

    /// The trajectory `[B, T, D]` (y₁ … y_T) from `y0 [B, D]`, goal `g [B, D]` and forcing
    /// weights `w [B, D, N]`.
    pub fn rollout(&self, y0: &Tensor, g: &Tensor, w: &Tensor) -> Tensor {
        let mut y = y0.shallow_clone();
        let mut z = y0.zeros_like() + self.tau * self.dy0;
        let scale = g - y0;
        let mut out = Vec::with_capacity(self.steps as usize);
        for k in 0..self.steps as usize {
            let xk = self.x[k];
            let psi = (-(&self.h) * (xk - &self.c).square()).exp();
            let f = w.matmul(&psi) / psi.sum(psi.kind()) * xk * &scale;
            let dz = (self.a_z * (self.b_z * (g - &y) - &z) + f) / self.tau;
            y = &y + &z / self.tau * self.dt;
            z = &z + dz * self.dt;
            out.push(y.shallow_clone());
        }
        Tensor::stack(&out, 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(n: i64) -> DmpConfig {
        DmpConfig {
            basis: n,
            a_z: 15.0,
            a_x: 1.0,
            tau: 1.0,
            dy0: 0.05,
            gain: 5.0,
        }
    }

    fn t(v: &[f64], shape: &[i64]) -> Tensor {
        Tensor::from_slice(v).reshape(shape)
    }

    #[test]
    fn zero_forcing_is_the_critically_damped_linear_system() {
        let steps = 299;
        let dmp = Dmp::new(&cfg(20), steps, Kind::Double, Device::Cpu);
        let (y0, g) = (0.3, -1.1);
        let y = dmp.rollout(
            &t(&[y0], &[1, 1]),
            &t(&[g], &[1, 1]),
            &Tensor::zeros([1, 1, 20], (Kind::Double, Device::Cpu)),
        );
        let ys: Vec<f64> = Vec::try_from(y.reshape([-1])).unwrap();
        // The discretised system is linear in e = (y − g, z): e_{k+1} = A e_k with
        // A = [[1, dt/τ], [−a_z b_z dt/τ, 1 − a_z dt/τ]]; iterate it in plain f64.
        let (az, bz, tau, dt) = (15.0, 15.0 / 4.0, 1.0, 1.0 / 299.0);
        let (mut e, mut z) = (y0 - g, 0.05 * tau);
        for (k, yk) in ys.iter().enumerate() {
            let (e1, z1) = (e + z * dt / tau, z + (-az * bz * e - az * z) * dt / tau);
            (e, z) = (e1, z1);
            assert!((yk - (g + e)).abs() < 1e-12, "step {k}: {yk} vs {}", g + e);
        }
        // And it approaches the continuous critically damped solution
        // y(t) = g + (e₀ + (ẏ₀ + ω e₀) t) e^{−ω t}, ω = a_z / (2τ), to Euler accuracy.
        let w = az / (2.0 * tau);
        let e0 = y0 - g;
        for (k, yk) in ys.iter().enumerate() {
            let tk = (k + 1) as f64 * dt;
            let exact = g + (e0 + (0.05 + w * e0) * tk) * (-w * tk).exp();
            assert!((yk - exact).abs() < 0.02, "t {tk}: {yk} vs {exact}");
        }
        // At t = 1 the continuous error is (e₀ + (ẏ₀ + ω e₀)) e^{−ω} ≈ 0.0066 (e₀ = 1.4).
        assert!((ys[298] - g).abs() < 0.01, "converges towards the goal");
        assert!((ys[298] - g).abs() < (ys[149] - g).abs());
    }

    #[test]
    fn gradients_match_finite_differences() {
        let (n, d, steps) = (6, 2, 30);
        let dmp = Dmp::new(&cfg(n), steps, Kind::Double, Device::Cpu);
        let y0 = t(&[0.2, -0.4], &[1, d]);
        let g0: Vec<f64> = vec![0.7, 0.1];
        let w0: Vec<f64> = (0..n * d)
            .map(|i| ((i * 7 % 11) as f64 - 5.0) * 3.0)
            .collect();
        let probe: Vec<f64> = (0..steps * d)
            .map(|i| ((i % 5) as f64 - 2.0) * 0.3)
            .collect();
        let probe = t(&probe, &[1, steps, d]);
        let loss = |g: &Tensor, w: &Tensor| (dmp.rollout(&y0, g, w) * &probe).sum(Kind::Double);
        let g = t(&g0, &[1, d]).set_requires_grad(true);
        let w = t(&w0, &[1, d, n]).set_requires_grad(true);
        loss(&g, &w).backward();
        let gg: Vec<f64> = Vec::try_from(g.grad().reshape([-1])).unwrap();
        let gw: Vec<f64> = Vec::try_from(w.grad().reshape([-1])).unwrap();
        let eps = 1e-6;
        let value = |gv: &[f64], wv: &[f64]| -> f64 {
            tch::no_grad(|| loss(&t(gv, &[1, d]), &t(wv, &[1, d, n])).double_value(&[]))
        };
        for i in 0..g0.len() {
            let (mut p, mut m) = (g0.clone(), g0.clone());
            p[i] += eps;
            m[i] -= eps;
            let fd = (value(&p, &w0) - value(&m, &w0)) / (2.0 * eps);
            assert!(
                (fd - gg[i]).abs() < 1e-6 * (1.0 + fd.abs()),
                "g{i}: {fd} vs {}",
                gg[i]
            );
        }
        for i in [0, 3, 7, 11] {
            let (mut p, mut m) = (w0.clone(), w0.clone());
            p[i] += eps;
            m[i] -= eps;
            let fd = (value(&g0, &p) - value(&g0, &m)) / (2.0 * eps);
            assert!(
                (fd - gw[i]).abs() < 1e-6 * (1.0 + fd.abs()),
                "w{i}: {fd} vs {}",
                gw[i]
            );
        }
        // The forcing term matters: non-zero weight gradients.
        assert!(gw.iter().any(|v| v.abs() > 1e-6));
    }
}
