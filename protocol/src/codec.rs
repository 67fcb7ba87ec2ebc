//! The only module that knows bincode (2.x, serde mode). Setup and control messages cross the
//! process boundary as bytes produced here. bincode is unmaintained; keeping it behind these two
//! functions means swapping it out touches one file.

use serde::{de::DeserializeOwned, Serialize};

/// Upper bound on a decoded message, so that a corrupt length prefix cannot make a decoder
/// allocate without bound (the fuzz tests rely on it).
pub const MAX_MESSAGE_BYTES: usize = 1 << 30;

/// Error of [`encode`] or [`decode`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CodecError {
    #[error("cannot encode message: {0}")]
    Encode(String),
    #[error("cannot decode message ({len} bytes): {reason}")]
    Decode { len: usize, reason: String },
    #[error("message has {trailing} trailing bytes after a complete value")]
    Trailing { trailing: usize },
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Encode a value into a fresh byte vector.
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, CodecError> {
    bincode::serde::encode_to_vec(value, config()).map_err(|e| CodecError::Encode(e.to_string()))
}

/// Decode a value; the whole slice must be consumed.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    let (value, used) =
        bincode::serde::decode_from_slice(bytes, config()).map_err(|e| CodecError::Decode {
            len: bytes.len(),
            reason: e.to_string(),
        })?;
    if used != bytes.len() {
        return Err(CodecError::Trailing {
            trailing: bytes.len() - used,
        });
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_trailing_bytes_are_rejected() {
        let v = (1u32, vec![1.5f64, -2.0], String::from("membrane"));
        let mut bytes = encode(&v).unwrap();
        let back: (u32, Vec<f64>, String) = decode(&bytes).unwrap();
        assert_eq!(back, v);
        bytes.push(0);
        assert!(matches!(
            decode::<(u32, Vec<f64>, String)>(&bytes),
            Err(CodecError::Trailing { trailing: 1 })
        ));
    }

    #[test]
    fn truncated_input_is_an_error_not_a_panic() {
        let bytes = encode(&vec![0u64; 100]).unwrap();
        for cut in 0..bytes.len() {
            assert!(decode::<Vec<u64>>(&bytes[..cut]).is_err());
        }
    }
}
