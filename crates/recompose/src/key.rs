//! Sample keys and their random streams.
//!
//! A sample is a pure function of (databases, configuration, seed, epoch, index). Every random
//! decision draws from its own generator, seeded by a hash of (seed, epoch, index, stream), so
//! adding a draw to one decision never shifts another. The generator is PCG-64 (`rand_pcg`),
//! whose output stream is fixed by its specification and documented as portable across
//! platforms and versions; the hash is SplitMix64's finaliser.

use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::Serialize;

/// The key of one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct SampleKey {
    /// User seed.
    pub seed: u64,
    /// Epoch.
    pub epoch: u64,
    /// Index into the scene database's frames.
    pub index: u64,
}

/// The decision a generator serves. The discriminants are part of the format: never renumber.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Raw or empty scene (drawn per block of consecutive indices).
    Mix = 1,
    /// How many objects.
    Count = 2,
    /// Occlusion threshold τ_o.
    Occlusion = 3,
    /// Freespace positions and their jitter.
    Position = 4,
    /// Which object goes to a position.
    Object = 5,
    /// Rig perturbation.
    Rig = 6,
    /// The order of an epoch's samples in an exported info file (`ringaug epochs`).
    Order = 7,
    /// Whether an inserted object of a clip moves, and how fast.
    Motion = 8,
}

fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A 256-bit seed from any list of words (order matters).
fn seed_words(words: &[u64]) -> [u8; 32] {
    let mut h = 0x5249_4E47_4155_4721u64; // "RINGAUG!"
    for w in words {
        h = mix64(h ^ mix64(*w));
    }
    let mut out = [0u8; 32];
    for (i, chunk) in out.chunks_mut(8).enumerate() {
        h = mix64(h.wrapping_add(i as u64));
        chunk.copy_from_slice(&h.to_le_bytes());
    }
    out
}

impl SampleKey {
    /// The key (seed, epoch, index).
    pub const fn new(seed: u64, epoch: u64, index: u64) -> Self {
        Self { seed, epoch, index }
    }

    /// The generator of `stream` for this sample.
    pub fn rng(&self, stream: Stream) -> Pcg64 {
        Pcg64::from_seed(seed_words(&[self.seed, self.epoch, self.index, stream as u64]))
    }

    /// The generator of `stream` for the block of `block_size` consecutive indices holding
    /// this sample (decisions that must agree across a batch, like the raw/empty mix).
    pub fn block_rng(&self, stream: Stream, block_size: u64) -> Pcg64 {
        let block = self.index / block_size.max(1);
        Pcg64::from_seed(seed_words(&[self.seed, self.epoch, u64::MAX - block, stream as u64]))
    }
}

/// The key of one clip ([`Recomposer::clip`](crate::Recomposer::clip)): L consecutive frames
/// of one segment recomposed together, a pure function of (databases, configuration, seed,
/// epoch, clip). Its streams are apart from every sample's.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct ClipKey {
    /// User seed.
    pub seed: u64,
    /// Epoch.
    pub epoch: u64,
    /// Index into the database's clips ([`Recomposer::clip_frames`](crate::Recomposer::clip_frames)).
    pub clip: u64,
}

/// The word that sets a clip's streams apart from a sample's ("CLIP").
const CLIP_DOMAIN: u64 = 0x434C_4950;

impl ClipKey {
    /// The key (seed, epoch, clip).
    pub const fn new(seed: u64, epoch: u64, clip: u64) -> Self {
        Self { seed, epoch, clip }
    }

    /// The generator of `stream` for this clip.
    pub fn rng(&self, stream: Stream) -> Pcg64 {
        Pcg64::from_seed(seed_words(&[self.seed, self.epoch, self.clip, stream as u64, CLIP_DOMAIN]))
    }

    /// The generator of `stream` for the block of `block_size` consecutive clips holding this one.
    pub fn block_rng(&self, stream: Stream, block_size: u64) -> Pcg64 {
        let block = self.clip / block_size.max(1);
        Pcg64::from_seed(seed_words(&[self.seed, self.epoch, u64::MAX - block, stream as u64, CLIP_DOMAIN]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_and_keys_differ_and_repeat() {
        let k = SampleKey::new(1, 2, 3);
        let a = k.rng(Stream::Position).next_u64();
        assert_eq!(a, k.rng(Stream::Position).next_u64());
        assert_ne!(a, k.rng(Stream::Object).next_u64());
        assert_ne!(a, SampleKey::new(1, 3, 3).rng(Stream::Position).next_u64());
        assert_ne!(a, SampleKey::new(1, 2, 4).rng(Stream::Position).next_u64());
        // One block, one generator.
        let b = |i| SampleKey::new(1, 2, i).block_rng(Stream::Mix, 16).next_u64();
        assert_eq!(b(0), b(15));
        assert_ne!(b(15), b(16));
    }
}
