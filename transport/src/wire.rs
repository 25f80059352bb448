//! The wire encodings as zenoh marks them: each sample, query and reply carries the zenoh
//! [`Encoding`] of its payload, and receivers decode by it.

use proto::codec::{self, CodecError, WireEncoding};
use proto::msg::Message;
use zenoh::bytes::Encoding;

/// The zenoh encoding that marks `wire`.
pub fn encoding(wire: WireEncoding) -> Encoding {
    match wire {
        WireEncoding::Bincode => Encoding::from(codec::BINCODE_ENCODING),
        WireEncoding::Json => Encoding::APPLICATION_JSON,
    }
}

/// The wire encoding a zenoh `Encoding` marks, if it is one of ours (`application/json` and
/// `text/json` are JSON).
pub fn wire_of(encoding: &Encoding) -> Option<WireEncoding> {
    if *encoding == Encoding::APPLICATION_JSON || *encoding == Encoding::TEXT_JSON {
        Some(WireEncoding::Json)
    } else {
        WireEncoding::from_mime(&encoding.to_string())
    }
}

/// Decodes a `M` from a payload marked with the zenoh `encoding`.
///
/// # Errors
/// [`CodecError::UnsupportedEncoding`] for an encoding that is not ours, else as
/// [`codec::decode`].
pub fn decode_marked<M: Message>(
    bytes: &[u8],
    encoding: &Encoding,
) -> Result<(M, WireEncoding), CodecError> {
    let wire =
        wire_of(encoding).ok_or_else(|| CodecError::UnsupportedEncoding(encoding.to_string()))?;
    Ok((codec::decode(bytes, wire)?, wire))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::msg::PlanRequest;

    #[test]
    fn encodings_round_trip_and_others_are_refused() {
        for e in [WireEncoding::Bincode, WireEncoding::Json] {
            assert_eq!(wire_of(&encoding(e)), Some(e));
        }
        assert_eq!(wire_of(&Encoding::TEXT_JSON), Some(WireEncoding::Json));
        assert!(matches!(
            decode_marked::<PlanRequest>(b"{}", &Encoding::TEXT_PLAIN),
            Err(CodecError::UnsupportedEncoding(_))
        ));
    }
}
