//! TensorBoard's `Event` protobuf, decoded with the generated types of `tensorboard-proto`
//! (the message definitions tensorboard-rs writes with) and the `protobuf` runtime.
//!
//! In: the data of one TFRecord. Out: [`Event`] with `wall_time`, `step`, `file_version` and
//! the `(tag, simple_value)` pairs of its summary, or the decoder's error. Unknown fields (of
//! any wire type) are skipped, values without a `simple_value` (histograms, images, TF2
//! tensors) are left out.

use protobuf::Message;
use tensorboard_proto::event::Event as EventProto;

/// The parts of an `Event` that the logs read.
#[derive(Debug, Default, PartialEq)]
pub(crate) struct Event {
    pub(crate) wall_time: f64,
    pub(crate) step: i64,
    pub(crate) file_version: Option<String>,
    /// `(tag, simple_value)` of the summary's values that carry a `simple_value`.
    pub(crate) scalars: Vec<(String, f32)>,
}

impl Event {
    pub(crate) fn decode(data: &[u8]) -> Result<Self, protobuf::ProtobufError> {
        let proto = EventProto::parse_from_bytes(data)?;
        let scalars = proto
            .get_summary()
            .get_value()
            .iter()
            .filter(|v| v.has_simple_value())
            .map(|v| (v.get_tag().to_owned(), v.get_simple_value()))
            .collect();
        Ok(Event {
            wall_time: proto.get_wall_time(),
            step: proto.get_step(),
            file_version: proto
                .has_file_version()
                .then(|| proto.get_file_version().to_owned()),
            scalars,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tensorboard_proto::summary::{HistogramProto, Summary, Summary_Value};

    #[test]
    fn scalars_are_read_and_other_values_left_out() {
        let mut histogram = Summary_Value::new();
        histogram.set_tag("histogram".into());
        histogram.set_histo(HistogramProto::new());
        let mut scalar = Summary_Value::new();
        scalar.set_tag("valid/loss".into());
        scalar.set_node_name("node name".into());
        scalar.set_simple_value(0.25);
        let mut summary = Summary::new();
        summary.set_value(vec![histogram, scalar].into());
        let mut proto = EventProto::new();
        proto.set_wall_time(1234.5);
        proto.set_step(-3);
        proto.set_summary(summary);
        let mut bytes = proto.write_to_bytes().unwrap();
        // An unknown varint field (number 40) and an unknown group (44) are skipped.
        bytes.extend_from_slice(&[0xc0, 0x02, 0x07, 0xe3, 0x02, 0x08, 0x03, 0xe4, 0x02]);
        let expected = Event {
            wall_time: 1234.5,
            step: -3,
            file_version: None,
            scalars: vec![("valid/loss".into(), 0.25)],
        };
        assert_eq!(Event::decode(&bytes).unwrap(), expected);
    }

    #[test]
    fn malformed_messages_are_rejected() {
        // A string whose length runs past the end, an 11-byte varint, wire type 6, a group
        // without its end tag.
        let cases: [&[u8]; 4] = [b"\x1a\x05brai", &[0x80; 11], &[0x0e], &[0xe3, 0x02]];
        for case in cases {
            assert!(Event::decode(case).is_err(), "{case:?}");
        }
    }
}
