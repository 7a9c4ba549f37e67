//! The standard normal density and tails, from the pure-Rust `libm` (so every peer gets the
//! same bits, unlike `std`, which calls the platform's C library).

const FRAC_1_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// Standard normal density.
pub(crate) fn pdf(x: f64) -> f64 {
    FRAC_1_SQRT_2PI * libm::exp(-0.5 * x * x)
}

/// Upper tail P(Z > x), accurate in relative terms for large positive x.
pub(crate) fn sf(x: f64) -> f64 {
    0.5 * libm::erfc(x * std::f64::consts::FRAC_1_SQRT_2)
}

/// P(a < Z < b) for a <= b, computed from whichever tails keep relative precision.
pub(crate) fn interval(a: f64, b: f64) -> f64 {
    interval_and_outside(a, b).0
}

/// `(P(a < Z < b), P(Z outside [a, b]))`; the second is accurate when the first is near 1.
pub(crate) fn interval_and_outside(a: f64, b: f64) -> (f64, f64) {
    if a >= 0.0 {
        let inside = sf(a) - sf(b);
        (inside, 1.0 - inside)
    } else if b <= 0.0 {
        let inside = sf(-b) - sf(-a);
        (inside, 1.0 - inside)
    } else {
        let outside = sf(b) + sf(-a);
        (1.0 - outside, outside)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        // P(Z > 1.96) and P(Z > 8) (reference values to 15+ digits).
        assert!((sf(1.96) - 0.024_997_895_148_220_43).abs() < 1e-17);
        assert!((sf(8.0) / 6.220_960_574_271_785e-16 - 1.0).abs() < 1e-13);
        assert!((interval(-1.0, 1.0) - 0.682_689_492_137_085_9).abs() < 1e-15);
        assert!((pdf(0.0) - FRAC_1_SQRT_2PI).abs() == 0.0);
    }
}
