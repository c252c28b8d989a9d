//! Semantic tokens (SPEC 3.2): where they come from and which one each motion frame sees.
//!
//! In: a `<clip>.tokens.npy` (1-D integer array at 50 Hz, e.g. SpeechTokenizer's first RVQ
//! layer written by `tools/speechtokenizer_export.py`) or a [`Codebook`] for the built-in
//! MFCC tokenizer, or nothing. Out: one token per motion frame. Motion frame `k` (centre time
//! `k / fps`) sees the 50 Hz token nearest in time, `j = round(k * 50 / fps)`, clamped to the
//! last token. Token `j` is taken to sit at `j / 50` s: our MFCC frames are centred there by
//! construction; SpeechTokenizer's encoder frame `j` covers 320 samples from `j * 20` ms, so
//! its tokens may sit up to 10 ms later, well under one motion frame (33 ms).

use std::path::{Path, PathBuf};

use npyz::{DType, NpyFile, TypeChar};

use super::codebook::Codebook;
use super::error::AudioError;
use super::mfcc::TOKEN_RATE;

/// Where a clip's tokens come from.
#[derive(Debug, Clone, PartialEq)]
pub enum TokenSource {
    /// No tokens: rows carry `token = None` (written as -1 in CSV).
    None,
    /// Precomputed 50 Hz tokens (from a `.tokens.npy`).
    Precomputed(Vec<u32>),
    /// The built-in tokenizer with this codebook.
    Codebook(Box<Codebook>),
}

/// `<clip>.tokens.npy` next to `<clip>.wav` (the extension of `wav_path` replaced).
pub fn tokens_path(wav_path: &Path) -> PathBuf {
    wav_path.with_extension("tokens.npy")
}

/// The 50 Hz token index motion frame `k` sees: `round(k * 50 / fps)`, half up.
pub fn token_index(k: usize, fps: u32) -> usize {
    let num = 2 * k as u128 * u128::from(TOKEN_RATE) + u128::from(fps);
    (num / (2 * u128::from(fps))) as usize
}

/// Reads a 1-D (or `[1, T]` / `[T, 1]`) non-negative integer `.npy` of tokens.
pub fn read_tokens(path: &Path) -> Result<Vec<u32>, AudioError> {
    let bad = |reason: String| AudioError::BadTokens {
        path: path.to_path_buf(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
    let len = file.metadata().map_err(|e| bad(e.to_string()))?.len();
    decode_tokens(std::io::BufReader::new(file), len, path)
}

/// [`read_tokens`] of a file's bytes (`path` only names it in errors).
pub fn parse_tokens(bytes: &[u8], path: &Path) -> Result<Vec<u32>, AudioError> {
    decode_tokens(bytes, bytes.len() as u64, path)
}

/// Reads tokens from `reader`, a file of `len` bytes: a shape that claims more values than
/// the file holds is refused before anything is allocated for it.
fn decode_tokens<R: std::io::Read>(
    mut reader: R,
    len: u64,
    path: &Path,
) -> Result<Vec<u32>, AudioError> {
    let bad = |reason: String| AudioError::BadTokens {
        path: path.to_path_buf(),
        reason,
    };
    let head = read_npy_header(&mut reader).map_err(bad)?;
    let npy = NpyFile::new(std::io::Read::chain(std::io::Cursor::new(head), reader))
        .map_err(|e| bad(e.to_string()))?;
    let shape = npy.shape().to_vec();
    let ok_shape = match shape.as_slice() {
        [_] => true,
        [a, b] => *a == 1 || *b == 1,
        _ => false,
    };
    if !ok_shape {
        return Err(bad(format!("shape {shape:?}")));
    }
    let (kind, size) = match npy.dtype() {
        DType::Plain(t) => (t.type_char(), t.size_field()),
        other => return Err(bad(format!("dtype {}", other.descr()))),
    };
    let claimed = shape.iter().try_fold(size, |acc, &d| acc.checked_mul(d));
    if claimed.is_none_or(|bytes| bytes > len) {
        return Err(bad(format!(
            "shape {shape:?} of {size}-byte values is more data than the file's {len} bytes (truncated?)"
        )));
    }
    let read_err = |e: std::io::Error| bad(e.to_string());
    let values: Vec<i64> = match (kind, size) {
        (TypeChar::Int, 1) => widen::<i8>(npy).map_err(read_err)?,
        (TypeChar::Int, 2) => widen::<i16>(npy).map_err(read_err)?,
        (TypeChar::Int, 4) => widen::<i32>(npy).map_err(read_err)?,
        (TypeChar::Int, 8) => widen::<i64>(npy).map_err(read_err)?,
        (TypeChar::Uint, 1) => widen::<u8>(npy).map_err(read_err)?,
        (TypeChar::Uint, 2) => widen::<u16>(npy).map_err(read_err)?,
        (TypeChar::Uint, 4) => widen::<u32>(npy).map_err(read_err)?,
        (kind, size) => {
            return Err(bad(format!(
                "element type {kind:?} of {size} bytes is not an integer"
            )));
        }
    };
    if values.is_empty() {
        return Err(bad("no tokens".into()));
    }
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            u32::try_from(v)
                .map_err(|_| bad(format!("token {i} is {v}, tokens must be in 0..2^32")))
        })
        .collect()
}

/// Reads the array's elements as `T` (its stored integer type) and widens them to `i64`.
fn widen<T>(npy: NpyFile<impl std::io::Read>) -> std::io::Result<Vec<i64>>
where
    T: npyz::Deserialize + Into<i64>,
{
    Ok(npy.into_vec::<T>()?.into_iter().map(Into::into).collect())
}

/// The deepest bracket nesting a token file's header may have (a plain dtype needs 2).
const MAX_HEADER_DEPTH: usize = 8;

/// Reads the `.npy` preamble and header dict and checks it before the npy parser sees it: a
/// header is a short Python literal, and deep nesting makes the parser's time explode.
/// Returns the bytes read, to be handed on.
fn read_npy_header(reader: &mut impl std::io::Read) -> Result<Vec<u8>, String> {
    let mut head = vec![0u8; 10];
    reader
        .read_exact(&mut head)
        .map_err(|_| "not a .npy file (shorter than its preamble)".to_string())?;
    if &head[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (no \\x93NUMPY magic)".into());
    }
    let header_len = match head[6] {
        1 => usize::from(u16::from_le_bytes([head[8], head[9]])),
        2 | 3 => {
            let mut two = [0u8; 2];
            reader
                .read_exact(&mut two)
                .map_err(|_| "the .npy preamble is cut short".to_string())?;
            head.extend_from_slice(&two);
            u32::from_le_bytes([head[8], head[9], two[0], two[1]]) as usize
        }
        v => return Err(format!(".npy format version {v} (this reads 1 to 3)")),
    };
    if header_len > 1 << 16 {
        return Err(format!(
            "a .npy header of {header_len} bytes (at most 65536)"
        ));
    }
    let start = head.len();
    head.resize(start + header_len, 0);
    reader
        .read_exact(&mut head[start..])
        .map_err(|_| "the .npy header is cut short".to_string())?;
    let mut depth = 0usize;
    for &b in &head[start..] {
        match b {
            b'{' | b'[' | b'(' => depth += 1,
            b'}' | b']' | b')' => depth = depth.saturating_sub(1),
            _ => {}
        }
        if depth > MAX_HEADER_DEPTH {
            return Err(format!(
                "the .npy header nests brackets deeper than {MAX_HEADER_DEPTH}"
            ));
        }
    }
    Ok(head)
}

/// Checks that a 50 Hz token sequence covers a clip of `seconds` (within 5 frames, 100 ms;
/// SpeechTokenizer and our framing round the last frame differently).
pub fn check_coverage(path: &Path, tokens: usize, seconds: f64) -> Result<(), AudioError> {
    let expected = (seconds * f64::from(TOKEN_RATE)).floor() as i64 + 1;
    if (tokens as i64 - expected).abs() > 5 {
        return Err(AudioError::BadTokens {
            path: path.to_path_buf(),
            reason: format!(
                "{tokens} tokens for {seconds:.2} s of audio, expected about {expected} at 50 Hz"
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use npyz::WriterBuilder;

    fn write_npy<T: npyz::Serialize + npyz::AutoSerialize + Copy>(
        path: &Path,
        shape: &[u64],
        data: &[T],
    ) {
        let mut out = Vec::new();
        let mut w = npyz::WriteOptions::<T>::new()
            .default_dtype()
            .shape(shape)
            .writer(&mut out)
            .begin_nd()
            .unwrap();
        w.extend(data.iter().copied()).unwrap();
        w.finish().unwrap();
        std::fs::write(path, out).unwrap();
    }

    #[test]
    fn motion_frames_see_the_nearest_50hz_token() {
        // 30 fps: frame 1 at 33.3 ms -> 50 Hz frame 1.67 -> 2; frame 3 at 100 ms -> 5.
        let idx: Vec<usize> = (0..4).map(|k| token_index(k, 30)).collect();
        assert_eq!(idx, [0, 2, 3, 5]);
        assert_eq!(token_index(1, 25), 2);
        assert_eq!(
            tokens_path(Path::new("/d/clip.wav")),
            Path::new("/d/clip.tokens.npy")
        );
    }

    #[test]
    fn integer_arrays_of_any_width_read_and_bad_ones_are_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.tokens.npy");
        write_npy(&p, &[4], &[3i64, 0, 1023, 7]);
        assert_eq!(read_tokens(&p).unwrap(), [3, 0, 1023, 7]);
        write_npy(&p, &[1, 3], &[5u16, 6, 7]);
        assert_eq!(read_tokens(&p).unwrap(), [5, 6, 7]);
        write_npy(&p, &[2], &[1.5f32, 2.0]);
        assert!(matches!(read_tokens(&p), Err(AudioError::BadTokens { .. })));
        write_npy(&p, &[2, 2], &[1i32, 2, 3, 4]);
        assert!(read_tokens(&p).unwrap_err().to_string().contains("shape"));
        write_npy(&p, &[2], &[1i32, -2]);
        assert!(read_tokens(&p).is_err());
        assert!(check_coverage(&p, 51, 1.0).is_ok());
        assert!(check_coverage(&p, 20, 1.0).is_err());
    }
}
