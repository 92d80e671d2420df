//! RFC 3161 time-stamping of ledger heads.
//!
//! `dossier ledger timestamp --tsa URL` asks a time-stamping authority (TSA) to sign the
//! current ledger head:
//!
//! 1. [`request`] builds a DER `TimeStampReq` whose message imprint is the head hash
//!    (SHA-256, 32 bytes), with `certReq = TRUE` (so the token carries the TSA's certificate)
//!    and a random 64-bit nonce;
//! 2. [`post`] sends it over HTTP(S) (`application/timestamp-query`) and returns the reply;
//! 3. [`accept_reply`] checks the `TimeStampResp` (status granted, imprint, nonce, the CMS
//!    signature) and returns the token (a CMS `ContentInfo`, DER) with what it says
//!    ([`TokenInfo`]), to be stored in a ledger entry.
//!
//! Later, [`verify_token`] checks a stored token against the head it is said to cover and,
//! given the PEM of the CA certificates the user trusts, that the TSA's certificate chains to
//! one of them at the token's time ([`Trust`]).
//!
//! What is checked in a token (RFC 3161 §2.4.2, RFC 5652 §5, RFC 5816):
//! - it is a `ContentInfo` holding `SignedData` (version 3) whose encapsulated content is a
//!   `TSTInfo` (version 1), with exactly one signer;
//! - the `TSTInfo`'s message imprint is SHA-256 over the expected hash;
//! - the signed attributes carry a content-type attribute `id-ct-TSTInfo` and a
//!   message-digest attribute equal to the digest of the `TSTInfo`, and the signature over
//!   them verifies with the signer's certificate (RSA PKCS#1 v1.5 or PSS, ECDSA P-256/P-384;
//!   SHA-256/384/512);
//! - the signer's certificate (found by `issuerAndSerialNumber` or `subjectKeyIdentifier`) is
//!   the one named by the ESS signing-certificate attribute (v2, or v1 with SHA-1), has a
//!   critical extended key usage that is exactly `id-kp-timeStamping`, and was valid at
//!   `genTime`; the `TSTInfo`'s `tsa` name, if any, is that certificate's subject (or one
//!   of its subject alternative names);
//! - with CA certificates: the chain from the signer to one of them (through intermediates
//!   carried in the token or in the PEM), each certificate's signature verified, each
//!   intermediate a CA, every validity period containing `genTime`. A CA file that holds the
//!   TSA certificate itself (pinning) is accepted too.
//!
//! Revocation (CRL, OCSP) is not checked. All the ASN.1 types are `der` derives; input is
//! never trusted: any malformed byte is an error, never a panic.

use std::fmt::Write as _;
use std::sync::Arc;
use std::time::Duration;

use cms::cert::CertificateChoices;
use cms::content_info::{CmsVersion, ContentInfo};
use cms::signed_data::{SignedData, SignerIdentifier, SignerInfo};
use const_oid::ObjectIdentifier;
use const_oid::db::{rfc3161, rfc5280, rfc5911, rfc5912};
use der::asn1::{Any, BitString, Int, OctetString, Uint};
use der::{Decode, Encode, Sequence, Tag, Tagged};
use sha2::Digest as _;
use spki::{AlgorithmIdentifierOwned, SubjectPublicKeyInfoOwned};
use x509_cert::Certificate;
use x509_cert::ext::Extensions;
use x509_cert::ext::pkix::name::GeneralName;
use x509_cert::ext::pkix::{BasicConstraints, KeyUsage, SubjectAltName, SubjectKeyIdentifier};

/// The HTTP timeout of [`post`], for the whole exchange.
pub const HTTP_TIMEOUT: Duration = Duration::from_secs(30);

/// The largest reply [`post`] reads (a reply is a few kilobytes; a chain of certificates
/// rarely more than some tens).
pub const MAX_REPLY_BYTES: u64 = 4 << 20;

/// How many certificates a chain may have above the TSA's, at most.
const MAX_CHAIN_DEPTH: usize = 8;

// ---------------------------------------------------------------------------------------
// ASN.1 types of RFC 3161 (and the ESS attributes of RFC 2634 / RFC 5035), as der derives.
// ---------------------------------------------------------------------------------------

fn default_false() -> bool {
    false
}

/// `MessageImprint ::= SEQUENCE { hashAlgorithm AlgorithmIdentifier, hashedMessage OCTET STRING }`
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct MessageImprint {
    hash_algorithm: AlgorithmIdentifierOwned,
    hashed_message: OctetString,
}

/// `TimeStampReq` (RFC 3161 §2.4.1).
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct TimeStampReq {
    version: u8,
    message_imprint: MessageImprint,
    #[asn1(optional = "true")]
    req_policy: Option<ObjectIdentifier>,
    #[asn1(optional = "true")]
    nonce: Option<Uint>,
    #[asn1(default = "default_false")]
    cert_req: bool,
    #[asn1(context_specific = "0", tag_mode = "IMPLICIT", optional = "true")]
    extensions: Option<Extensions>,
}

/// `PKIStatusInfo` (RFC 3161 §2.4.2, from RFC 4210).
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct PkiStatusInfo {
    status: Int,
    #[asn1(optional = "true")]
    status_string: Option<Vec<String>>,
    #[asn1(optional = "true")]
    fail_info: Option<BitString>,
}

/// `TimeStampResp ::= SEQUENCE { status PKIStatusInfo, timeStampToken TimeStampToken OPTIONAL }`
/// (the token kept as its DER, to be stored as it came).
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct TimeStampResp {
    status: PkiStatusInfo,
    #[asn1(optional = "true")]
    time_stamp_token: Option<Any>,
}

/// `Accuracy` (RFC 3161 §2.4.2).
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct Accuracy {
    #[asn1(optional = "true")]
    seconds: Option<Int>,
    #[asn1(context_specific = "0", tag_mode = "IMPLICIT", optional = "true")]
    millis: Option<u16>,
    #[asn1(context_specific = "1", tag_mode = "IMPLICIT", optional = "true")]
    micros: Option<u16>,
}

/// `TSTInfo` (RFC 3161 §2.4.2). `genTime` is kept as its raw `GeneralizedTime`: RFC 3161
/// allows a fraction of a second, which `der`'s `GeneralizedTime` refuses.
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct TstInfo {
    version: u8,
    policy: ObjectIdentifier,
    message_imprint: MessageImprint,
    serial_number: Int,
    gen_time: Any,
    #[asn1(optional = "true")]
    accuracy: Option<Accuracy>,
    #[asn1(default = "default_false")]
    ordering: bool,
    #[asn1(optional = "true")]
    nonce: Option<Int>,
    #[asn1(context_specific = "0", tag_mode = "EXPLICIT", optional = "true")]
    tsa: Option<GeneralName>,
    #[asn1(context_specific = "1", tag_mode = "IMPLICIT", optional = "true")]
    extensions: Option<Extensions>,
}

/// `ESSCertID ::= SEQUENCE { certHash OCTET STRING (SHA-1), issuerSerial IssuerSerial OPTIONAL }`
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct EssCertId {
    cert_hash: OctetString,
    #[asn1(optional = "true")]
    issuer_serial: Option<Any>,
}

/// `SigningCertificate ::= SEQUENCE { certs SEQUENCE OF ESSCertID, policies ... OPTIONAL }`
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct SigningCertificate {
    certs: Vec<EssCertId>,
    #[asn1(optional = "true")]
    policies: Option<Any>,
}

/// `ESSCertIDv2 ::= SEQUENCE { hashAlgorithm AlgorithmIdentifier DEFAULT sha256,
/// certHash OCTET STRING, issuerSerial IssuerSerial OPTIONAL }`
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct EssCertIdV2 {
    #[asn1(optional = "true")]
    hash_algorithm: Option<AlgorithmIdentifierOwned>,
    cert_hash: OctetString,
    #[asn1(optional = "true")]
    issuer_serial: Option<Any>,
}

/// `SigningCertificateV2 ::= SEQUENCE { certs SEQUENCE OF ESSCertIDv2, policies ... OPTIONAL }`
#[derive(Clone, Debug, Eq, PartialEq, Sequence)]
struct SigningCertificateV2 {
    certs: Vec<EssCertIdV2>,
    #[asn1(optional = "true")]
    policies: Option<Any>,
}

// ---------------------------------------------------------------------------------------
// Public types.
// ---------------------------------------------------------------------------------------

/// What a time-stamp token says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TokenInfo {
    /// `genTime` in RFC 3339 UTC, e.g. `2026-12-16T19:20:00Z`; a fraction of a second is kept
    /// as the TSA gave it (`2026-12-16T19:20:00.25Z`).
    pub gen_time: String,
    /// `genTime` in whole seconds since the Unix epoch (the fraction dropped).
    pub gen_time_unix: i64,
    /// The token's serial number, lowercase hex (big-endian, no leading zero bytes).
    pub serial: String,
    /// The subject of the TSA's (signer's) certificate, RFC 4514.
    pub tsa: String,
    /// The TSA policy under which the token was issued, dotted OID.
    pub policy: String,
}

/// How far a verified token is trusted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trust {
    /// The TSA certificate chains to one of the given CA certificates.
    Trusted,
    /// No CA certificates were given: the signature was checked against the certificate the
    /// token carries, but nothing says who that TSA is.
    Unchecked,
}

/// Why a time-stamp could not be had or a token is not accepted.
#[derive(Debug, thiserror::Error)]
pub enum TsaError {
    /// The random nonce could not be drawn.
    #[error("could not draw a random nonce for the time-stamp request: {0}")]
    Random(String),
    /// A request could not be encoded (should not happen).
    #[error("could not encode the time-stamp request: {0}")]
    Encode(String),
    /// The HTTP exchange failed.
    #[error("could not reach the time-stamping authority at {url}: {reason}")]
    Http {
        /// The TSA's URL.
        url: String,
        /// What failed.
        reason: String,
    },
    /// The server answered with an HTTP error status.
    #[error("the time-stamping authority at {url} answered HTTP {status}{detail}")]
    HttpStatus {
        /// The TSA's URL.
        url: String,
        /// The HTTP status code.
        status: u16,
        /// The start of the body, if it is text (`: ...`), else empty.
        detail: String,
    },
    /// The server answered with another content type than `application/timestamp-reply`.
    #[error(
        "the server at {url} answered with content type '{content_type}', not \
         application/timestamp-reply: is it a time-stamping authority (RFC 3161)?"
    )]
    ContentType {
        /// The TSA's URL.
        url: String,
        /// The content type it gave.
        content_type: String,
    },
    /// The reply or token is not the DER structure it must be.
    #[error("the {what} is malformed: {reason}")]
    Malformed {
        /// What was being read ("time-stamp reply", "time-stamp token", ...).
        what: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The TSA did not grant the request.
    #[error(
        "the time-stamping authority refused the request: status {status} ({status_name}){fail_info}{text}"
    )]
    Rejected {
        /// The PKIStatus number (2 rejection, 3 waiting, 4 revocationWarning, 5 revocationNotification).
        status: i64,
        /// Its name.
        status_name: String,
        /// `; failure: badAlg, ...` or empty.
        fail_info: String,
        /// `; the TSA says: "..."` or empty.
        text: String,
    },
    /// The token covers another hash than the one it should.
    #[error("the time-stamp token covers another hash: it time-stamps {found}, not {expected}")]
    CoversAnotherHash {
        /// The hash that was expected (hex).
        expected: String,
        /// The hash the token covers (hex).
        found: String,
    },
    /// The token's imprint is not a SHA-256 hash.
    #[error(
        "the time-stamp token's message imprint uses hash algorithm {oid}, not SHA-256 (2.16.840.1.101.3.4.2.1)"
    )]
    ImprintAlgorithm {
        /// The algorithm it uses.
        oid: String,
    },
    /// The nonce of the reply is not the one of the request.
    #[error("the time-stamp reply does not answer this request: {0}")]
    Nonce(String),
    /// The signature of the token does not verify.
    #[error("the time-stamp token's signature is not valid: {0}")]
    BadSignature(String),
    /// The token's signer certificate is not usable.
    #[error("the time-stamp token's signer certificate ({subject}) {reason}")]
    SignerCertificate {
        /// The certificate's subject (RFC 4514).
        subject: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The CA file could not be read as PEM certificates.
    #[error("the CA certificates could not be read: {0}")]
    CaPem(String),
    /// The TSA certificate does not chain to any of the given CAs.
    #[error("the TSA certificate ({subject}) is not trusted: {reason}")]
    Untrusted {
        /// The TSA certificate's subject.
        subject: String,
        /// What failed.
        reason: String,
    },
}

type Result<T> = std::result::Result<T, TsaError>;

fn malformed(what: &'static str, reason: impl ToString) -> TsaError {
    TsaError::Malformed {
        what,
        reason: reason.to_string(),
    }
}

// ---------------------------------------------------------------------------------------
// Request and HTTP.
// ---------------------------------------------------------------------------------------

/// The DER `AlgorithmIdentifier` for SHA-256, with NULL parameters (as OpenSSL writes it).
fn sha256_algorithm() -> AlgorithmIdentifierOwned {
    AlgorithmIdentifierOwned {
        oid: rfc5912::ID_SHA_256,
        parameters: Some(Any::null()),
    }
}

/// The DER `TimeStampReq` for a SHA-256 imprint, with `certReq = TRUE` and a random 64-bit
/// nonce (from the ledger's one source of OS randomness), returned so that the reply can be
/// checked against it ([`accept_reply`]).
pub fn request(imprint: &[u8; 32]) -> Result<(Vec<u8>, u64)> {
    let bytes = crate::ledger::decide::seal_nonce().map_err(|e| TsaError::Random(e.to_string()))?;
    let mut first = [0u8; 8];
    first.copy_from_slice(&bytes[..8]);
    let nonce = u64::from_be_bytes(first);
    let der = request_with_nonce(imprint, nonce)?;
    Ok((der, nonce))
}

/// [`request`] with a nonce the caller drew (it must be unpredictable: it is what ties the
/// reply to this request).
pub fn request_with_nonce(imprint: &[u8; 32], nonce: u64) -> Result<Vec<u8>> {
    let enc = |e: der::Error| TsaError::Encode(e.to_string());
    let req = TimeStampReq {
        version: 1,
        message_imprint: MessageImprint {
            hash_algorithm: sha256_algorithm(),
            hashed_message: OctetString::new(imprint.as_slice()).map_err(enc)?,
        },
        req_policy: None,
        nonce: Some(Uint::new(&nonce.to_be_bytes()).map_err(enc)?),
        cert_req: true,
        extensions: None,
    };
    req.to_der().map_err(enc)
}

/// POSTs the DER request to `url` (`Content-Type: application/timestamp-query`; blocking, a
/// timeout of [`HTTP_TIMEOUT`] for the whole exchange) and returns the reply's body. An HTTP
/// error status, or a content type other than `application/timestamp-reply` (when one is
/// given), is an error. `https://` URLs use rustls with the Mozilla root certificates.
pub fn post(url: &str, request_der: &[u8]) -> Result<Vec<u8>> {
    let http = |reason: String| TsaError::Http {
        url: url.to_string(),
        reason,
    };
    // ring rather than ureq's default aws-lc-rs: no C build of aws-lc (CMake, minutes on two
    // cores). rustls deprecated ring's provider only for lacking post-quantum key exchange.
    #[allow(deprecated)]
    let provider = rustls::crypto::ring::default_provider();
    let tls = ureq::tls::TlsConfig::builder()
        .provider(ureq::tls::TlsProvider::Rustls)
        .unversioned_rustls_crypto_provider(Arc::new(provider))
        .build();
    let agent = ureq::Agent::config_builder()
        .timeout_global(Some(HTTP_TIMEOUT))
        .http_status_as_error(false)
        .tls_config(tls)
        .build()
        .new_agent();
    let mut response = agent
        .post(url)
        .header("Content-Type", "application/timestamp-query")
        .header("Accept", "application/timestamp-reply")
        .send(request_der)
        .map_err(|e| http(e.to_string()))?;
    let status = response.status().as_u16();
    let content_type = response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    let body = response
        .body_mut()
        .with_config()
        .limit(MAX_REPLY_BYTES)
        .read_to_vec()
        .map_err(|e| http(format!("reading the reply failed ({e})")))?;
    if !(200..300).contains(&status) {
        let detail = match std::str::from_utf8(&body) {
            Ok(text) if !text.trim().is_empty() => {
                // The first line, shortened: an HTML error page says nothing more.
                let line = text.trim().lines().next().unwrap_or("").trim();
                let short: String = line.chars().take(120).collect();
                let cut = if short.len() < line.len() { "…" } else { "" };
                format!(": {}{cut}", short.escape_debug())
            }
            _ => String::new(),
        };
        return Err(TsaError::HttpStatus {
            url: url.to_string(),
            status,
            detail,
        });
    }
    if let Some(ct) = content_type {
        let essence = ct.split(';').next().unwrap_or("").trim();
        if !essence.eq_ignore_ascii_case("application/timestamp-reply") {
            return Err(TsaError::ContentType {
                url: url.to_string(),
                content_type: ct,
            });
        }
    }
    Ok(body)
}

// ---------------------------------------------------------------------------------------
// Reply and token checks.
// ---------------------------------------------------------------------------------------

const FAILURE_NAMES: [(usize, &str); 8] = [
    (0, "badAlg: unrecognized or unsupported algorithm"),
    (2, "badRequest: transaction not permitted or supported"),
    (5, "badDataFormat: the data submitted has the wrong format"),
    (
        14,
        "timeNotAvailable: the TSA's time source is not available",
    ),
    (
        15,
        "unacceptedPolicy: the requested policy is not supported",
    ),
    (
        16,
        "unacceptedExtension: the requested extension is not supported",
    ),
    (
        17,
        "addInfoNotAvailable: the additional information is not available",
    ),
    (
        25,
        "systemFailure: the request cannot be handled due to a system failure",
    ),
];

fn status_name(status: i64) -> &'static str {
    match status {
        0 => "granted",
        1 => "grantedWithMods",
        2 => "rejection",
        3 => "waiting",
        4 => "revocationWarning",
        5 => "revocationNotification",
        _ => "unknown status",
    }
}

/// The value of a non-negative DER INTEGER that fits in an i64, else None.
fn small_int(int: &Int) -> Option<i64> {
    let bytes = int.as_bytes();
    if bytes.is_empty() || bytes.len() > 8 || bytes[0] & 0x80 != 0 {
        return None;
    }
    Some(bytes.iter().fold(0i64, |acc, b| (acc << 8) | i64::from(*b)))
}

/// Checks a DER `TimeStampResp`: the status is granted (0) or grantedWithMods (1), otherwise
/// the error gives the status, failure information and text; the token's imprint is SHA-256
/// over `imprint`; its nonce is `nonce`; and its CMS signature is valid against the signer
/// certificate the token carries (no CA check here: see [`verify_token`]). Returns the token
/// (the `ContentInfo`, DER, as the TSA sent it) and what it says.
pub fn accept_reply(
    reply_der: &[u8],
    imprint: &[u8; 32],
    nonce: u64,
) -> Result<(Vec<u8>, TokenInfo)> {
    const WHAT: &str = "time-stamp reply";
    let resp = TimeStampResp::from_der(reply_der).map_err(|e| malformed(WHAT, e))?;
    let status = small_int(&resp.status.status);
    if status != Some(0) && status != Some(1) {
        let status = status.unwrap_or(-1);
        let mut fail_info = String::new();
        if let Some(bits) = &resp.status.fail_info {
            let names: Vec<String> = bits
                .bits()
                .enumerate()
                .filter(|(_, set)| *set)
                .map(|(i, _)| {
                    FAILURE_NAMES
                        .iter()
                        .find(|(bit, _)| *bit == i)
                        .map_or_else(|| format!("failure bit {i}"), |(_, n)| n.to_string())
                })
                .collect();
            if !names.is_empty() {
                fail_info = format!("; failure: {}", names.join(", "));
            }
        }
        let text = match &resp.status.status_string {
            Some(lines) if !lines.is_empty() => format!("; the TSA says: \"{}\"", lines.join(" ")),
            _ => String::new(),
        };
        return Err(TsaError::Rejected {
            status,
            status_name: status_name(status).to_string(),
            fail_info,
            text,
        });
    }
    let token = resp
        .time_stamp_token
        .ok_or_else(|| malformed(WHAT, "the status is granted but it carries no token"))?
        .to_der()
        .map_err(|e| malformed(WHAT, e))?;
    let checked = check_token(&token, imprint, &[])?;
    let expected = Uint::new(&nonce.to_be_bytes())
        .and_then(|n| n.to_der())
        .map_err(|e| TsaError::Encode(e.to_string()))?;
    match &checked.tst.nonce {
        None => {
            return Err(TsaError::Nonce(
                "the token carries no nonce, though the request had one".into(),
            ));
        }
        Some(n) => {
            let found = n.to_der().map_err(|e| malformed(WHAT, e))?;
            if found != expected {
                return Err(TsaError::Nonce(format!(
                    "its nonce is {}, the request's was {nonce:x}",
                    unsigned_hex(n.as_bytes())
                )));
            }
        }
    }
    Ok((token, checked.info))
}

/// The CA certificates of a PEM file (`--tsa-ca`): `Err` when it is not PEM certificates or
/// holds none.
pub fn ca_certificates(pem: &[u8]) -> Result<Vec<Certificate>> {
    let certs = Certificate::load_pem_chain(pem).map_err(|e| {
        TsaError::CaPem(format!(
            "it is not a list of PEM certificates ({e}); a DER certificate converts with `openssl x509 -inform DER -in FILE -out FILE.pem`"
        ))
    })?;
    if certs.is_empty() {
        return Err(TsaError::CaPem("it holds no certificate".into()));
    }
    Ok(certs)
}

/// Verifies a stored token (DER `ContentInfo`) over `imprint` (the head hash). See the module
/// documentation for what is checked. `ca_pem`: the PEM of the trusted CA certificates (and
/// any intermediates); `None` checks the signature against the certificate the token carries
/// and returns [`Trust::Unchecked`]; with CAs, success is [`Trust::Trusted`] and a chain
/// that does not verify is [`TsaError::Untrusted`].
pub fn verify_token(
    token_der: &[u8],
    imprint: &[u8; 32],
    ca_pem: Option<&[u8]>,
) -> Result<(TokenInfo, Trust)> {
    let anchors = match ca_pem {
        None => None,
        Some(pem) => Some(ca_certificates(pem)?),
    };
    let checked = check_token(token_der, imprint, anchors.as_deref().unwrap_or(&[]))?;
    match anchors {
        None => Ok((checked.info, Trust::Unchecked)),
        Some(anchors) => {
            check_chain(
                &checked.signer,
                &checked.carried,
                &anchors,
                checked.info.gen_time_unix,
            )?;
            Ok((checked.info, Trust::Trusted))
        }
    }
}

/// A token whose content, imprint, signature and signer certificate were checked.
struct Checked {
    tst: TstInfo,
    info: TokenInfo,
    signer: Certificate,
    carried: Vec<Certificate>,
}

/// Everything in a token but the chain to a CA (and the nonce).
fn check_token(token_der: &[u8], imprint: &[u8; 32], extra: &[Certificate]) -> Result<Checked> {
    const WHAT: &str = "time-stamp token";
    let ci = ContentInfo::from_der(token_der).map_err(|e| malformed(WHAT, e))?;
    if ci.content_type != rfc5911::ID_SIGNED_DATA {
        return Err(malformed(
            WHAT,
            format!(
                "its content type is {}, not CMS SignedData",
                ci.content_type
            ),
        ));
    }
    let sd: SignedData = ci.content.decode_as().map_err(|e| malformed(WHAT, e))?;
    if sd.version != CmsVersion::V3 {
        return Err(malformed(
            WHAT,
            format!("its SignedData has version {}, not 3", sd.version as u8),
        ));
    }
    let econtent = &sd.encap_content_info;
    if econtent.econtent_type != rfc3161::ID_CT_TST_INFO {
        return Err(malformed(
            WHAT,
            format!(
                "it signs content of type {}, not a TSTInfo (1.2.840.113549.1.9.16.1.4)",
                econtent.econtent_type
            ),
        ));
    }
    let tst_der: OctetString = econtent
        .econtent
        .as_ref()
        .ok_or_else(|| malformed(WHAT, "its TSTInfo is missing (detached content)"))?
        .decode_as()
        .map_err(|e| malformed(WHAT, e))?;
    let tst_der = tst_der.as_bytes();
    let tst = TstInfo::from_der(tst_der).map_err(|e| malformed(WHAT, format!("TSTInfo: {e}")))?;
    if tst.version != 1 {
        return Err(malformed(
            WHAT,
            format!("its TSTInfo has version {}, not 1", tst.version),
        ));
    }

    // The imprint first: the most useful thing to say about a token for another hash.
    let mi = &tst.message_imprint;
    if mi.hash_algorithm.oid != rfc5912::ID_SHA_256 || !null_or_absent(&mi.hash_algorithm) {
        return Err(TsaError::ImprintAlgorithm {
            oid: mi.hash_algorithm.oid.to_string(),
        });
    }
    if mi.hashed_message.as_bytes() != imprint.as_slice() {
        return Err(TsaError::CoversAnotherHash {
            expected: hex::encode(imprint),
            found: hex::encode(mi.hashed_message.as_bytes()),
        });
    }
    let (gen_time, gen_time_unix) = parse_gen_time(&tst.gen_time)?;

    // The signer and its certificate.
    let signers = sd.signer_infos.0.as_slice();
    let [si] = signers else {
        return Err(malformed(
            WHAT,
            format!(
                "it has {} signers; RFC 3161 requires exactly one",
                signers.len()
            ),
        ));
    };
    let carried: Vec<Certificate> = sd
        .certificates
        .as_ref()
        .map(|set| {
            set.0
                .iter()
                .filter_map(|c| match c {
                    CertificateChoices::Certificate(c) => Some(c.clone()),
                    CertificateChoices::Other(_) => None,
                })
                .collect()
        })
        .unwrap_or_default();
    let signer = carried
        .iter()
        .chain(extra)
        .find(|c| identifies(&si.sid, c))
        .cloned()
        .ok_or_else(|| {
            malformed(
                WHAT,
                "it does not carry the certificate of its signer (was the request sent with certReq?)",
            )
        })?;
    let subject = signer.tbs_certificate().subject().to_string();
    let expected_version = match si.sid {
        SignerIdentifier::IssuerAndSerialNumber(_) => CmsVersion::V1,
        SignerIdentifier::SubjectKeyIdentifier(_) => CmsVersion::V3,
    };
    if si.version != expected_version {
        return Err(malformed(
            WHAT,
            format!(
                "its SignerInfo has version {}, not {}",
                si.version as u8, expected_version as u8
            ),
        ));
    }

    check_signed_attributes(&sd, si, tst_der, &signer)?;
    check_tsa_certificate(&signer, &subject, gen_time_unix, &gen_time)?;
    if let Some(name) = &tst.tsa {
        check_tsa_name(name, &signer, &subject)?;
    }

    let info = TokenInfo {
        gen_time,
        gen_time_unix,
        serial: unsigned_hex(tst.serial_number.as_bytes()),
        tsa: subject,
        policy: tst.policy.to_string(),
    };
    Ok(Checked {
        tst,
        info,
        signer,
        carried,
    })
}

fn null_or_absent(alg: &AlgorithmIdentifierOwned) -> bool {
    match &alg.parameters {
        None => true,
        Some(p) => p.tag() == Tag::Null && p.value().is_empty(),
    }
}

fn unsigned_hex(bytes: &[u8]) -> String {
    let start = bytes
        .iter()
        .position(|b| *b != 0)
        .unwrap_or(bytes.len().saturating_sub(1));
    hex::encode(&bytes[start..])
}

/// Whether `sid` names `cert`.
fn identifies(sid: &SignerIdentifier, cert: &Certificate) -> bool {
    let tbs = cert.tbs_certificate();
    match sid {
        SignerIdentifier::IssuerAndSerialNumber(isn) => {
            isn.issuer == *tbs.issuer() && isn.serial_number == *tbs.serial_number()
        }
        SignerIdentifier::SubjectKeyIdentifier(ski) => {
            matches!(tbs.get_extension::<SubjectKeyIdentifier>(), Ok(Some((_, own))) if own == *ski)
        }
    }
}

/// The single value of the signed attribute `oid`, if present; two instances or a set of
/// values other than one is an error.
fn single_attribute<'a>(
    si: &'a SignerInfo,
    oid: ObjectIdentifier,
    name: &str,
) -> Result<Option<&'a Any>> {
    let Some(attrs) = &si.signed_attrs else {
        return Ok(None);
    };
    let mut found = attrs.iter().filter(|a| a.oid == oid);
    let Some(attr) = found.next() else {
        return Ok(None);
    };
    if found.next().is_some() || attr.values.len() != 1 {
        return Err(TsaError::BadSignature(format!(
            "the {name} attribute must appear once with one value"
        )));
    }
    Ok(attr.values.iter().next())
}

/// The signed attributes: content type, message digest, ESS signing certificate, and the
/// signature over them.
fn check_signed_attributes(
    sd: &SignedData,
    si: &SignerInfo,
    tst_der: &[u8],
    signer: &Certificate,
) -> Result<()> {
    let bad = |s: String| TsaError::BadSignature(s);
    let signed_attrs = si
        .signed_attrs
        .as_ref()
        .ok_or_else(|| bad("it has no signed attributes (required for a TSTInfo)".into()))?;
    let digest_alg = HashAlg::from_algorithm(&si.digest_alg).ok_or_else(|| {
        bad(format!(
            "its digest algorithm {} is not supported (SHA-256, SHA-384, SHA-512)",
            si.digest_alg.oid
        ))
    })?;
    if !sd.digest_algorithms.iter().all(null_or_absent) {
        return Err(bad(
            "a digest algorithm of the SignedData has unexpected parameters".into(),
        ));
    }
    if !sd
        .digest_algorithms
        .iter()
        .any(|a| a.oid == si.digest_alg.oid)
    {
        return Err(bad(
            "the signer's digest algorithm is not among the SignedData's digest algorithms".into(),
        ));
    }

    let content_type = single_attribute(si, rfc5911::ID_CONTENT_TYPE, "content-type")?
        .ok_or_else(|| bad("the content-type attribute is missing".into()))?;
    let content_type: ObjectIdentifier = content_type
        .decode_as()
        .map_err(|e| bad(format!("the content-type attribute is malformed ({e})")))?;
    if content_type != rfc3161::ID_CT_TST_INFO {
        return Err(bad(format!(
            "the content-type attribute is {content_type}, not id-ct-TSTInfo"
        )));
    }

    let digest = single_attribute(si, rfc5911::ID_MESSAGE_DIGEST, "message-digest")?
        .ok_or_else(|| bad("the message-digest attribute is missing".into()))?;
    let digest: OctetString = digest
        .decode_as()
        .map_err(|e| bad(format!("the message-digest attribute is malformed ({e})")))?;
    if digest.as_bytes() != digest_alg.digest(tst_der).as_slice() {
        return Err(bad(
            "the message-digest attribute does not match the TSTInfo (the token was altered)"
                .into(),
        ));
    }

    // ESS: the signed attributes name the signer's certificate (RFC 3161 §2.4.2, RFC 5816).
    let cert_der = signer
        .to_der()
        .map_err(|e| bad(format!("the signer certificate cannot be encoded ({e})")))?;
    if let Some(v2) = single_attribute(
        si,
        rfc5911::ID_AA_SIGNING_CERTIFICATE_V_2,
        "signing-certificate-v2",
    )? {
        let v2: SigningCertificateV2 = v2.decode_as().map_err(|e| {
            bad(format!(
                "the signing-certificate-v2 attribute is malformed ({e})"
            ))
        })?;
        let first = v2.certs.first().ok_or_else(|| {
            bad("the signing-certificate-v2 attribute names no certificate".into())
        })?;
        let alg = match &first.hash_algorithm {
            None => HashAlg::Sha256,
            Some(a) => HashAlg::from_algorithm(a).ok_or_else(|| {
                bad(format!(
                    "the signing-certificate-v2 attribute uses unsupported hash {}",
                    a.oid
                ))
            })?,
        };
        if first.cert_hash.as_bytes() != alg.digest(&cert_der).as_slice() {
            return Err(bad(
                "the certificate it carries is not the one its signing-certificate-v2 attribute names"
                    .into(),
            ));
        }
    } else if let Some(v1) = single_attribute(
        si,
        rfc5911::ID_AA_SIGNING_CERTIFICATE,
        "signing-certificate",
    )? {
        let v1: SigningCertificate = v1.decode_as().map_err(|e| {
            bad(format!(
                "the signing-certificate attribute is malformed ({e})"
            ))
        })?;
        let first = v1
            .certs
            .first()
            .ok_or_else(|| bad("the signing-certificate attribute names no certificate".into()))?;
        if first.cert_hash.as_bytes() != sha1::Sha1::digest(&cert_der).as_slice() {
            return Err(bad(
                "the certificate it carries is not the one its signing-certificate attribute names"
                    .into(),
            ));
        }
    } else {
        return Err(bad(
            "it has no ESS signing-certificate attribute (RFC 3161 requires one)".into(),
        ));
    }

    let signed = signed_attrs
        .to_der()
        .map_err(|e| bad(format!("the signed attributes cannot be encoded ({e})")))?;
    verify_signature(
        signer.tbs_certificate().subject_public_key_info(),
        &si.signature_algorithm,
        Some(digest_alg),
        &signed,
        si.signature.as_bytes(),
    )
    .map_err(bad)
}

/// The TSA certificate: critical extended key usage, exactly timeStamping; key usage (if
/// any) for signatures; valid at genTime.
fn check_tsa_certificate(cert: &Certificate, subject: &str, at: i64, at_text: &str) -> Result<()> {
    let err = |reason: String| TsaError::SignerCertificate {
        subject: subject.to_string(),
        reason,
    };
    let tbs = cert.tbs_certificate();
    let mut eku = None;
    for ext in tbs.extensions().into_iter().flatten() {
        if ext.extn_id == rfc5280::ID_CE_EXT_KEY_USAGE {
            if eku.is_some() {
                return Err(err("has two extended key usage extensions".into()));
            }
            let purposes: x509_cert::ext::pkix::ExtendedKeyUsage =
                Decode::from_der(ext.extn_value.as_bytes())
                    .map_err(|e| err(format!("has a malformed extended key usage ({e})")))?;
            eku = Some((ext.critical, purposes));
        }
    }
    let Some((critical, purposes)) = eku else {
        return Err(err(
            "has no extended key usage; a TSA certificate must have id-kp-timeStamping (RFC 3161 §2.3)".into(),
        ));
    };
    if !purposes.0.contains(&rfc5280::ID_KP_TIME_STAMPING) {
        let list: Vec<String> = purposes.0.iter().map(ToString::to_string).collect();
        return Err(err(format!(
            "is not for time-stamping: its extended key usage is {} and lacks id-kp-timeStamping (1.3.6.1.5.5.7.3.8)",
            list.join(", ")
        )));
    }
    if purposes.0.len() != 1 {
        return Err(err(
            "has other extended key usages besides id-kp-timeStamping (RFC 3161 §2.3 allows only that one)".into(),
        ));
    }
    if !critical {
        return Err(err(
            "has an extended key usage that is not critical (RFC 3161 §2.3 requires it to be critical)".into(),
        ));
    }
    match tbs.get_extension::<KeyUsage>() {
        Err(e) => return Err(err(format!("has a malformed key usage ({e})"))),
        Ok(Some((_, ku))) if !ku.digital_signature() && !ku.non_repudiation() => {
            return Err(err(
                "has a key usage that allows neither digitalSignature nor nonRepudiation".into(),
            ));
        }
        Ok(_) => {}
    }
    if let Some(reason) = outside_validity(cert, at) {
        return Err(err(format!(
            "was not valid at the token's time {at_text}: {reason}"
        )));
    }
    Ok(())
}

/// The TSTInfo's `tsa` field, when present, "MUST be one of the subject names included in
/// the certificate that is to be used to verify the token" (RFC 3161 §2.4.2).
fn check_tsa_name(name: &GeneralName, cert: &Certificate, subject: &str) -> Result<()> {
    let tbs = cert.tbs_certificate();
    if let GeneralName::DirectoryName(dn) = name
        && dn == tbs.subject()
    {
        return Ok(());
    }
    if let Ok(Some((_, san))) = tbs.get_extension::<SubjectAltName>()
        && san.0.contains(name)
    {
        return Ok(());
    }
    let named = match name {
        GeneralName::DirectoryName(dn) => dn.to_string(),
        GeneralName::DnsName(s) => s.to_string(),
        GeneralName::Rfc822Name(s) => s.to_string(),
        GeneralName::UniformResourceIdentifier(s) => s.to_string(),
        other => format!("{other:?}"),
    };
    Err(TsaError::SignerCertificate {
        subject: subject.to_string(),
        reason: format!("is not that of the TSA the token names ({named})"),
    })
}

/// Why `cert` was not valid at `at` (Unix seconds), or None if it was.
fn outside_validity(cert: &Certificate, at: i64) -> Option<String> {
    let validity = cert.tbs_certificate().validity();
    let secs = |t: x509_cert::time::Time| {
        i64::try_from(t.to_unix_duration().as_secs()).unwrap_or(i64::MAX)
    };
    let (from, to) = (secs(validity.not_before), secs(validity.not_after));
    if at < from {
        Some(format!("it is valid only from {}", validity.not_before))
    } else if at > to {
        Some(format!("it expired at {}", validity.not_after))
    } else {
        None
    }
}

/// The chain from `signer` to one of `anchors`, through `carried` (the token's certificates)
/// or the anchors themselves, each signature verified, each validity containing `at`.
fn check_chain(
    signer: &Certificate,
    carried: &[Certificate],
    anchors: &[Certificate],
    at: i64,
) -> Result<()> {
    let subject = signer.tbs_certificate().subject().to_string();
    let untrusted = |reason: String| TsaError::Untrusted {
        subject: subject.clone(),
        reason,
    };
    let mut current = signer.clone();
    for _ in 0..=MAX_CHAIN_DEPTH {
        if anchors.contains(&current) {
            // Pinned: the certificate is itself among the trusted ones (its validity was
            // checked when it became `current`).
            return Ok(());
        }
        let issuer_name = current.tbs_certificate().issuer().clone();
        let mut failures = Vec::new();
        // An anchor that issued it ends the chain.
        for anchor in anchors
            .iter()
            .filter(|a| *a.tbs_certificate().subject() == issuer_name)
        {
            match verify_certificate_signature(&current, anchor) {
                Err(e) => failures.push(format!(
                    "the signature of {} does not verify with the key of the CA certificate {issuer_name} ({e})",
                    current.tbs_certificate().subject()
                )),
                Ok(()) => {
                    return match outside_validity(anchor, at) {
                        Some(reason) => Err(untrusted(format!(
                            "the CA certificate {issuer_name} was not valid at the token's time: {reason}"
                        ))),
                        None => Ok(()),
                    };
                }
            }
        }
        // Else an intermediate (carried in the token or given with the CAs).
        let next = carried.iter().chain(anchors).find(|c| {
            *c != &current
                && *c.tbs_certificate().subject() == issuer_name
                && verify_certificate_signature(&current, c).is_ok()
        });
        let Some(next) = next else {
            if failures.is_empty() {
                failures.push(format!(
                    "its issuer {issuer_name} is not among the given CA certificates{}",
                    if current == *signer {
                        String::new()
                    } else {
                        format!(" (reached through {})", current.tbs_certificate().subject())
                    }
                ));
            }
            return Err(untrusted(failures.join("; ")));
        };
        let name = next.tbs_certificate().subject().to_string();
        match next.tbs_certificate().get_extension::<BasicConstraints>() {
            Ok(Some((_, bc))) if bc.ca => {}
            _ => {
                return Err(untrusted(format!(
                    "the intermediate certificate {name} is not a CA certificate"
                )));
            }
        }
        if let Ok(Some((_, ku))) = next.tbs_certificate().get_extension::<KeyUsage>()
            && !ku.key_cert_sign()
        {
            return Err(untrusted(format!(
                "the intermediate certificate {name} may not sign certificates (key usage)"
            )));
        }
        if let Some(reason) = outside_validity(next, at) {
            return Err(untrusted(format!(
                "the intermediate certificate {name} was not valid at the token's time: {reason}"
            )));
        }
        current = next.clone();
    }
    Err(untrusted(format!(
        "no CA was reached within {MAX_CHAIN_DEPTH} certificates"
    )))
}

fn verify_certificate_signature(
    cert: &Certificate,
    issuer: &Certificate,
) -> std::result::Result<(), String> {
    if cert.signature_algorithm() != cert.tbs_certificate().signature() {
        return Err("its two signature algorithm fields differ".into());
    }
    let tbs = cert
        .tbs_certificate()
        .to_der()
        .map_err(|e| format!("cannot encode it ({e})"))?;
    let sig = cert
        .signature()
        .as_bytes()
        .ok_or("its signature is not a whole number of bytes")?;
    verify_signature(
        issuer.tbs_certificate().subject_public_key_info(),
        cert.signature_algorithm(),
        None,
        &tbs,
        sig,
    )
}

// ---------------------------------------------------------------------------------------
// Hashes and signatures.
// ---------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum HashAlg {
    Sha256,
    Sha384,
    Sha512,
}

impl HashAlg {
    fn from_oid(oid: ObjectIdentifier) -> Option<Self> {
        match oid {
            rfc5912::ID_SHA_256 => Some(Self::Sha256),
            rfc5912::ID_SHA_384 => Some(Self::Sha384),
            rfc5912::ID_SHA_512 => Some(Self::Sha512),
            _ => None,
        }
    }

    fn from_algorithm(alg: &AlgorithmIdentifierOwned) -> Option<Self> {
        if null_or_absent(alg) {
            Self::from_oid(alg.oid)
        } else {
            None
        }
    }

    fn digest(self, data: &[u8]) -> Vec<u8> {
        match self {
            Self::Sha256 => sha2::Sha256::digest(data).to_vec(),
            Self::Sha384 => sha2::Sha384::digest(data).to_vec(),
            Self::Sha512 => sha2::Sha512::digest(data).to_vec(),
        }
    }
}

enum PublicKey {
    Rsa(rsa::PublicKey),
    P256(p256::ecdsa::VerifyingKey),
    P384(p384::ecdsa::VerifyingKey),
}

fn public_key(spki: &SubjectPublicKeyInfoOwned) -> std::result::Result<PublicKey, String> {
    let key_bytes = spki
        .subject_public_key
        .as_bytes()
        .ok_or("the public key is not a whole number of bytes")?;
    match spki.algorithm.oid {
        rfc5912::RSA_ENCRYPTION => {
            use rsa::pkcs1::DecodeRsaPublicKey as _;
            rsa::PublicKey::from_pkcs1_der(key_bytes)
                .map(PublicKey::Rsa)
                .map_err(|e| format!("the RSA public key is malformed ({e})"))
        }
        rfc5912::ID_EC_PUBLIC_KEY => {
            let curve: ObjectIdentifier = spki
                .algorithm
                .parameters
                .as_ref()
                .ok_or("the EC public key names no curve")?
                .decode_as()
                .map_err(|e| format!("the EC public key's curve is malformed ({e})"))?;
            match curve {
                rfc5912::SECP_256_R_1 => p256::ecdsa::VerifyingKey::from_sec1_bytes(key_bytes)
                    .map(PublicKey::P256)
                    .map_err(|_| "the P-256 public key is malformed".to_string()),
                rfc5912::SECP_384_R_1 => p384::ecdsa::VerifyingKey::from_sec1_bytes(key_bytes)
                    .map(PublicKey::P384)
                    .map_err(|_| "the P-384 public key is malformed".to_string()),
                other => Err(format!(
                    "the EC curve {other} is not supported (P-256, P-384)"
                )),
            }
        }
        other => Err(format!(
            "the public key algorithm {other} is not supported (RSA, ECDSA)"
        )),
    }
}

/// Verifies `sig` over `message` with the key `spki`, by algorithm `alg`; `hint` is the
/// digest algorithm to use when `alg` names none (CMS `rsaEncryption`, `id-ecPublicKey`).
fn verify_signature(
    spki: &SubjectPublicKeyInfoOwned,
    alg: &AlgorithmIdentifierOwned,
    hint: Option<HashAlg>,
    message: &[u8],
    sig: &[u8],
) -> std::result::Result<(), String> {
    use p256::ecdsa::signature::hazmat::PrehashVerifier as _;
    enum Scheme {
        Pkcs1(HashAlg),
        Pss(HashAlg, usize),
        Ecdsa(HashAlg),
    }
    let need_hint =
        || hint.ok_or_else(|| format!("the signature algorithm {} names no digest", alg.oid));
    let params_null = || {
        if null_or_absent(alg) {
            Ok(())
        } else {
            Err(format!(
                "the signature algorithm {} has unexpected parameters",
                alg.oid
            ))
        }
    };
    let scheme = match alg.oid {
        rfc5912::RSA_ENCRYPTION => {
            params_null()?;
            Scheme::Pkcs1(need_hint()?)
        }
        rfc5912::SHA_256_WITH_RSA_ENCRYPTION => {
            params_null()?;
            Scheme::Pkcs1(HashAlg::Sha256)
        }
        rfc5912::SHA_384_WITH_RSA_ENCRYPTION => {
            params_null()?;
            Scheme::Pkcs1(HashAlg::Sha384)
        }
        rfc5912::SHA_512_WITH_RSA_ENCRYPTION => {
            params_null()?;
            Scheme::Pkcs1(HashAlg::Sha512)
        }
        rfc5912::ID_RSASSA_PSS => {
            let params: rsa::pkcs1::RsaPssParams<Any> = alg
                .parameters
                .as_ref()
                .ok_or("the RSASSA-PSS parameters are missing")?
                .decode_as()
                .map_err(|e| format!("the RSASSA-PSS parameters are malformed ({e})"))?;
            let hash = HashAlg::from_oid(params.hash.oid).ok_or_else(|| {
                format!("the RSASSA-PSS hash {} is not supported", params.hash.oid)
            })?;
            let mgf_hash = params
                .mask_gen
                .parameters
                .as_ref()
                .map(|p| p.oid)
                .ok_or("the RSASSA-PSS mask generation names no hash")?;
            if params.mask_gen.oid != rfc5912::ID_MGF_1 || HashAlg::from_oid(mgf_hash) != Some(hash)
            {
                return Err("the RSASSA-PSS mask generation is not MGF1 with the same hash".into());
            }
            Scheme::Pss(hash, usize::from(params.salt_len))
        }
        rfc5912::ECDSA_WITH_SHA_256 => Scheme::Ecdsa(HashAlg::Sha256),
        rfc5912::ECDSA_WITH_SHA_384 => Scheme::Ecdsa(HashAlg::Sha384),
        rfc5912::ECDSA_WITH_SHA_512 => Scheme::Ecdsa(HashAlg::Sha512),
        rfc5912::ID_EC_PUBLIC_KEY => Scheme::Ecdsa(need_hint()?),
        other => {
            return Err(format!("the signature algorithm {other} is not supported"));
        }
    };
    let key = public_key(spki)?;
    let invalid = || "the signature does not verify".to_string();
    match (scheme, key) {
        (Scheme::Pkcs1(h), PublicKey::Rsa(k)) => {
            let hashed = h.digest(message);
            let padding = match h {
                HashAlg::Sha256 => rsa::Pkcs1v15Sign::new::<sha2::Sha256>(),
                HashAlg::Sha384 => rsa::Pkcs1v15Sign::new::<sha2::Sha384>(),
                HashAlg::Sha512 => rsa::Pkcs1v15Sign::new::<sha2::Sha512>(),
            };
            k.verify(padding, &hashed, sig).map_err(|_| invalid())
        }
        (Scheme::Pss(h, salt), PublicKey::Rsa(k)) => {
            let hashed = h.digest(message);
            let result = match h {
                HashAlg::Sha256 => {
                    k.verify(rsa::Pss::<sha2::Sha256>::new_with_salt(salt), &hashed, sig)
                }
                HashAlg::Sha384 => {
                    k.verify(rsa::Pss::<sha2::Sha384>::new_with_salt(salt), &hashed, sig)
                }
                HashAlg::Sha512 => {
                    k.verify(rsa::Pss::<sha2::Sha512>::new_with_salt(salt), &hashed, sig)
                }
            };
            result.map_err(|_| invalid())
        }
        (Scheme::Ecdsa(h), PublicKey::P256(k)) => {
            let s = p256::ecdsa::Signature::from_der(sig)
                .map_err(|_| "the ECDSA signature is malformed".to_string())?;
            k.verify_prehash(&h.digest(message), &s)
                .map_err(|_| invalid())
        }
        (Scheme::Ecdsa(h), PublicKey::P384(k)) => {
            let s = p384::ecdsa::Signature::from_der(sig)
                .map_err(|_| "the ECDSA signature is malformed".to_string())?;
            k.verify_prehash(&h.digest(message), &s)
                .map_err(|_| invalid())
        }
        _ => Err(format!(
            "the signature algorithm {} does not fit the signer's key",
            alg.oid
        )),
    }
}

// ---------------------------------------------------------------------------------------
// genTime.
// ---------------------------------------------------------------------------------------

/// `YYYYMMDDhhmmss[.s...]Z` (RFC 3161 §2.4.2) to RFC 3339 and Unix seconds.
fn parse_gen_time(any: &Any) -> Result<(String, i64)> {
    let bad = |why: &str| malformed("time-stamp token", format!("its genTime {why}"));
    if any.tag() != Tag::GeneralizedTime {
        return Err(bad("is not a GeneralizedTime"));
    }
    let text = std::str::from_utf8(any.value()).map_err(|_| bad("is not text"))?;
    let body = text
        .strip_suffix('Z')
        .ok_or_else(|| bad("is not in UTC (no trailing Z)"))?;
    let (whole, fraction) = match body.split_once('.') {
        Some((w, f)) => (w, Some(f)),
        None => (body, None),
    };
    if whole.len() != 14 || !whole.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad(&format!("'{text}' is not YYYYMMDDhhmmss[.s]Z")));
    }
    if let Some(f) = fraction
        && (f.is_empty() || !f.bytes().all(|b| b.is_ascii_digit()) || f.ends_with('0'))
    {
        return Err(bad(&format!(
            "'{text}' has a malformed fraction of a second"
        )));
    }
    let num = |range: std::ops::Range<usize>| -> i64 {
        whole[range]
            .bytes()
            .fold(0i64, |acc, b| acc * 10 + i64::from(b - b'0'))
    };
    let (year, month, day) = (num(0..4), num(4..6), num(6..8));
    let (hour, minute, second) = (num(8..10), num(10..12), num(12..14));
    let leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    let month_days = [
        31,
        if leap { 29 } else { 28 },
        31,
        30,
        31,
        30,
        31,
        31,
        30,
        31,
        30,
        31,
    ];
    let valid_day = usize::try_from(month - 1)
        .ok()
        .and_then(|m| month_days.get(m))
        .is_some_and(|max| (1..=*max).contains(&day));
    if !valid_day || hour > 23 || minute > 59 || second > 59 {
        return Err(bad(&format!("'{text}' is not a valid date and time")));
    }
    let mut rfc3339 = String::with_capacity(32);
    let _ = write!(
        rfc3339,
        "{year:04}-{month:02}-{day:02}T{hour:02}:{minute:02}:{second:02}"
    );
    if let Some(f) = fraction {
        let _ = write!(rfc3339, ".{f}");
    }
    rfc3339.push('Z');
    let unix = days_from_civil(year, month, day) * 86_400 + hour * 3600 + minute * 60 + second;
    Ok((rfc3339, unix))
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
fn days_from_civil(year: i64, month: i64, day: i64) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (month + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gt(s: &str) -> Any {
        Any::new(Tag::GeneralizedTime, s.as_bytes()).expect("any")
    }

    #[test]
    fn gen_time_forms() {
        assert_eq!(
            parse_gen_time(&gt("20261216192000Z")).expect("plain"),
            ("2026-12-16T19:20:00Z".to_string(), 1_797_448_800)
        );
        assert_eq!(
            parse_gen_time(&gt("19700101000000.25Z")).expect("fraction"),
            ("1970-01-01T00:00:00.25Z".to_string(), 0)
        );
        assert_eq!(
            parse_gen_time(&gt("20000229235959Z")).expect("leap").1,
            951_868_799
        );
        for bad in [
            "20261216192000",
            "2026121619200Z",
            "20261316192000Z",
            "20250229120000Z",
            "20261216246000Z",
            "20261216192000.Z",
            "20261216192000.50Z",
            "2026121619200aZ",
            "20261216192000+0100",
        ] {
            assert!(parse_gen_time(&gt(bad)).is_err(), "{bad} accepted");
        }
        let utc = Any::new(Tag::UtcTime, b"261216192000Z".as_slice()).expect("any");
        assert!(parse_gen_time(&utc).is_err());
    }

    #[test]
    fn request_is_der_with_nonce_and_cert_req() {
        let imprint = [7u8; 32];
        let der = request_with_nonce(&imprint, 0x8000_0000_0000_0001).expect("request");
        let req = TimeStampReq::from_der(&der).expect("decodes");
        assert_eq!(req.version, 1);
        assert!(req.cert_req);
        assert_eq!(req.message_imprint.hashed_message.as_bytes(), &imprint);
        assert_eq!(req.message_imprint.hash_algorithm.oid, rfc5912::ID_SHA_256);
        assert_eq!(
            req.nonce.expect("nonce").as_bytes(),
            &[0x80, 0, 0, 0, 0, 0, 0, 1]
        );
        let (_, n1) = request(&imprint).expect("request");
        let (_, n2) = request(&imprint).expect("request");
        assert_ne!(n1, n2, "nonces are random");
    }

    #[test]
    fn small_ints() {
        let int = |b: &[u8]| Int::new(b).expect("int");
        assert_eq!(small_int(&int(&[0])), Some(0));
        assert_eq!(small_int(&int(&[2])), Some(2));
        assert_eq!(small_int(&int(&[0xff])), None);
        assert_eq!(unsigned_hex(&[0, 0x80, 1]), "8001");
        assert_eq!(unsigned_hex(&[0]), "00");
    }
}
