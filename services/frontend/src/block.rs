//! The shared-memory layout of one IQ block: a fixed-layout header (iceoryx2 user header) and
//! a slice of complex samples (the payload), both `#[repr(C)]` plain data.

use cellnav_dsp::iq::SampleFormat;
use iceoryx2::prelude::ZeroCopySend;
use num_complex::Complex;

/// Largest number of samples in one block: the publisher's fixed slice capacity
/// (65 536 complex f32 = 512 KiB; 34 ms at 1.92 Msps, 3.4 ms at 19.2 Msps).
pub const MAX_BLOCK_SAMPLES: usize = 65_536;

/// One complex baseband sample in shared memory (full scale +-1, see `cellnav_dsp::iq`).
///
/// Same layout as `num_complex::Complex<f32>` (`#[repr(C)]`, two `f32`, no padding): both are
/// `bytemuck::Pod`, so a block reads as `&[Complex<f32>]` in place
/// ([`crate::ReceivedBlock::complex_samples`]).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[type_name("cellnav::IqSample.v1")]
#[repr(C)]
pub struct IqSample {
    /// In-phase component.
    pub re: f32,
    /// Quadrature component.
    pub im: f32,
}

impl From<Complex<f32>> for IqSample {
    fn from(c: Complex<f32>) -> Self {
        Self { re: c.re, im: c.im }
    }
}

impl From<IqSample> for Complex<f32> {
    fn from(s: IqSample) -> Self {
        Complex::new(s.re, s.im)
    }
}

/// Code of the source file's sample format in [`IqBlockHeader::source_format`] (the payload
/// itself is always complex f32).
pub fn format_code(format: SampleFormat) -> u32 {
    match format {
        SampleFormat::Cf32Le => 1,
        SampleFormat::Ci16Le => 2,
        SampleFormat::Ci8 => 3,
        SampleFormat::Cu8 => 4,
        // SampleFormat is exhaustive today; a new format gets a new code here.
    }
}

/// Inverse of [`format_code`].
pub fn format_from_code(code: u32) -> Option<SampleFormat> {
    SampleFormat::ALL
        .into_iter()
        .find(|f| format_code(*f) == code)
}

/// Metadata of one block, written by the front end into the iceoryx2 user header.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cellnav::IqBlockHeader.v1")]
#[repr(C)]
pub struct IqBlockHeader {
    /// Identifies one run of a front end: a restarted front end has a new id, and its
    /// sequence numbers start again at 0.
    pub stream_id: u64,
    /// Block number within the stream, from 0, without gaps at the sender.
    pub sequence: u64,
    /// Index of the block's first sample in the stream (samples since the stream started).
    pub first_sample_index: u64,
    /// GPS time of the block's first sample, ns since the GPS epoch (1980-01-06T00:00:00).
    pub timestamp_gps_ns: i64,
    /// Wall-clock time the block was sent (Unix ns): delivery latency monitoring.
    pub sent_unix_ns: i64,
    /// Complex sample rate, Hz.
    pub sample_rate_hz: f64,
    /// RF centre frequency, Hz.
    pub center_frequency_hz: f64,
    /// Samples in the payload (equals the payload slice length).
    pub sample_count: u32,
    /// [`format_code`] of the source's sample format.
    pub source_format: u32,
}

/// FNV-1a 64-bit hash of the samples' bit patterns: a cheap content check for tests and the
/// `monitor` command.
pub fn samples_hash<'a>(samples: impl IntoIterator<Item = &'a IqSample>) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h = OFFSET;
    for s in samples {
        for b in
            s.re.to_bits()
                .to_le_bytes()
                .into_iter()
                .chain(s.im.to_bits().to_le_bytes())
        {
            h ^= u64::from(b);
            h = h.wrapping_mul(PRIME);
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_codes_round_trip() {
        for f in SampleFormat::ALL {
            assert_eq!(format_from_code(format_code(f)), Some(f));
        }
        assert_eq!(format_from_code(0), None);
    }

    #[test]
    fn hash_is_fnv1a_of_the_le_bytes() {
        // FNV-1a 64 of the 8 zero bytes of one zero sample, computed independently.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for _ in 0..8 {
            h = h.wrapping_mul(0x100_0000_01b3);
        }
        assert_eq!(samples_hash(&[IqSample::default()]), h);
        assert_ne!(
            samples_hash(&[IqSample { re: 1.0, im: 0.0 }]),
            samples_hash(&[IqSample { re: 0.0, im: 1.0 }])
        );
    }
}
