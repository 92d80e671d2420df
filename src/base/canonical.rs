//! Canonical bytes: RFC 8785 (JSON Canonicalization Scheme) everywhere a digest is taken —
//! ledger entries, frozen declarations, the seal payload.
//!
//! RFC 8785 fixes what plain JSON leaves open: object members sorted by their UTF-16 code
//! units, no insignificant whitespace, strings with the minimal escapes, and numbers in the
//! shortest form that round-trips (ECMAScript's `Number.prototype.toString`). The
//! `serde_json_canonicalizer` crate implements it (and carries the RFC's test vectors).

use serde::Serialize;
use sha2::{Digest as _, Sha256};

/// The RFC 8785 bytes of `value`.
pub fn bytes<T: Serialize>(value: &T) -> Vec<u8> {
    // Serializing plain data (maps, strings, numbers) cannot fail; a non-finite float is the
    // one value JSON has no form for, and is written as null rather than lost silently.
    serde_json_canonicalizer::to_vec(value).unwrap_or_else(|_| b"null".to_vec())
}

/// Lower-case hex sha256 of `data`.
pub fn sha256_hex(data: &[u8]) -> String {
    hex::encode(Sha256::digest(data))
}

/// sha256 of the canonical bytes of `value`.
pub fn digest<T: Serialize>(value: &T) -> String {
    sha256_hex(&bytes(value))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RFC 8785 §3.2.3's example, sorted and with ECMAScript numbers (expected output from the
    /// RFC text).
    #[test]
    fn matches_the_rfc_example() {
        let v: serde_json::Value = serde_json::from_str(
            r#"{"numbers": [333333333.33333329, 1E30, 4.50, 2e-3, 0.000000000000000000000000001],
                "string": "\u20ac$\u000F\u000aA'\u0042\u0022\u005c\\\"\/",
                "literals": [null, true, false]}"#,
        )
        .unwrap();
        assert_eq!(
            String::from_utf8(bytes(&v)).unwrap(),
            r#"{"literals":[null,true,false],"numbers":[333333333.3333333,1e+30,4.5,0.002,1e-27],"string":"€$\u000f\nA'B\"\\\\\"/"}"#
        );
    }

    /// `printf '{}' | sha256sum`.
    #[test]
    fn digest_of_the_empty_object() {
        assert_eq!(
            digest(&serde_json::json!({})),
            "44136fa355b3678a1146ad16f7e8649e94fb4fc21fe77e8310c060f61caaff8a"
        );
    }
}
