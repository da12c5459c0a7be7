//! Helpers of the LTE integration tests: the srsRAN recordings of `../shared/data/lte/srsran`
//! (see its `SOURCE.md`), read as raw little-endian complex float32 and skipped with a message
//! when the folder is absent; a standard normal deviate for the synthetic noise.
#![allow(dead_code)]

use num_complex::Complex32;
use rand_chacha::ChaCha8Rng;
use rand_core::Rng;
use std::path::PathBuf;

/// The recordings' folder.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/lte/srsran")
}

/// Raw interleaved little-endian complex float32, no header; `None` (with a printed reason)
/// when the file is absent.
pub fn read_cf32(name: &str) -> Option<Vec<Complex32>> {
    let path = data_dir().join(name);
    let Ok(bytes) = std::fs::read(&path) else {
        eprintln!("skipping: {} not found", path.display());
        return None;
    };
    Some(
        bytes
            .chunks_exact(8)
            .map(|c| {
                let re = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                let im = f32::from_le_bytes([c[4], c[5], c[6], c[7]]);
                Complex32::new(re, im)
            })
            .collect(),
    )
}

/// A standard normal deviate (Box-Muller on two 53-bit uniforms).
pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = ((rng.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
    let u2 = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
