//! Who and when: `sign` and `timestamp` entries, which attest the ledger's head.
//!
//! - A `sign` entry (id: the key's fingerprint, `SHA256:…`) holds an SSH signature in the
//!   SSHSIG format of `ssh-keygen -Y sign -n dossier-ledger` ([`crate::ledger::sshsig`]) over
//!   the head it signs: the 64 ASCII hex characters of the previous entry's hash, which is its
//!   `content` (and its `prev`). Fields: `signature` (the armored text), `public_key` (OpenSSH
//!   form), `namespace`.
//! - A `timestamp` entry (id: the authority's URL) holds an RFC 3161 token
//!   ([`crate::ledger::tsa`]) whose message imprint is the head it covers (SHA-256: the 32
//!   bytes of the previous entry's hash, its `content`). Fields: `token` (DER, base64),
//!   `gen_time` (RFC 3339), `tsa` (the signer's subject), `serial`.
//!
//! Either covers every entry before it, since each entry's hash covers its predecessor's.
//! [`check`] verifies every one against what the reviewer trusts (an allowed-signers file,
//! the CA certificates of time-stamping authorities) and derives, for each entry, the earliest
//! trusted time it is proven to precede.

use std::collections::BTreeMap;
use std::path::Path;

use base64::Engine as _;
use serde::Serialize;

use crate::base::clock::Clock;
use crate::ledger::chain::{Entry, Kind, Ledger, LedgerError};
use crate::ledger::git::Git;
use crate::ledger::{sshsig, tsa};

/// What the reviewer trusts.
#[derive(Default)]
pub struct Trusted<'a> {
    pub allowed_signers: Option<&'a sshsig::AllowedSigners>,
    /// The PEM of the CA certificates time-stamping authorities must chain to.
    pub tsa_ca: Option<&'a [u8]>,
    /// The verifier's clock (seconds since the epoch), at which a signing key's validity is
    /// judged when no trusted time-stamp covers its signature; `None`: the entry's own `at`.
    pub now: Option<i64>,
}

/// What one `sign` entry proves.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct SignatureReport {
    /// The `sign` entry.
    pub entry: u64,
    /// The entry whose hash (the head then) it signs.
    pub covers: u64,
    pub fingerprint: String,
    /// `signed` (by an allowed signer), `unchecked` (valid, but no allowed-signers file was
    /// given), `not-allowed` (valid, by a key the allowed-signers file does not allow here), or
    /// `bad` (not a valid signature of the head).
    pub verdict: &'static str,
    /// The allowed-signers principals that accepted it.
    pub principals: Vec<String>,
    /// Why it is bad, or what was not checked.
    pub why: String,
}

/// What one `timestamp` entry proves.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct TimestampReport {
    pub entry: u64,
    pub covers: u64,
    /// The token's `genTime` (as it says; trusted only when `verdict` is `trusted`).
    pub gen_time: String,
    pub tsa: String,
    /// `trusted` (chains to a given CA), `unchecked` (valid signature, no CA given), `bad`.
    pub verdict: &'static str,
    pub why: String,
}

/// An entry's claimed time that is later than a trusted time proven after it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct TimeConflict {
    pub entry: u64,
    pub at: String,
    pub timestamp_entry: u64,
    pub gen_time: String,
}

/// Every attestation of a ledger, checked.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Attestations {
    pub signatures: Vec<SignatureReport>,
    pub timestamps: Vec<TimestampReport>,
    /// Entry seq → the earliest trusted `genTime` it is proven to precede (and the timestamp
    /// entry that proves it).
    pub proven_before: BTreeMap<u64, (String, u64)>,
    pub conflicts: Vec<TimeConflict>,
    /// The same against tokens whose authority was not checked (no `--tsa-ca`): not findings,
    /// but said.
    pub unchecked_conflicts: Vec<TimeConflict>,
}

impl Attestations {
    /// The problems: bad signatures and tokens, and claimed times a trusted time contradicts.
    pub fn problems(&self) -> Vec<(u64, String)> {
        let mut out = Vec::new();
        for s in &self.signatures {
            match s.verdict {
                "bad" => out.push((
                    s.entry,
                    format!("its signature of entry {}'s hash does not hold: {}", s.covers, s.why),
                )),
                "not-allowed" => out.push((
                    s.entry,
                    format!(
                        "its signature of entry {}'s hash is valid, but not by a signer you allow: {}",
                        s.covers, s.why
                    ),
                )),
                _ => {}
            }
        }
        for t in self.timestamps.iter().filter(|t| t.verdict == "bad") {
            out.push((
                t.entry,
                format!(
                    "its time-stamp token for entry {}'s hash does not hold: {}",
                    t.covers, t.why
                ),
            ));
        }
        for c in &self.conflicts {
            out.push((
                c.entry,
                format!(
                    "it claims `at` {}, later than {}, the trusted time of timestamp entry {} that covers it: its time is false",
                    c.at, c.gen_time, c.timestamp_entry
                ),
            ));
        }
        out
    }

    /// The last entry a signature by an allowed signer, or a trusted time-stamp, covers.
    pub fn fixed_until(&self) -> Option<u64> {
        let signed = self
            .signatures
            .iter()
            .filter(|s| s.verdict == "signed")
            .map(|s| s.covers);
        let stamped = self
            .timestamps
            .iter()
            .filter(|t| t.verdict == "trusted")
            .map(|t| t.covers);
        signed.chain(stamped).max()
    }

    /// Lines for a human: who signed which head, which times are proven.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        for c in &self.unchecked_conflicts {
            out.push(format!(
                "entry {} claims `at` {}, later than {}, the time of the (not trusted) token of entry {}: pass `--tsa-ca` to judge it",
                c.entry, c.at, c.gen_time, c.timestamp_entry
            ));
        }
        for s in &self.signatures {
            out.push(match s.verdict {
                "signed" => format!(
                    "signed: entry {} (the head at entry {}) by {} ({})",
                    s.entry,
                    s.covers,
                    s.principals.join(", "),
                    s.fingerprint
                ),
                "unchecked" => format!(
                    "signed: entry {} (the head at entry {}) by key {}, not checked against allowed signers ({})",
                    s.entry, s.covers, s.fingerprint, s.why
                ),
                "not-allowed" => format!(
                    "NOT ALLOWED signer: entry {} (the head at entry {}): a valid signature by {}, but {}",
                    s.entry, s.covers, s.fingerprint, s.why
                ),
                _ => format!(
                    "BAD signature: entry {} (the head at entry {}): {}",
                    s.entry, s.covers, s.why
                ),
            });
        }
        for t in &self.timestamps {
            out.push(match t.verdict {
                "trusted" => format!(
                    "timestamped: entries 1–{} existed before {} (entry {}, {}; trusted)",
                    t.covers, t.gen_time, t.entry, t.tsa
                ),
                "unchecked" => format!(
                    "timestamped: entries 1–{} before {} by {} (entry {}), not trusted: {}",
                    t.covers, t.gen_time, t.tsa, t.entry, t.why
                ),
                _ => format!(
                    "BAD timestamp: entry {} (for entry {}): {}",
                    t.entry, t.covers, t.why
                ),
            });
        }
        out
    }
}

/// The head hash an attestation entry covers, as the 32 bytes a token's imprint holds.
fn imprint(head: &str) -> Option<[u8; 32]> {
    let bytes = hex::decode(head).ok()?;
    bytes.try_into().ok()
}

/// The entry seq whose hash is `hash`.
fn seq_of(ledger: &Ledger, hash: &str, before: u64) -> u64 {
    ledger
        .entries
        .iter()
        .take(before.saturating_sub(1) as usize)
        .rev()
        .find(|e| e.hash() == hash)
        .map_or(0, |e| e.seq)
}

/// Checks every `sign` and `timestamp` entry of `ledger` against what is trusted.
pub fn check(ledger: &Ledger, trusted: &Trusted<'_>) -> Attestations {
    let mut out = Attestations::default();
    // Time-stamps first: a signature's key is judged valid at the trusted time that covers it.
    for pass in [Kind::Timestamp, Kind::Sign] {
        for e in ledger.entries.iter().filter(|e| e.kind == pass) {
            let covered = e.content_digest().to_owned();
            let covers = seq_of(ledger, &covered, e.seq);
            let field = |k: &str| e.body.get(k).and_then(|v| v.as_str()).unwrap_or("");
            match e.kind {
                Kind::Sign => {
                    let armored = field("signature");
                    // `valid-after`/`valid-before` are judged at the earliest trusted time the
                    // entry is proven to precede, else at the verifier's clock (as
                    // `ssh-keygen -Y verify` does), never at the entry's own claimed `at`.
                    let unix = |t: std::time::SystemTime| {
                        t.duration_since(std::time::UNIX_EPOCH)
                            .map_or(0, |d| d.as_secs() as i64)
                    };
                    let at = out
                        .proven_before
                        .get(&e.seq)
                        .and_then(|(t, _)| humantime::parse_rfc3339(t).ok())
                        .map(unix)
                        .or(trusted.now)
                        .unwrap_or_else(|| e.at_time().map_or(0, unix));
                    let report =
                        |verdict, fingerprint: String, principals, why: String| SignatureReport {
                            entry: e.seq,
                            covers,
                            fingerprint,
                            verdict,
                            principals,
                            why,
                        };
                    let valid = match field("namespace") {
                        sshsig::NAMESPACE => sshsig::verify_self(armored, covered.as_bytes())
                            .map_err(|e| e.to_string()),
                        other => Err(format!(
                            "its `namespace` is `{other}`, not `{}`",
                            sshsig::NAMESPACE
                        )),
                    };
                    let r = match (trusted.allowed_signers, valid) {
                        (_, Err(why)) => report("bad", e.id.clone(), Vec::new(), why.to_string()),
                        (_, Ok(fp)) if fp != e.id => report(
                            "bad",
                            fp.clone(),
                            Vec::new(),
                            format!("the entry names key {} but the signature is by {fp}", e.id),
                        ),
                        (Some(signers), Ok(fp)) => {
                            match sshsig::verify(armored, covered.as_bytes(), signers, at) {
                                Ok(s) => {
                                    report("signed", s.fingerprint, s.principals, String::new())
                                }
                                // Valid, but not by a key the reviewer allows (for this namespace,
                                // at this time).
                                Err(why) => report("not-allowed", fp, Vec::new(), why.to_string()),
                            }
                        }
                        (None, Ok(fp)) => report(
                            "unchecked",
                            fp,
                            Vec::new(),
                            "give `--allowed-signers FILE` to say whose key it is".to_owned(),
                        ),
                    };
                    out.signatures.push(r);
                }
                Kind::Timestamp => {
                    let token = base64::engine::general_purpose::STANDARD.decode(field("token"));
                    let result = match (token, imprint(&covered)) {
                        (Ok(token), Some(imprint)) => {
                            tsa::verify_token(&token, &imprint, trusted.tsa_ca)
                                .map_err(|e| e.to_string())
                        }
                        (Err(err), _) => Err(format!("its `token` is not base64: {err}")),
                        (_, None) => Err("it covers no entry hash".to_owned()),
                    };
                    let r = match result {
                        Ok((info, _))
                            if info.gen_time != field("gen_time")
                                || info.tsa != field("tsa")
                                || info.serial != field("serial") =>
                        {
                            TimestampReport {
                                entry: e.seq,
                                covers,
                                gen_time: info.gen_time.clone(),
                                tsa: info.tsa.clone(),
                                verdict: "bad",
                                why: format!(
                                    "the entry says `gen_time` {}, `tsa` {}, `serial` {}, but the token says {}, {}, {}",
                                    field("gen_time"),
                                    field("tsa"),
                                    field("serial"),
                                    info.gen_time,
                                    info.tsa,
                                    info.serial
                                ),
                            }
                        }
                        Ok((info, trust)) => {
                            let trusted_now = trust == tsa::Trust::Trusted;
                            // `genTime` is given to the second (the fraction, if any, is
                            // kept): a claimed time within a second of it is not contradicted.
                            let limit = humantime::parse_rfc3339(&info.gen_time)
                                .ok()
                                .map(|t| t + std::time::Duration::from_secs(1));
                            for earlier in ledger.entries.iter().take(covers as usize) {
                                if trusted_now {
                                    out.proven_before
                                        .entry(earlier.seq)
                                        .or_insert_with(|| (info.gen_time.clone(), e.seq));
                                }
                                if let (Some(at), Some(limit)) = (earlier.at_time(), limit)
                                    && at >= limit
                                {
                                    let conflict = TimeConflict {
                                        entry: earlier.seq,
                                        at: earlier.at.clone(),
                                        timestamp_entry: e.seq,
                                        gen_time: info.gen_time.clone(),
                                    };
                                    if trusted_now {
                                        out.conflicts.push(conflict);
                                    } else {
                                        out.unchecked_conflicts.push(conflict);
                                    }
                                }
                            }
                            TimestampReport {
                                entry: e.seq,
                                covers,
                                gen_time: info.gen_time,
                                tsa: info.tsa,
                                verdict: if trusted_now { "trusted" } else { "unchecked" },
                                why: if trusted_now {
                                    String::new()
                                } else {
                                    "the token's signature holds, but no CA was given (`--tsa-ca FILE`) to say whose authority it is".to_owned()
                                },
                            }
                        }
                        Err(why) => TimestampReport {
                            entry: e.seq,
                            covers,
                            gen_time: field("gen_time").to_owned(),
                            tsa: field("tsa").to_owned(),
                            verdict: "bad",
                            why,
                        },
                    };
                    out.timestamps.push(r);
                }
                _ => {}
            }
        }
    }
    out
}

/// Signs the ledger's head with the SSH key at `key` and appends the `sign` entry.
pub fn sign(
    root: &Path,
    ledger: &mut Ledger,
    clock: &dyn Clock,
    git: &dyn Git,
    key: &Path,
) -> Result<(Entry, sshsig::Signed), LedgerError> {
    if ledger.entries.is_empty() {
        return Err(LedgerError::Refused(
            "the ledger is empty: there is no head to sign".to_owned(),
        ));
    }
    let head = ledger.head();
    let signed =
        sshsig::sign(key, head.as_bytes()).map_err(|e| LedgerError::Refused(e.to_string()))?;
    let body = BTreeMap::from([
        ("signature".to_owned(), serde_json::json!(signed.armored)),
        (
            "public_key".to_owned(),
            serde_json::json!(signed.public_key),
        ),
        ("namespace".to_owned(), serde_json::json!(sshsig::NAMESPACE)),
    ]);
    let e = ledger.append(
        root,
        clock,
        git,
        Kind::Sign,
        &signed.fingerprint,
        head,
        body,
    )?;
    Ok((e, signed))
}

/// Asks the time-stamping authority at `url` for a token over the ledger's head, checks the
/// reply and appends the `timestamp` entry.
pub fn timestamp(
    root: &Path,
    ledger: &mut Ledger,
    clock: &dyn Clock,
    git: &dyn Git,
    url: &str,
) -> Result<(Entry, tsa::TokenInfo), LedgerError> {
    if ledger.entries.is_empty() {
        return Err(LedgerError::Refused(
            "the ledger is empty: there is no head to time-stamp".to_owned(),
        ));
    }
    ledger.verify().map_err(|e| {
        LedgerError::Refused(format!(
            "{e}; the ledger must verify before anything is appended (`dossier ledger verify`)"
        ))
    })?;
    let head = ledger.head();
    let Some(imprint) = imprint(&head) else {
        return Err(LedgerError::Refused(format!(
            "the head `{head}` is not a sha256"
        )));
    };
    let fail = |e: tsa::TsaError| LedgerError::Refused(format!("{e}; nothing was appended"));
    let (request, nonce) = tsa::request(&imprint).map_err(fail)?;
    let reply = tsa::post(url, &request).map_err(fail)?;
    let (token, info) = tsa::accept_reply(&reply, &imprint, nonce).map_err(fail)?;
    let body = BTreeMap::from([
        (
            "token".to_owned(),
            serde_json::json!(base64::engine::general_purpose::STANDARD.encode(&token)),
        ),
        ("gen_time".to_owned(), serde_json::json!(info.gen_time)),
        ("tsa".to_owned(), serde_json::json!(info.tsa)),
        ("serial".to_owned(), serde_json::json!(info.serial)),
    ]);
    let e = ledger.append(root, clock, git, Kind::Timestamp, url, head, body)?;
    Ok((e, info))
}
