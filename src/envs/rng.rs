//! Reproducible random streams and their snapshots.
//!
//! Every environment owns one ChaCha8 stream: key from the run seed, stream number from the
//! environment index, so environment i draws the same numbers whatever the thread count and
//! whatever the other environments do. A stream's position is a (seed, stream, word position)
//! triple, which is all a checkpoint needs to resume it exactly.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The stream of environment `index` in a run seeded with `seed`: ChaCha8 keyed by
/// `seed_from_u64(seed)`, stream number `index + 1` (stream 0 is left to the trainer).
pub fn env_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64 + 1);
    rng
}

/// The exact position of a ChaCha8 stream, for checkpoints.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngSnapshot {
    /// The 256-bit key.
    pub seed: [u8; 32],
    /// The stream number.
    pub stream: u64,
    /// The position in 32-bit words, as a decimal string (JSON numbers cannot hold a u128).
    pub word_pos: String,
}

impl RngSnapshot {
    /// The snapshot of `rng`'s current position.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self { seed: rng.get_seed(), stream: rng.get_stream(), word_pos: rng.get_word_pos().to_string() }
    }

    /// The stream at the snapshot's position; `None` if the position string is not a u128.
    pub fn restore(&self) -> Option<ChaCha8Rng> {
        let pos: u128 = self.word_pos.parse().ok()?;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(pos);
        Some(rng)
    }
}
