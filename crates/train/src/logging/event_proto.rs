//! A hand-written decoder of the part of TensorBoard's `Event` protobuf that holds scalars.
//!
//! In: the data of one TFRecord. Out: `Event` with `wall_time`, `step`, `file_version` and
//! the `(tag, simple_value)` pairs of its summary, or a short reason when the bytes are not a
//! valid message. Read from `tensorflow/core/util/event.proto` and `summary.proto`:
//! `Event { double wall_time = 1; int64 step = 2; string file_version = 3; Summary summary = 5;
//! .. }`, `Summary { repeated Value value = 1; }`, `Value { string tag = 1; float simple_value
//! = 2; .. }`. Every other field, of any wire type (groups included), is skipped, following
//! the wire format at protobuf.dev/programming-guides/encoding.

/// The parts of an `Event` that this module reads.
#[derive(Debug, Default, PartialEq)]
pub(crate) struct Event {
    pub(crate) wall_time: f64,
    pub(crate) step: i64,
    pub(crate) file_version: Option<String>,
    /// `(tag, simple_value)` of the summary's values that carry a `simple_value`.
    pub(crate) scalars: Vec<(String, f32)>,
}

impl Event {
    pub(crate) fn decode(data: &[u8]) -> Result<Self, &'static str> {
        let mut event = Event::default();
        let mut reader = ProtoReader { buf: data, pos: 0 };
        while let Some((field, wire)) = reader.tag()? {
            match (field, wire) {
                (1, WIRE_FIXED64) => event.wall_time = f64::from_bits(reader.fixed64()?),
                // int64 is a two's-complement varint: the cast is the protobuf mapping.
                (2, WIRE_VARINT) => event.step = reader.varint()? as i64,
                (3, WIRE_LEN) => event.file_version = Some(utf8(reader.bytes()?)?),
                (5, WIRE_LEN) => decode_summary(reader.bytes()?, &mut event.scalars)?,
                (1 | 2 | 3 | 5, _) => return Err("a known field has the wrong wire type"),
                _ => reader.skip(field, wire, 0)?,
            }
        }
        Ok(event)
    }
}

/// `Summary { repeated Value value = 1; }` and `Value { string tag = 1; float simple_value = 2; }`.
fn decode_summary(data: &[u8], scalars: &mut Vec<(String, f32)>) -> Result<(), &'static str> {
    let mut summary = ProtoReader { buf: data, pos: 0 };
    while let Some((field, wire)) = summary.tag()? {
        if field != 1 {
            summary.skip(field, wire, 0)?;
            continue;
        }
        if wire != WIRE_LEN {
            return Err("Summary.value has the wrong wire type");
        }
        let mut value = ProtoReader {
            buf: summary.bytes()?,
            pos: 0,
        };
        let (mut tag, mut simple) = (String::new(), None);
        while let Some((field, wire)) = value.tag()? {
            match (field, wire) {
                (1, WIRE_LEN) => tag = utf8(value.bytes()?)?,
                (2, WIRE_FIXED32) => simple = Some(f32::from_bits(value.fixed32()?)),
                (1 | 2, _) => return Err("Summary.Value field has the wrong wire type"),
                _ => value.skip(field, wire, 0)?,
            }
        }
        if let Some(simple) = simple {
            scalars.push((tag, simple));
        }
    }
    Ok(())
}

const WIRE_VARINT: u8 = 0;
const WIRE_FIXED64: u8 = 1;
const WIRE_LEN: u8 = 2;
const WIRE_GROUP_START: u8 = 3;
const WIRE_GROUP_END: u8 = 4;
const WIRE_FIXED32: u8 = 5;
/// Deeper nesting of (deprecated) groups than this is treated as corrupt input.
const MAX_GROUP_DEPTH: usize = 32;

/// A cursor over protobuf wire format (protobuf.dev/programming-guides/encoding).
struct ProtoReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> ProtoReader<'a> {
    /// The next field's `(number, wire type)`, or `None` at the end of the message.
    fn tag(&mut self) -> Result<Option<(u64, u8)>, &'static str> {
        if self.pos == self.buf.len() {
            return Ok(None);
        }
        let key = self.varint()?;
        let field = key >> 3;
        if field == 0 {
            return Err("field number 0");
        }
        Ok(Some((field, (key & 7) as u8)))
    }

    fn varint(&mut self) -> Result<u64, &'static str> {
        let mut value = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = *self.buf.get(self.pos).ok_or("a varint runs past the end")?;
            self.pos += 1;
            value |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Ok(value);
            }
        }
        Err("a varint is longer than 10 bytes")
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], &'static str> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|end| *end <= self.buf.len())
            .ok_or("a field runs past the end")?;
        let slice = &self.buf[self.pos..end];
        self.pos = end;
        Ok(slice)
    }

    fn fixed64(&mut self) -> Result<u64, &'static str> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }

    fn fixed32(&mut self) -> Result<u32, &'static str> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }

    fn bytes(&mut self) -> Result<&'a [u8], &'static str> {
        let len = usize::try_from(self.varint()?).map_err(|_| "a length does not fit in memory")?;
        self.take(len)
    }

    /// Skips the value of field `field` with wire type `wire`; a group is skipped up to its
    /// matching end tag.
    fn skip(&mut self, field: u64, wire: u8, depth: usize) -> Result<(), &'static str> {
        match wire {
            WIRE_VARINT => self.varint().map(drop),
            WIRE_FIXED64 => self.take(8).map(drop),
            WIRE_LEN => self.bytes().map(drop),
            WIRE_FIXED32 => self.take(4).map(drop),
            WIRE_GROUP_START => {
                if depth >= MAX_GROUP_DEPTH {
                    return Err("groups nested too deeply");
                }
                loop {
                    match self.tag()?.ok_or("a group has no end tag")? {
                        (inner, WIRE_GROUP_END) if inner == field => return Ok(()),
                        (_, WIRE_GROUP_END) => {
                            return Err("a group ends with another field's end tag");
                        }
                        (inner, inner_wire) => self.skip(inner, inner_wire, depth + 1)?,
                    }
                }
            }
            WIRE_GROUP_END => Err("an end-group tag without its start"),
            _ => Err("an unknown wire type (6 or 7)"),
        }
    }
}

fn utf8(bytes: &[u8]) -> Result<String, &'static str> {
    String::from_utf8(bytes.to_vec()).map_err(|_| "a string is not UTF-8")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn varint(mut v: u64, out: &mut Vec<u8>) {
        while v >= 0x80 {
            out.push((v as u8) | 0x80);
            v >>= 7;
        }
        out.push(v as u8);
    }
    fn key(field: u64, wire: u8, out: &mut Vec<u8>) {
        varint(field << 3 | u64::from(wire), out);
    }
    fn len_field(field: u64, data: &[u8], out: &mut Vec<u8>) {
        key(field, WIRE_LEN, out);
        varint(data.len() as u64, out);
        out.extend_from_slice(data);
    }
    /// Unknown fields of every wire type, a nested group included.
    fn unknown_fields(out: &mut Vec<u8>) {
        key(40, WIRE_VARINT, out);
        varint(u64::MAX, out);
        key(41, WIRE_FIXED64, out);
        out.extend_from_slice(&7u64.to_le_bytes());
        len_field(42, b"\x08\x01 skipped", out);
        key(43, WIRE_FIXED32, out);
        out.extend_from_slice(&9u32.to_le_bytes());
        key(44, WIRE_GROUP_START, out);
        key(1, WIRE_VARINT, out);
        varint(3, out);
        key(45, WIRE_GROUP_START, out);
        key(45, WIRE_GROUP_END, out);
        key(44, WIRE_GROUP_END, out);
    }

    #[test]
    fn decoder_skips_unknown_fields_of_every_wire_type() {
        let mut value = Vec::new();
        unknown_fields(&mut value);
        len_field(1, b"valid/loss", &mut value);
        len_field(7, b"node name", &mut value);
        key(2, WIRE_FIXED32, &mut value);
        value.extend_from_slice(&0.25f32.to_bits().to_le_bytes());
        let mut histogram_value = Vec::new();
        len_field(1, b"histogram", &mut histogram_value);
        len_field(5, &[1, 2, 3], &mut histogram_value);
        let mut summary = Vec::new();
        len_field(1, &histogram_value, &mut summary);
        unknown_fields(&mut summary);
        len_field(1, &value, &mut summary);
        let mut event = Vec::new();
        unknown_fields(&mut event);
        key(1, WIRE_FIXED64, &mut event);
        event.extend_from_slice(&1234.5f64.to_bits().to_le_bytes());
        key(2, WIRE_VARINT, &mut event);
        varint(-3i64 as u64, &mut event);
        len_field(5, &summary, &mut event);
        unknown_fields(&mut event);
        let decoded = Event::decode(&event).unwrap();
        let expected = Event {
            wall_time: 1234.5,
            step: -3,
            file_version: None,
            scalars: vec![("valid/loss".into(), 0.25)],
        };
        assert_eq!(decoded, expected);
    }

    #[test]
    fn decoder_rejects_malformed_messages() {
        let mut wrong_wire = Vec::new();
        key(2, WIRE_FIXED32, &mut wrong_wire);
        wrong_wire.extend_from_slice(&[0; 4]);
        let mut bad_group = Vec::new();
        key(44, WIRE_GROUP_START, &mut bad_group);
        key(45, WIRE_GROUP_END, &mut bad_group);
        let mut long_length = Vec::new();
        len_field(3, b"brain.Event:2", &mut long_length);
        long_length.pop();
        let cases: [&[u8]; 5] = [&wrong_wire, &bad_group, &long_length, &[0x80; 11], &[0x0e]];
        for case in cases {
            assert!(Event::decode(case).is_err(), "{case:?}");
        }
    }
}
