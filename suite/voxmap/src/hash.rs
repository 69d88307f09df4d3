//! A small, fast, deterministic hasher for block keys (`IVec3`): a multiplicative
//! rotate-xor-multiply hash in the style of rustc's FxHash. Not DoS-resistant; keys are ours.

use std::hash::{BuildHasher, Hasher};

/// Multiplier of the hash (FxHash's 64-bit constant).
const SEED: u64 = 0x51_7c_c1_b7_27_22_0a_95;

/// The hasher state.
#[derive(Debug, Clone, Copy, Default)]
pub struct FastHasher {
    hash: u64,
}

impl FastHasher {
    #[inline]
    fn add(&mut self, word: u64) {
        self.hash = (self.hash.rotate_left(5) ^ word).wrapping_mul(SEED);
    }
}

impl Hasher for FastHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for chunk in &mut chunks {
            let mut word = [0u8; 8];
            word.copy_from_slice(chunk);
            self.add(u64::from_le_bytes(word));
        }
        for &b in chunks.remainder() {
            self.add(u64::from(b));
        }
    }

    #[inline]
    fn write_u32(&mut self, i: u32) {
        self.add(u64::from(i));
    }

    #[inline]
    fn write_i32(&mut self, i: i32) {
        self.add(u64::from(i as u32));
    }

    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.add(i);
    }

    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.add(i as u64);
    }

    #[inline]
    fn finish(&self) -> u64 {
        // Hash tables take their bucket from the low bits and a tag from the high bits: fold
        // the well-mixed high half down so both are good.
        self.hash ^ (self.hash >> 32)
    }
}

/// Builds [`FastHasher`]s; use as `HashMap<K, V, FastHasherBuilder>`.
#[derive(Debug, Clone, Copy, Default)]
pub struct FastHasherBuilder;

impl BuildHasher for FastHasherBuilder {
    type Hasher = FastHasher;

    #[inline]
    fn build_hasher(&self) -> FastHasher {
        FastHasher::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::IVec3;
    use std::collections::HashSet;

    #[test]
    fn neighbouring_keys_spread_over_buckets() {
        let b = FastHasherBuilder;
        let mut low_bits = HashSet::new();
        for x in -8..8 {
            for y in -8..8 {
                for z in -2..2 {
                    low_bits.insert(b.hash_one(IVec3::new(x, y, z)) & 1023);
                }
            }
        }
        // 1024 keys into 1024 buckets: a decent hash fills well over half of them.
        assert!(low_bits.len() > 550, "{} distinct buckets", low_bits.len());
        assert_eq!(b.hash_one(IVec3::ONE), b.hash_one(IVec3::ONE));
        assert_ne!(b.hash_one(IVec3::X), b.hash_one(IVec3::Y));
    }
}
