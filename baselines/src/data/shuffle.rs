//! Seeded shuffling: epoch e of a run seeded s visits samples in a permutation that depends
//! only on (s, e), so a resumed run sees the same batches it would have seen uninterrupted.

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};

/// The rng of `purpose` in epoch `epoch` of a run seeded `seed`.
pub fn rng(seed: u64, epoch: usize, purpose: u64) -> ChaCha8Rng {
    let mut r =
        ChaCha8Rng::seed_from_u64(seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    r.set_stream(purpose);
    r
}

/// A uniform draw in [0, 1).
pub fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Fisher–Yates permutation of 0..n.
pub fn permutation(n: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        p.swap(i, j);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutations_are_seeded_and_complete() {
        let a = permutation(50, &mut rng(3, 1, 0));
        assert_eq!(a, permutation(50, &mut rng(3, 1, 0)));
        assert_ne!(a, permutation(50, &mut rng(3, 2, 0)));
        let mut s = a.clone();
        s.sort();
        assert_eq!(s, (0..50).collect::<Vec<_>>());
    }
}
