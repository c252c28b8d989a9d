//! IMA ADPCM (4 bits per sample), the page's audio encoding.
//!
//! Why: a 10-minute pair must fit a 30 MB page with both tracks. 16-bit PCM at 16 kHz is
//! 19.2 MB per person (25.6 MB as base64) — too big. 8 kHz mu-law is the same size as 16 kHz
//! ADPCM but drops everything above 4 kHz; ADPCM keeps the full 16 kHz pipeline band (what the
//! speech features see) at 64 kbit/s: 4.8 MB per person per 10 minutes, 6.4 MB as base64. The
//! decoder is 25 lines of JS (`decodeAdpcm` in `web/viewer.js`), the same arithmetic as
//! [`decode`] here. One continuous stream (no blocks): the page decodes it whole.
//!
//! Format: the algorithm of the IMA/DVI ADPCM recommendation (step table of 89 sizes, index
//! table), predictor and index starting at 0; two samples per byte, the first in the low
//! nibble; an odd count is padded with a zero nibble.

const STEPS: [i32; 89] = [
    7, 8, 9, 10, 11, 12, 13, 14, 16, 17, 19, 21, 23, 25, 28, 31, 34, 37, 41, 45, 50, 55, 60, 66,
    73, 80, 88, 97, 107, 118, 130, 143, 157, 173, 190, 209, 230, 253, 279, 307, 337, 371, 408, 449,
    494, 544, 598, 658, 724, 796, 876, 963, 1060, 1166, 1282, 1411, 1552, 1707, 1878, 2066, 2272,
    2499, 2749, 3024, 3327, 3660, 4026, 4428, 4871, 5358, 5894, 6484, 7132, 7845, 8630, 9493,
    10442, 11487, 12635, 13899, 15289, 16818, 18500, 20350, 22385, 24623, 27086, 29794, 32767,
];
const INDEX_ADJUST: [i32; 8] = [-1, -1, -1, -1, 2, 4, 6, 8];

#[derive(Debug, Clone, Copy, Default)]
struct State {
    predictor: i32,
    index: i32,
}

impl State {
    /// Applies nibble `code` and returns the new sample.
    fn step(&mut self, code: u8) -> i16 {
        let step = STEPS[self.index as usize];
        let mut diff = step >> 3;
        if code & 4 != 0 {
            diff += step;
        }
        if code & 2 != 0 {
            diff += step >> 1;
        }
        if code & 1 != 0 {
            diff += step >> 2;
        }
        if code & 8 != 0 {
            self.predictor -= diff;
        } else {
            self.predictor += diff;
        }
        self.predictor = self.predictor.clamp(-32768, 32767);
        self.index = (self.index + INDEX_ADJUST[usize::from(code & 7)]).clamp(0, 88);
        self.predictor as i16
    }

    fn encode(&mut self, sample: i16) -> u8 {
        let step = STEPS[self.index as usize];
        let mut diff = i32::from(sample) - self.predictor;
        let mut code = 0u8;
        if diff < 0 {
            code = 8;
            diff = -diff;
        }
        let mut s = step;
        for bit in [4u8, 2, 1] {
            if diff >= s {
                code |= bit;
                diff -= s;
            }
            s >>= 1;
        }
        // The decoder's reconstruction keeps predictor and index in step with the encoder.
        self.step(code);
        code
    }
}

/// Float samples (nominally in [-1, 1]; clipped) to 16-bit integers.
pub fn to_i16(samples: &[f32]) -> Vec<i16> {
    samples
        .iter()
        .map(|&s| (f64::from(s) * 32767.0).round().clamp(-32768.0, 32767.0) as i16)
        .collect()
}

/// Encodes 16-bit samples: `ceil(len / 2)` bytes.
pub fn encode(samples: &[i16]) -> Vec<u8> {
    let mut state = State::default();
    samples
        .chunks(2)
        .map(|pair| {
            let lo = state.encode(pair[0]);
            let hi = pair.get(1).map_or(0, |&s| state.encode(s));
            lo | (hi << 4)
        })
        .collect()
}

/// Decodes `len` samples from [`encode`]'s bytes.
pub fn decode(bytes: &[u8], len: usize) -> Vec<i16> {
    let mut state = State::default();
    let mut out = Vec::with_capacity(len);
    for &b in bytes {
        for code in [b & 15, b >> 4] {
            if out.len() < len {
                out.push(state.step(code));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speech_band_tone_survives_with_good_snr() {
        // A 440 Hz + 2.5 kHz mixture at 16 kHz, half scale, with a silent start.
        let n = 16_000;
        let x: Vec<f32> = (0..n)
            .map(|i| {
                let t = i as f32 / 16_000.0;
                if i < 800 {
                    0.0
                } else {
                    0.35 * (t * 440.0 * std::f32::consts::TAU).sin()
                        + 0.15 * (t * 2500.0 * std::f32::consts::TAU).sin()
                }
            })
            .collect();
        let pcm = to_i16(&x);
        let bytes = encode(&pcm);
        assert_eq!(bytes.len(), n / 2);
        let back = decode(&bytes, n);
        assert_eq!(back.len(), n);
        let (mut sig, mut err) = (0f64, 0f64);
        for (a, b) in pcm.iter().zip(&back).skip(1600) {
            sig += f64::from(*a).powi(2);
            err += (f64::from(*a) - f64::from(*b)).powi(2);
        }
        let snr_db = 10.0 * (sig / err).log10();
        assert!(snr_db > 20.0, "ADPCM SNR {snr_db:.1} dB");
        // Silence stays (near) silent.
        assert!(back[..800].iter().all(|s| s.abs() < 8));
    }

    #[test]
    fn odd_lengths_and_clipping() {
        let pcm = to_i16(&[2.0, -2.0, 0.0]);
        assert_eq!(pcm, vec![32767, -32768, 0]);
        let bytes = encode(&pcm);
        assert_eq!(bytes.len(), 2);
        assert_eq!(decode(&bytes, 3).len(), 3);
    }
}
