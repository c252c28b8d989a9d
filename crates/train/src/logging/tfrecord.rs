//! TFRecord framing, the container of TensorBoard event files, with its CRC-32C checksums.
//!
//! In: the bytes of a file (or data to frame). Out: the records' data with their byte offsets,
//! or [`LogError::Truncated`] / [`LogError::Checksum`] naming the file and the offset.
//!
//! A record is `u64 LE length | u32 LE masked CRC32C of the 8 length bytes | data | u32 LE
//! masked CRC32C of the data` (TensorFlow `core/lib/io/record_writer.cc`, which tensorboard-rs
//! follows). The checksums are tensorboard-rs's own `masked_crc32c`, the function its writer
//! frames records with.

use std::path::Path;

use tensorboard_rs::masked_crc32c::masked_crc32c;

use super::LogError;

/// Appends `data` to `out` framed as one TFRecord.
pub(crate) fn encode_record(data: &[u8], out: &mut Vec<u8>) {
    let length = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&length);
    out.extend_from_slice(&masked_crc32c(&length).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
}

/// Iterates the TFRecords of an event file's bytes, yielding `(offset, data)`; after the first
/// error it stops.
pub(crate) struct Records<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
    failed: bool,
}

impl<'a> Records<'a> {
    pub(crate) fn new(bytes: &'a [u8], path: &'a Path) -> Self {
        Self {
            bytes,
            pos: 0,
            path,
            failed: false,
        }
    }

    fn next_record(&mut self) -> Result<(u64, &'a [u8]), LogError> {
        let offset = self.pos as u64;
        let rest = &self.bytes[self.pos..];
        let truncated = |detail| LogError::Truncated {
            path: self.path.to_path_buf(),
            offset,
            detail,
        };
        let checksum = |part| LogError::Checksum {
            path: self.path.to_path_buf(),
            offset,
            part,
        };
        if rest.len() < 12 {
            return Err(truncated("the 12-byte header is incomplete"));
        }
        let (length_bytes, length_crc) = (&rest[..8], u32_le(&rest[8..12]));
        if masked_crc32c(length_bytes) != length_crc {
            return Err(checksum("length"));
        }
        let length = u64::from_le_bytes(length_bytes.try_into().expect("slice of 8 bytes"));
        let body = &rest[12..];
        let fits = usize::try_from(length)
            .ok()
            .filter(|len| len.checked_add(4).is_some_and(|n| n <= body.len()));
        let Some(len) = fits else {
            return Err(truncated("the data or its checksum is missing"));
        };
        let (data, data_crc) = (&body[..len], u32_le(&body[len..len + 4]));
        if masked_crc32c(data) != data_crc {
            return Err(checksum("data"));
        }
        self.pos += 12 + len + 4;
        Ok((offset, data))
    }
}

impl<'a> Iterator for Records<'a> {
    type Item = Result<(u64, &'a [u8]), LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.pos == self.bytes.len() {
            return None;
        }
        let record = self.next_record();
        self.failed = record.is_err();
        Some(record)
    }
}

fn u32_le(bytes: &[u8]) -> u32 {
    u32::from_le_bytes(bytes.try_into().expect("slice of 4 bytes"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_published_check_values() {
        use tensorboard_rs::masked_crc32c::crc32c;
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        // RFC 3720 appendix B.4.
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xffu8; 32]), 0x62A8_AB43);
        assert_eq!(crc32c(&(0u8..32).collect::<Vec<_>>()), 0x46DD_794E);
        // TensorFlow's mask: rotate right by 15, add 0xa282ead8.
        assert_eq!(
            masked_crc32c(b"123456789"),
            0xE306_9283u32.rotate_right(15).wrapping_add(0xa282_ead8)
        );
    }

    #[test]
    fn records_round_trip_and_damage_is_found() {
        let path = Path::new("test.tfevents");
        let mut bytes = Vec::new();
        for data in [&b""[..], b"first", &[7u8; 300]] {
            encode_record(data, &mut bytes);
        }
        let read: Vec<_> = Records::new(&bytes, path).map(Result::unwrap).collect();
        assert_eq!(read, [(0, &b""[..]), (16, b"first"), (37, &[7u8; 300][..])]);
        let mut flipped = bytes.clone();
        flipped[16 + 12 + 2] ^= 4;
        let errors: Vec<_> = Records::new(&flipped, path)
            .filter_map(Result::err)
            .collect();
        assert!(
            matches!(
                errors[..],
                [LogError::Checksum {
                    offset: 16,
                    part: "data",
                    ..
                }]
            ),
            "{errors:?}"
        );
        let cut: Vec<_> = Records::new(&bytes[..bytes.len() - 1], path).collect();
        assert_eq!(
            cut.len(),
            3,
            "two good records, then the error, then nothing"
        );
        assert!(
            matches!(cut[2], Err(LogError::Truncated { offset: 37, .. })),
            "{:?}",
            cut[2]
        );
    }
}
