//! The page's motion encoding: world joint positions -> integers -> second-order time
//! differences -> zigzag LEB128 varints -> gzip -> base64. `web/viewer.js` undoes each step
//! (`DecompressionStream("gzip")`, varint decode, two prefix sums, times the step).
//!
//! Why this shape: positions are quantised to [`POSITION_STEP`] (1 mm, so the decoded value is
//! within 0.5 mm of the FK); the stream is coordinate-major (all frames of joint 0 x, then
//! joint 0 y, ...), so each stream is one smooth curve whose second difference (acceleration
//! times dt^2) is a few millimetres: most varints are one byte, and gzip then removes most of
//! what is left. Measured on a 10-minute synthetic pair: see the crate docs.

use base64::Engine;
use dyad_data::rotation::Vec3;
use flate2::Compression;
use flate2::write::GzEncoder;
use std::io::Write;

/// Metres per integer unit of an encoded position (1 mm).
pub const POSITION_STEP: f64 = 0.001;

/// Encodes `positions` (`[frames][joints]`, metres) into the gzip stream the page decodes:
/// for stream `s = joint * 3 + axis`, frames in order, the zigzag varint of the second
/// difference of `round(value / POSITION_STEP)` (values before frame 0 count as 0).
pub fn encode_positions(positions: &[Vec<Vec3>], joints: usize) -> Vec<u8> {
    let frames = positions.len();
    let mut raw = Vec::with_capacity(frames * joints * 3 + 16);
    for j in 0..joints {
        for axis in 0..3 {
            let (mut prev, mut prev_d) = (0i64, 0i64);
            for frame in positions {
                let p = frame[j];
                let v = [p.x, p.y, p.z][axis];
                let q = (v / POSITION_STEP).round() as i64;
                let d = q - prev;
                put_varint(&mut raw, zigzag(d - prev_d));
                prev = q;
                prev_d = d;
            }
        }
    }
    gzip(&raw)
}

/// Inverse of [`encode_positions`] (used by tests and to check a page): `[frames][joints]`.
pub fn decode_positions(
    gz: &[u8],
    frames: usize,
    joints: usize,
) -> std::io::Result<Vec<Vec<Vec3>>> {
    let raw = gunzip(gz)?;
    let mut out = vec![vec![Vec3::ZERO; joints]; frames];
    let mut at = 0usize;
    for j in 0..joints {
        for axis in 0..3 {
            let (mut q, mut d) = (0i64, 0i64);
            for frame in out.iter_mut() {
                let (v, used) = get_varint(&raw[at..]).ok_or_else(|| {
                    std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "truncated varint")
                })?;
                at += used;
                d += unzigzag(v);
                q += d;
                let value = q as f64 * POSITION_STEP;
                match axis {
                    0 => frame[j].x = value,
                    1 => frame[j].y = value,
                    _ => frame[j].z = value,
                }
            }
        }
    }
    Ok(out)
}

/// gzip at the best compression level.
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = GzEncoder::new(Vec::new(), Compression::best());
    enc.write_all(bytes)
        .expect("writing into a Vec<u8> cannot fail");
    enc.finish()
        .expect("finishing a gzip stream into a Vec<u8> cannot fail")
}

/// Inverse of [`gzip`].
pub fn gunzip(bytes: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut dec = flate2::write::GzDecoder::new(&mut out);
    dec.write_all(bytes)?;
    dec.finish()?;
    Ok(out)
}

fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8 & 0x7f) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn get_varint(bytes: &[u8]) -> Option<(u64, usize)> {
    let mut v = 0u64;
    for (i, &b) in bytes.iter().enumerate().take(10) {
        v |= u64::from(b & 0x7f) << (7 * i);
        if b & 0x80 == 0 {
            return Some((v, i + 1));
        }
    }
    None
}

/// Standard base64 with padding (RFC 4648; the `base64` crate's `STANDARD` engine), as
/// `fetch("data:...;base64,")` reads it.
pub fn base64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// Inverse of [`base64`] (surrounding white space ignored); `None` on a character outside
/// the alphabet or a bad length.
pub fn unbase64(text: &str) -> Option<Vec<u8>> {
    base64::engine::general_purpose::STANDARD
        .decode(text.trim())
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zigzag_and_varints_round_trip_extremes() {
        for v in [0i64, 1, -1, 63, -64, 64, 1 << 40, -(1 << 40), i64::MAX / 2] {
            assert_eq!(unzigzag(zigzag(v)), v);
            let mut buf = Vec::new();
            put_varint(&mut buf, zigzag(v));
            assert_eq!(get_varint(&buf), Some((zigzag(v), buf.len())));
        }
        // Small magnitudes take one byte: the common case of a smooth curve.
        let mut buf = Vec::new();
        put_varint(&mut buf, zigzag(-60));
        assert_eq!(buf.len(), 1);
    }

    #[test]
    fn positions_round_trip_within_half_a_step() {
        let (frames, joints) = (50, 4);
        let positions: Vec<Vec<Vec3>> = (0..frames)
            .map(|f| {
                (0..joints)
                    .map(|j| {
                        let t = f as f64 / 30.0;
                        Vec3::new(
                            (t * 3.1 + j as f64).sin() * 2.0 - 40.0,
                            1.0 + 0.3 * (t * 7.0).cos(),
                            123.4567 * j as f64 - t,
                        )
                    })
                    .collect()
            })
            .collect();
        let gz = encode_positions(&positions, joints);
        let back = decode_positions(&gz, frames, joints).unwrap();
        for (a, b) in positions.iter().flatten().zip(back.iter().flatten()) {
            assert!(
                (*a - *b).norm() <= 0.5e-3 * 3f64.sqrt() + 1e-12,
                "{a:?} {b:?}"
            );
        }
    }

    #[test]
    fn base64_matches_rfc4648_vectors_and_round_trips() {
        for (plain, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), enc);
            assert_eq!(unbase64(enc).unwrap(), plain.as_bytes());
        }
        let bytes: Vec<u8> = (0..=255).collect();
        assert_eq!(unbase64(&base64(&bytes)).unwrap(), bytes);
        assert!(unbase64("Zm9").is_none());
    }

    #[test]
    fn gzip_round_trips() {
        let data: Vec<u8> = (0..10_000u32).map(|i| (i % 7) as u8).collect();
        let z = gzip(&data);
        assert!(z.len() < data.len() / 10);
        assert_eq!(gunzip(&z).unwrap(), data);
    }
}
