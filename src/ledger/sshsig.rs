//! SSH signatures (SSHSIG) over ledger heads, interoperable with `ssh-keygen -Y`.
//!
//! `dossier ledger sign` signs the ledger's head (the 64 lowercase hex characters of the
//! sha256 of the last line of `dossier.ledger`, as ASCII bytes, no newline) with an SSH key,
//! exactly as `ssh-keygen -Y sign -f KEY -n dossier-ledger FILE` signs a file holding those
//! bytes; `dossier ledger verify --allowed-signers FILE` checks the signatures against an
//! OpenSSH allowed_signers file and says who signed. Either side may be done with
//! `ssh-keygen` instead:
//!
//! ```text
//! printf %s "$HEAD" > head && ssh-keygen -Y sign -f ~/.ssh/id_ed25519 -n dossier-ledger head
//! ssh-keygen -Y verify -f allowed_signers -I alice@example.com -n dossier-ledger -s head.sig < head
//! ```
//!
//! The signature format itself (PROTOCOL.sshsig) is the `ssh-key` crate's ([`SshSig`]): like
//! `ssh-keygen`, [`sign`] hashes the message with SHA-512 and, for RSA keys, signs with
//! `rsa-sha2-512`. Keys of type `ssh-ed25519`, `ecdsa-sha2-nistp256` and `ssh-rsa` can sign;
//! signatures by those and by the FIDO types `sk-ssh-ed25519@openssh.com` and
//! `sk-ecdsa-sha2-nistp256@openssh.com` can be verified.
//!
//! What this module writes itself is the allowed_signers parser ([`AllowedSigners`]), after
//! the ALLOWED SIGNERS section of `ssh-keygen(1)` and OpenSSH's own parser:
//!
//! ```text
//! # comment
//! alice@example.com,*@ops.example.com ssh-ed25519 AAAA... optional comment
//! bob@example.com namespaces="dossier-ledger,git",valid-before="20301231Z" ssh-rsa AAAA...
//! *@example.com cert-authority ssh-ed25519 AAAA...
//! ```
//!
//! - the principals are a comma-separated pattern list (`*`, `?`, `!` to negate), which may
//!   be quoted to hold spaces;
//! - options (case-insensitive names, comma-separated, no spaces outside double quotes):
//!   `cert-authority`, `namespaces="PATTERN-LIST"`, `valid-after="TIME"`,
//!   `valid-before="TIME"`, where TIME is `YYYYMMDD`, `YYYYMMDDHHMM` or `YYYYMMDDHHMMSS`,
//!   in UTC when it ends in `Z` (or `UTC`) and otherwise in this machine's local time zone,
//!   as `ssh-keygen` reads it; a key is valid from valid-after to valid-before, both
//!   included; an unknown option is an error, as it is for `ssh-keygen`;
//! - a signature is accepted by the first line that holds its key (a plain key, not a
//!   `cert-authority` one), allows the namespace `dossier-ledger` and is valid at the time
//!   given by the caller (the ledger entry's), as `ssh-keygen -Y verify` checks a line; that
//!   line's principals name the signer, as `ssh-keygen -Y find-principals` reports them.
//!
//! One check is stricter than `ssh-keygen`'s: an SSHSIG version other than 1 is malformed
//! (`ssh-keygen` also takes 0; the version is not signed, so that byte could change unseen).
//! Whitespace around the armored text is ignored.
//!
//! Not supported, and reported as such, never accepted silently: signatures made with SSH
//! certificates (so `cert-authority` lines never match), ssh-agent, and private keys that are
//! encrypted with a passphrase or kept in the old PEM format.

use std::path::{Path, PathBuf};

use jiff::Timestamp;
use jiff::civil::DateTime;
use jiff::tz::TimeZone;
use ssh_key::public::KeyData;
use ssh_key::{Algorithm, EcdsaCurve, HashAlg, LineEnding, PrivateKey, PublicKey, SshSig};

/// The SSHSIG namespace of ledger-head signatures (`ssh-keygen -Y ... -n dossier-ledger`).
pub const NAMESPACE: &str = "dossier-ledger";

/// The hash the message is signed under; `ssh-keygen -Y sign` uses SHA-512 by default.
const HASH_ALG: HashAlg = HashAlg::Sha512;

/// The key types whose signatures this module can make or check, for error messages.
const SUPPORTED: &str = "dossier signs with ssh-ed25519, ecdsa-sha2-nistp256 and ssh-rsa keys, \
                         and verifies signatures by those (RSA with rsa-sha2-256 or rsa-sha2-512) \
                         and by FIDO sk-ssh-ed25519 and sk-ecdsa-sha2-nistp256 keys";

/// A signature made by [`sign`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Signed {
    /// The armored SSHSIG, `-----BEGIN SSH SIGNATURE-----` ... `-----END SSH SIGNATURE-----`,
    /// base64 wrapped at 70 columns as `ssh-keygen` writes it, ending in `"\n"`.
    pub armored: String,
    /// The signer's public key in OpenSSH form (`ssh-ed25519 AAAA... comment`), as a line of
    /// an allowed_signers file takes it after the principals.
    pub public_key: String,
    /// The signer's key fingerprint, `SHA256:` and unpadded base64, as `ssh-keygen -l` prints.
    pub fingerprint: String,
}

/// Who made a signature that [`verify`] accepted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Signer {
    /// The principals of the allowed_signers line that accepted the signature, as written
    /// there (each may be a pattern such as `*@example.com`, or a negation `!name`).
    pub principals: Vec<String>,
    /// The signing key's fingerprint, `SHA256:...`.
    pub fingerprint: String,
    /// The signing key's algorithm, such as `ssh-ed25519`, `ecdsa-sha2-nistp256`, `ssh-rsa`.
    pub algorithm: String,
}

impl Signer {
    /// Whether `identity` (such as `alice@example.com`) matches the principals, with OpenSSH's
    /// pattern-list rules (as `ssh-keygen -Y verify -I identity` applies them): some pattern
    /// matches it and no negated pattern (`!pattern`) does.
    pub fn matches_principal(&self, identity: &str) -> bool {
        pattern_list_matches(identity, self.principals.iter().map(String::as_str))
    }
}

/// A parsed OpenSSH allowed_signers file (see the module docs for the format).
#[derive(Clone, Debug)]
pub struct AllowedSigners {
    /// The file's name, for messages.
    file: String,
    /// Its lines, in order.
    pub entries: Vec<Entry>,
}

/// One line of an allowed_signers file.
#[derive(Clone, Debug)]
pub struct Entry {
    /// The 1-based line number.
    pub line: usize,
    /// The principals' patterns, split at commas.
    pub principals: Vec<String>,
    pub cert_authority: bool,
    /// The `namespaces="..."` pattern list, if given.
    pub namespaces: Option<String>,
    /// `valid-after` and `valid-before`, seconds since the epoch.
    pub valid_after: Option<i64>,
    pub valid_before: Option<i64>,
    pub key: KeyData,
}

/// Why a key could not be used, or a signature was not made or not accepted.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SigError {
    /// The key file could not be read.
    #[error("cannot read the SSH key `{}`: {source}", path.display())]
    ReadKey {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not an OpenSSH private key.
    #[error("`{}` is not an OpenSSH private key ({detail}); give the private key file, such as `~/.ssh/id_ed25519`, or its `.pub` next to it", path.display())]
    NotAPrivateKey {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        detail: String,
    },
    /// The private key is in the old PEM (or PKCS#8) format, which is not read.
    #[error("the key at `{}` is in the old PEM format, which dossier does not read; convert it to the OpenSSH format with `ssh-keygen -p -f {}` (which keeps its passphrase, if any)", path.display(), path.display())]
    LegacyKeyFormat {
        /// The key file.
        path: PathBuf,
    },
    /// The given `.pub` file is not a public key.
    #[error("`{}` is not an OpenSSH public key ({detail})", path.display())]
    NotAPublicKey {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        detail: String,
    },
    /// The `.pub` file given and the private key next to it are not one key pair.
    #[error("the public key `{}` does not belong to the private key `{}` next to it", public.display(), private.display())]
    KeyMismatch {
        /// The `.pub` file.
        public: PathBuf,
        /// The private key file.
        private: PathBuf,
    },
    /// The private key is encrypted with a passphrase.
    #[error("the key at `{}` is encrypted; dossier cannot ask for its passphrase nor use ssh-agent, so sign with a key that has none (for example a signing key made for the purpose with `ssh-keygen -t ed25519 -N '' -f FILE`), or sign the head with `ssh-keygen -Y sign -n {NAMESPACE}` yourself", path.display())]
    Encrypted {
        /// The key file.
        path: PathBuf,
    },
    /// The key type (or signature algorithm) is not supported.
    #[error("the algorithm {algorithm} is not supported; {SUPPORTED}")]
    UnsupportedAlgorithm {
        /// The algorithm's name.
        algorithm: String,
    },
    /// The key could not sign (a fault of the key or of the crypto library).
    #[error("signing with the key at `{}` failed: {detail}", path.display())]
    Sign {
        /// The key file.
        path: PathBuf,
        /// What the library said.
        detail: String,
    },
    /// The armored text is not a well-formed SSH signature.
    #[error(
        "the signature is malformed: {detail}; expected the armored text `ssh-keygen -Y sign` writes, from `-----BEGIN SSH SIGNATURE-----` to `-----END SSH SIGNATURE-----`"
    )]
    Malformed {
        /// What is wrong with it.
        detail: String,
    },
    /// The signature was made for another purpose than signing ledger heads.
    #[error(
        "the signature was made for the namespace {found:?}, not \"{NAMESPACE}\", so it is not a signature of a ledger head"
    )]
    WrongNamespace {
        /// The signature's namespace.
        found: String,
    },
    /// The signature does not verify over the message: the head differs from the one signed,
    /// or the signature was altered.
    #[error(
        "the signature by {fingerprint} does not match the ledger head: the head is not the one that was signed, or the signature was altered"
    )]
    BadSignature {
        /// The fingerprint of the key the signature names.
        fingerprint: String,
    },
    /// The signature was made with an SSH certificate.
    #[error(
        "the signature was made with an SSH certificate (key ID {key_id:?}, issued by the CA {ca_fingerprint}); dossier checks only plain keys listed in the allowed signers file, not certificates or cert-authority lines"
    )]
    Certificate {
        /// The certificate's key ID.
        key_id: String,
        /// The fingerprint of the CA that signed the certificate.
        ca_fingerprint: String,
    },
    /// No line of the allowed signers file holds the key.
    #[error(
        "the key {fingerprint} that signed is not in the allowed signers file `{file}`{}",
        ca_note(cert_authority_lines)
    )]
    KeyNotInFile {
        /// The signing key's fingerprint.
        fingerprint: String,
        /// The allowed signers file.
        file: String,
        /// Lines marked `cert-authority`, which are not supported and so never match.
        cert_authority_lines: Vec<usize>,
    },
    /// The key is listed, but only for other namespaces.
    #[error(
        "the key {fingerprint} is in `{file}` line {line}, but that line does not allow the namespace \"{NAMESPACE}\" (namespaces=\"{namespaces}\")"
    )]
    NamespaceNotAllowed {
        /// The signing key's fingerprint.
        fingerprint: String,
        /// The allowed signers file.
        file: String,
        /// The line that holds the key.
        line: usize,
        /// The line's namespaces pattern list.
        namespaces: String,
    },
    /// The key is listed, but is not valid yet at the time given.
    #[error(
        "the key {fingerprint} is in `{file}` line {line}, but is valid only from {valid_after}, and the signature is dated {at}"
    )]
    NotYetValid {
        /// The signing key's fingerprint.
        fingerprint: String,
        /// The allowed signers file.
        file: String,
        /// The line that holds the key.
        line: usize,
        /// The line's valid-after time (RFC 3339, UTC).
        valid_after: String,
        /// The time judged at (RFC 3339, UTC).
        at: String,
    },
    /// The key is listed, but had expired by the time given.
    #[error(
        "the key {fingerprint} is in `{file}` line {line}, but was valid only until {valid_before}, and the signature is dated {at}"
    )]
    Expired {
        /// The signing key's fingerprint.
        fingerprint: String,
        /// The allowed signers file.
        file: String,
        /// The line that holds the key.
        line: usize,
        /// The line's valid-before time (RFC 3339, UTC).
        valid_before: String,
        /// The time judged at (RFC 3339, UTC).
        at: String,
    },
    /// A line of the allowed signers file is malformed.
    #[error("{file}:{line}:{column}: {expected}")]
    Parse {
        /// The allowed signers file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// 1-based column, in characters.
        column: usize,
        /// What was expected there.
        expected: String,
    },
}

/// The tail of [`SigError::KeyNotInFile`]'s message when the file has cert-authority lines.
fn ca_note(lines: &[usize]) -> String {
    match lines {
        [] => String::new(),
        [line] => format!(
            " (line {line} is a cert-authority line; dossier does not support certificates, so \
             such lines never match)"
        ),
        _ => {
            let list: Vec<String> = lines.iter().map(usize::to_string).collect();
            format!(
                " (lines {} are cert-authority lines; dossier does not support certificates, so \
                 such lines never match)",
                list.join(", ")
            )
        }
    }
}

/// Signs `message` (the head hash's ASCII bytes) with the OpenSSH private key at `key`, as
/// `ssh-keygen -Y sign -f KEY -n dossier-ledger` does: if `key` names a `.pub` file, the
/// private key is the file next to it without `.pub` (and must be its pair).
///
/// Returns the armored SSHSIG (ending in `"\n"`), the signer's public key in OpenSSH form (the
/// `.pub` file's when one was given, so with its comment) and its SHA256 fingerprint.
///
/// # Errors
/// The key cannot be read, is not an unencrypted OpenSSH private key of a supported type, or
/// does not match the `.pub` given.
pub fn sign(key: &Path, message: &[u8]) -> Result<Signed, SigError> {
    let (private_path, public_path) = match key.to_str().and_then(|s| s.strip_suffix(".pub")) {
        Some(stem) if !stem.is_empty() => (PathBuf::from(stem), Some(key.to_path_buf())),
        _ => (key.to_path_buf(), None),
    };
    let private = read_private_key(&private_path)?;
    let public = match &public_path {
        Some(path) => {
            let public = read_public_key(path)?;
            if public.key_data() != private.public_key().key_data() {
                return Err(SigError::KeyMismatch {
                    public: path.clone(),
                    private: private_path,
                });
            }
            public
        }
        None => private.public_key().clone(),
    };
    if private.is_encrypted() {
        return Err(SigError::Encrypted { path: private_path });
    }
    if !can_sign(private.public_key().key_data()) {
        return Err(SigError::UnsupportedAlgorithm {
            algorithm: private.algorithm().as_str().to_owned(),
        });
    }
    let signature = private
        .sign(NAMESPACE, HASH_ALG, message)
        .map_err(|e| match e {
            ssh_key::Error::AlgorithmUnsupported { algorithm } => SigError::UnsupportedAlgorithm {
                algorithm: algorithm.as_str().to_owned(),
            },
            ssh_key::Error::Encrypted => SigError::Encrypted {
                path: private_path.clone(),
            },
            other => SigError::Sign {
                path: private_path.clone(),
                detail: other.to_string(),
            },
        })?;
    let encoding_failed = |e: ssh_key::Error| SigError::Sign {
        path: private_path.clone(),
        detail: e.to_string(),
    };
    let armored = signature.to_pem(LineEnding::LF).map_err(encoding_failed)?;
    let public_key = public.to_openssh().map_err(encoding_failed)?;
    Ok(Signed {
        armored,
        public_key,
        fingerprint: fingerprint(public.key_data()),
    })
}

/// Verifies `armored` over `message` in [`NAMESPACE`] and finds its signer in `signers`, as
/// `ssh-keygen -Y verify` with the signer's identity left open (`-Y find-principals`) does:
/// the signature must be well formed, be made in the namespace `dossier-ledger`, verify over
/// `message` with the key it carries, and that key must be on a (non-cert-authority) line
/// that allows the namespace and is valid at `at` (seconds since the epoch, the time of the
/// ledger entry). The first such line names the signer.
///
/// # Errors
/// One [`SigError`] saying why the signature is not accepted: [`SigError::Malformed`],
/// [`SigError::WrongNamespace`], [`SigError::BadSignature`], [`SigError::Certificate`],
/// [`SigError::UnsupportedAlgorithm`], [`SigError::KeyNotInFile`],
/// [`SigError::NamespaceNotAllowed`], [`SigError::NotYetValid`] or [`SigError::Expired`].
pub fn verify(
    armored: &str,
    message: &[u8],
    signers: &AllowedSigners,
    at: i64,
) -> Result<Signer, SigError> {
    let signature = check_signature(armored, message)?;
    signers.find(signature.public_key(), at)
}

/// Checks `armored` over `message` in [`NAMESPACE`] against the public key the signature
/// itself carries, without an allowed signers file, and returns that key's fingerprint
/// (`SHA256:...`), so that the caller can say "signed by SHA256:..., not checked against
/// allowed signers". This proves only that the holder of that key signed `message`, not who
/// the holder is.
///
/// # Errors
/// [`SigError::Malformed`], [`SigError::WrongNamespace`], [`SigError::BadSignature`],
/// [`SigError::Certificate`] or [`SigError::UnsupportedAlgorithm`].
pub fn verify_self(armored: &str, message: &[u8]) -> Result<String, SigError> {
    let signature = check_signature(armored, message)?;
    Ok(fingerprint(signature.public_key()))
}

/// Parses `armored` and checks it cryptographically over `message` with the key it carries.
fn check_signature(armored: &str, message: &[u8]) -> Result<SshSig, SigError> {
    // `ssh-keygen` writes the armor with a final newline; tolerate surrounding whitespace
    // (a stored copy may have lost or gained some) but nothing else around it.
    let text = format!("{}\n", armored.trim());
    let signature = SshSig::from_pem(&text).map_err(|e| SigError::Malformed {
        detail: e.to_string(),
    })?;
    if signature.version() != SshSig::VERSION {
        // `ssh-keygen` also takes version 0, which does not exist; the version is outside
        // the signed data, so refusing it keeps a changed byte from passing unnoticed.
        return Err(SigError::Malformed {
            detail: format!(
                "its SSHSIG version is {}, and only version {} exists",
                signature.version(),
                SshSig::VERSION
            ),
        });
    }
    let key = signature.public_key();
    if let Some(cert) = key.certificate() {
        return Err(SigError::Certificate {
            key_id: cert.key_id().to_owned(),
            ca_fingerprint: fingerprint(cert.signature_key()),
        });
    }
    if signature.namespace() != NAMESPACE {
        return Err(SigError::WrongNamespace {
            found: signature.namespace().to_owned(),
        });
    }
    if !can_verify(key) {
        return Err(SigError::UnsupportedAlgorithm {
            algorithm: key.algorithm().as_str().to_owned(),
        });
    }
    if let Algorithm::Rsa { hash: None } = signature.algorithm() {
        // `ssh-keygen` refuses SHA-1 RSA signatures in SSHSIG, and so does this module.
        return Err(SigError::UnsupportedAlgorithm {
            algorithm: "ssh-rsa (RSA with SHA-1)".to_owned(),
        });
    }
    let public = PublicKey::from(key.clone());
    public
        .verify(NAMESPACE, message, &signature)
        .map_err(|e| match e {
            ssh_key::Error::Namespace => SigError::WrongNamespace {
                found: signature.namespace().to_owned(),
            },
            _ => SigError::BadSignature {
                fingerprint: fingerprint(key),
            },
        })?;
    Ok(signature)
}

/// `SHA256:...` of a public key, as `ssh-keygen -l` prints it.
fn fingerprint(key: &KeyData) -> String {
    key.fingerprint(HashAlg::Sha256).to_string()
}

/// Whether this module (with the `ssh-key` features it enables) signs with keys like `key`.
fn can_sign(key: &KeyData) -> bool {
    match key {
        KeyData::Ed25519(_) | KeyData::Rsa(_) => true,
        KeyData::Ecdsa(k) => k.curve() == EcdsaCurve::NistP256,
        _ => false,
    }
}

/// Whether this module verifies signatures by keys like `key`.
fn can_verify(key: &KeyData) -> bool {
    can_sign(key) || matches!(key, KeyData::SkEd25519(_) | KeyData::SkEcdsaSha2NistP256(_))
}

/// Reads an OpenSSH private key file, telling the usual wrong files apart.
fn read_private_key(path: &Path) -> Result<PrivateKey, SigError> {
    let bytes = std::fs::read(path).map_err(|source| SigError::ReadKey {
        path: path.to_path_buf(),
        source,
    })?;
    let not_private = |detail: &str| SigError::NotAPrivateKey {
        path: path.to_path_buf(),
        detail: detail.to_owned(),
    };
    let Ok(text) = std::str::from_utf8(&bytes) else {
        return Err(not_private("it is not text"));
    };
    let start = text.trim_start();
    const LEGACY: [&str; 5] = [
        "-----BEGIN RSA PRIVATE KEY-----",
        "-----BEGIN EC PRIVATE KEY-----",
        "-----BEGIN DSA PRIVATE KEY-----",
        "-----BEGIN PRIVATE KEY-----",
        "-----BEGIN ENCRYPTED PRIVATE KEY-----",
    ];
    if LEGACY.iter().any(|label| start.starts_with(label)) {
        return Err(SigError::LegacyKeyFormat {
            path: path.to_path_buf(),
        });
    }
    if start.starts_with("PuTTY-User-Key-File") {
        return Err(not_private(
            "it is a PuTTY key; export it in the OpenSSH format with puttygen",
        ));
    }
    if PublicKey::from_openssh(start.lines().next().unwrap_or_default()).is_ok() {
        return Err(not_private("it holds a public key, not a private one"));
    }
    if !start.starts_with("-----BEGIN OPENSSH PRIVATE KEY-----") {
        return Err(not_private(
            "it has no `-----BEGIN OPENSSH PRIVATE KEY-----` line",
        ));
    }
    PrivateKey::from_openssh(start).map_err(|e| not_private(&e.to_string()))
}

/// Reads an OpenSSH public key file (one line, `TYPE BASE64 [COMMENT]`).
fn read_public_key(path: &Path) -> Result<PublicKey, SigError> {
    let text = std::fs::read_to_string(path).map_err(|source| SigError::ReadKey {
        path: path.to_path_buf(),
        source,
    })?;
    let line = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or_default();
    parse_public_key(line).map_err(|detail| SigError::NotAPublicKey {
        path: path.to_path_buf(),
        detail,
    })
}

/// Parses `TYPE BASE64 [COMMENT]`, with any run of spaces or tabs between the fields.
fn parse_public_key(text: &str) -> Result<PublicKey, String> {
    let text = text.trim();
    let (kind, rest) = split_word(text);
    let (base64, comment) = split_word(rest);
    if kind.is_empty() || base64.is_empty() {
        return Err("expected a key type and its base64 data".to_owned());
    }
    let normalized = if comment.is_empty() {
        format!("{kind} {base64}")
    } else {
        format!("{kind} {base64} {comment}")
    };
    let key = PublicKey::from_openssh(&normalized).map_err(|e| e.to_string())?;
    if key.key_data().is_certificate() {
        return Err("it is a certificate, not a plain key".to_owned());
    }
    Ok(key)
}

/// Splits off the first word (up to a space or tab); the rest has its leading blanks removed.
fn split_word(text: &str) -> (&str, &str) {
    match text.split_once([' ', '\t']) {
        Some((word, rest)) => (word, rest.trim_start_matches([' ', '\t'])),
        None => (text, ""),
    }
}

impl AllowedSigners {
    /// Parses the text of an allowed_signers file named `file` (used in messages).
    /// Times without `Z` are read in this machine's local time zone, as `ssh-keygen` does.
    ///
    /// # Errors
    /// [`SigError::Parse`] for the first bad line: `FILE:LINE:COL: <what was expected>`.
    pub fn parse(text: &str, file: &str) -> Result<Self, SigError> {
        Self::parse_in(text, file, &TimeZone::system())
    }

    /// [`AllowedSigners::parse`], reading times without `Z` in the time zone `tz`.
    pub fn parse_in(text: &str, file: &str, tz: &TimeZone) -> Result<Self, SigError> {
        let mut entries = Vec::new();
        for (index, line) in text.lines().enumerate() {
            let parser = LineParser {
                file,
                number: index + 1,
                line,
                pos: 0,
                tz,
            };
            if let Some(entry) = parser.parse()? {
                entries.push(entry);
            }
        }
        Ok(Self {
            file: file.to_owned(),
            entries,
        })
    }

    /// The number of keys listed (lines other than blank lines and comments).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the file lists no key.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The first line that accepts `key` for [`NAMESPACE`] at `at`, or why none does.
    fn find(&self, key: &KeyData, at: i64) -> Result<Signer, SigError> {
        let fingerprint = fingerprint(key);
        let mut refusal = None;
        let mut cert_authority_lines = Vec::new();
        for entry in &self.entries {
            if entry.cert_authority {
                cert_authority_lines.push(entry.line);
                continue;
            }
            if entry.key != *key {
                continue;
            }
            if let Some(namespaces) = &entry.namespaces
                && !pattern_list_matches(NAMESPACE, namespaces.split(','))
            {
                refusal.get_or_insert(SigError::NamespaceNotAllowed {
                    fingerprint: fingerprint.clone(),
                    file: self.file.clone(),
                    line: entry.line,
                    namespaces: namespaces.clone(),
                });
                continue;
            }
            if let Some(after) = entry.valid_after
                && at < after
            {
                refusal.get_or_insert(SigError::NotYetValid {
                    fingerprint: fingerprint.clone(),
                    file: self.file.clone(),
                    line: entry.line,
                    valid_after: rfc3339(after),
                    at: rfc3339(at),
                });
                continue;
            }
            if let Some(before) = entry.valid_before
                && at > before
            {
                refusal.get_or_insert(SigError::Expired {
                    fingerprint: fingerprint.clone(),
                    file: self.file.clone(),
                    line: entry.line,
                    valid_before: rfc3339(before),
                    at: rfc3339(at),
                });
                continue;
            }
            return Ok(Signer {
                principals: entry.principals.clone(),
                fingerprint,
                algorithm: key.algorithm().as_str().to_owned(),
            });
        }
        Err(refusal.unwrap_or(SigError::KeyNotInFile {
            fingerprint,
            file: self.file.clone(),
            cert_authority_lines,
        }))
    }
}

/// Seconds since the epoch as RFC 3339 in UTC, for messages.
fn rfc3339(seconds: i64) -> String {
    match Timestamp::from_second(seconds) {
        Ok(t) => t.to_string(),
        Err(_) => format!("{seconds} s since the epoch"),
    }
}

/// The options of an allowed_signers line.
#[derive(Default)]
struct Options {
    cert_authority: bool,
    namespaces: Option<String>,
    valid_after: Option<i64>,
    valid_before: Option<i64>,
}

/// The parser of one line of an allowed_signers file.
struct LineParser<'a> {
    file: &'a str,
    /// 1-based line number.
    number: usize,
    line: &'a str,
    /// Byte offset of the next character.
    pos: usize,
    /// The time zone of times without `Z`.
    tz: &'a TimeZone,
}

impl LineParser<'_> {
    /// The error "FILE:LINE:COL: expected" at byte offset `at`.
    fn error(&self, at: usize, expected: impl Into<String>) -> SigError {
        let column = self.line.get(..at).map_or(at, |s| s.chars().count()) + 1;
        SigError::Parse {
            file: self.file.to_owned(),
            line: self.number,
            column,
            expected: expected.into(),
        }
    }

    fn rest(&self) -> &str {
        self.line.get(self.pos..).unwrap_or_default()
    }

    fn peek(&self) -> Option<char> {
        self.rest().chars().next()
    }

    fn skip_blanks(&mut self) {
        let rest = self.rest();
        self.pos += rest.len() - rest.trim_start_matches([' ', '\t', '\r']).len();
    }

    /// Parses the line: `None` for a blank line or a comment.
    fn parse(mut self) -> Result<Option<Entry>, SigError> {
        self.skip_blanks();
        if matches!(self.peek(), None | Some('#')) {
            return Ok(None);
        }
        let principals = self.principals()?;
        self.skip_blanks();
        if self.peek().is_none() {
            return Err(self.error(
                self.pos,
                "expected options or a public key after the principals",
            ));
        }
        let mut options = Options::default();
        // As OpenSSH does: what follows is the key, unless it does not read as one, in which
        // case it is options and then the key.
        let key_at = self.pos;
        let key = match parse_public_key(self.rest()) {
            Ok(key) => key,
            Err(_) => {
                let (word, _) = split_word(self.rest());
                if is_key_type(word) {
                    return Err(self.key_error(key_at));
                }
                self.options(&mut options)?;
                self.skip_blanks();
                let key_at = self.pos;
                if self.peek().is_none() {
                    return Err(self.error(key_at, "expected a public key after the options"));
                }
                parse_public_key(self.rest()).map_err(|_| self.key_error(key_at))?
            }
        };
        Ok(Some(Entry {
            line: self.number,
            principals,
            cert_authority: options.cert_authority,
            namespaces: options.namespaces,
            valid_after: options.valid_after,
            valid_before: options.valid_before,
            key: key.key_data().clone(),
        }))
    }

    /// The error for text at `at` that is not a public key.
    fn key_error(&self, at: usize) -> SigError {
        let text = self.line.get(at..).unwrap_or_default();
        let detail = match parse_public_key(text) {
            Err(detail) => detail,
            Ok(_) => String::new(),
        };
        self.error(
            at,
            format!(
                "expected a public key, such as `ssh-ed25519 AAAA...` (key type, base64 data, \
                 optional comment), but it does not read as one: {detail}"
            ),
        )
    }

    /// The principals field: a word, or a double-quoted string, split at commas.
    fn principals(&mut self) -> Result<Vec<String>, SigError> {
        let start = self.pos;
        let mut text = String::new();
        let mut quote_at = None;
        for (offset, c) in self.rest().char_indices() {
            let at = self.pos + offset;
            match (quote_at, c) {
                (None, '"') => quote_at = Some(at),
                (Some(_), '"') => {
                    self.pos = at + 1;
                    if !matches!(self.peek(), None | Some(' ' | '\t' | '\r')) {
                        return Err(
                            self.error(self.pos, "expected a space after the quoted principals")
                        );
                    }
                    return self.split_principals(start, &text);
                }
                (None, ' ' | '\t' | '\r') => {
                    self.pos = at;
                    return self.split_principals(start, &text);
                }
                _ => text.push(c),
            }
        }
        if let Some(at) = quote_at {
            return Err(self.error(at, "expected a closing '\"' for this quote"));
        }
        self.pos = self.line.len();
        self.split_principals(start, &text)
    }

    fn split_principals(&self, start: usize, text: &str) -> Result<Vec<String>, SigError> {
        let principals: Vec<String> = text
            .split(',')
            .filter(|p| !p.is_empty())
            .map(str::to_owned)
            .collect();
        if principals.is_empty() {
            return Err(self.error(start, "expected at least one principal"));
        }
        Ok(principals)
    }

    /// Options: `opt[,opt...]`, up to the first blank outside double quotes.
    fn options(&mut self, entry: &mut Options) -> Result<(), SigError> {
        let end = self.options_end()?;
        let mut valid_before_at = 0;
        loop {
            let rest = self.line.get(self.pos..end).unwrap_or_default();
            let at = self.pos;
            if let Some(len) = keyword(rest, "cert-authority") {
                self.pos += len;
                entry.cert_authority = true;
            } else if let Some(len) = keyword(rest, "namespaces=") {
                if entry.namespaces.is_some() {
                    return Err(self.error(at, "expected at most one namespaces option"));
                }
                self.pos += len;
                entry.namespaces = Some(self.quoted("namespaces")?);
            } else if let Some(len) = keyword(rest, "valid-after=") {
                if entry.valid_after.is_some() {
                    return Err(self.error(at, "expected at most one valid-after option"));
                }
                self.pos += len;
                entry.valid_after = Some(self.time("valid-after")?);
            } else if let Some(len) = keyword(rest, "valid-before=") {
                if entry.valid_before.is_some() {
                    return Err(self.error(at, "expected at most one valid-before option"));
                }
                self.pos += len;
                valid_before_at = self.pos;
                entry.valid_before = Some(self.time("valid-before")?);
            } else {
                return Err(self.error(
                    at,
                    "expected an option (cert-authority, namespaces=\"...\", \
                     valid-after=\"...\" or valid-before=\"...\") or a public key",
                ));
            }
            if self.pos >= end {
                break;
            }
            if self.peek() != Some(',') {
                return Err(self.error(self.pos, "expected ',' or a space after the option"));
            }
            self.pos += 1;
            if self.pos >= end {
                return Err(self.error(self.pos, "expected another option after ','"));
            }
        }
        if let (Some(after), Some(before)) = (entry.valid_after, entry.valid_before)
            && before <= after
        {
            return Err(self.error(
                valid_before_at,
                "expected a valid-before time later than the valid-after time",
            ));
        }
        Ok(())
    }

    /// Where the options end: the first space or tab outside double quotes.
    fn options_end(&self) -> Result<usize, SigError> {
        let mut quote_at = None;
        let mut escaped = false;
        for (offset, c) in self.rest().char_indices() {
            let at = self.pos + offset;
            match (quote_at, c) {
                (Some(_), _) if escaped => escaped = false,
                (Some(_), '\\') => escaped = true,
                (Some(_), '"') => quote_at = None,
                (None, '"') => quote_at = Some(at),
                (None, ' ' | '\t') => return Ok(at),
                _ => {}
            }
        }
        match quote_at {
            Some(at) => Err(self.error(at, "expected a closing '\"' for this quote")),
            None => Ok(self.line.len()),
        }
    }

    /// A double-quoted option value; `\"` stands for a quote.
    fn quoted(&mut self, option: &str) -> Result<String, SigError> {
        if self.peek() != Some('"') {
            return Err(self.error(
                self.pos,
                format!("expected a '\"' to open the value of {option}"),
            ));
        }
        let open = self.pos;
        let mut value = String::new();
        let mut chars = self.rest().char_indices().skip(1).peekable();
        while let Some((offset, c)) = chars.next() {
            match c {
                '\\' if chars.peek().is_some_and(|&(_, next)| next == '"') => {
                    value.push('"');
                    chars.next();
                }
                '"' => {
                    self.pos += offset + 1;
                    return Ok(value);
                }
                _ => value.push(c),
            }
        }
        Err(self.error(open, "expected a closing '\"' for this quote"))
    }

    /// A quoted time value, as seconds since the epoch.
    fn time(&mut self, option: &str) -> Result<i64, SigError> {
        let at = self.pos + 1;
        let value = self.quoted(option)?;
        parse_time(&value, self.tz).ok_or_else(|| {
            self.error(
                at,
                format!(
                    "expected the {option} time as YYYYMMDD, YYYYMMDDHHMM or YYYYMMDDHHMMSS, \
                     ending in Z for UTC (without it, in local time), not \"{value}\""
                ),
            )
        })
    }
}

/// If `text` starts with `keyword` (ASCII case-insensitively), its length.
fn keyword(text: &str, keyword: &str) -> Option<usize> {
    let head = text.get(..keyword.len())?;
    head.eq_ignore_ascii_case(keyword).then_some(keyword.len())
}

/// Whether `word` names a key type (so a line's field is a key, not options).
fn is_key_type(word: &str) -> bool {
    word.ends_with("-cert-v01@openssh.com")
        || matches!(Algorithm::new(word), Ok(algorithm) if !matches!(algorithm, Algorithm::Other(_)))
}

/// Parses OpenSSH's absolute time, `YYYYMMDD[HHMM[SS]]` with an optional `Z` or `UTC` suffix
/// for UTC (otherwise the time is in `tz`), as seconds since the epoch. `None` if malformed,
/// not a real date or time, or not after the epoch (OpenSSH takes 0 as "unset").
pub fn parse_time(value: &str, tz: &TimeZone) -> Option<i64> {
    let (digits, utc) = if let Some(d) = value.strip_suffix(['Z', 'z']).filter(|d| !d.is_empty()) {
        (d, true)
    } else if let Some(d) = value
        .get(value.len().checked_sub(3)?..)
        .filter(|suffix| suffix.eq_ignore_ascii_case("UTC"))
        .and_then(|_| value.get(..value.len() - 3))
        .filter(|d| !d.is_empty())
    {
        (d, true)
    } else {
        (value, false)
    };
    if !matches!(digits.len(), 8 | 12 | 14) || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let field = |range: std::ops::Range<usize>| -> Option<i16> { digits.get(range)?.parse().ok() };
    let year = field(0..4)?;
    let month = i8::try_from(field(4..6)?).ok()?;
    let day = i8::try_from(field(6..8)?).ok()?;
    let (hour, minute, second) = match digits.len() {
        8 => (0, 0, 0),
        12 => (field(8..10)?, field(10..12)?, 0),
        _ => (field(8..10)?, field(10..12)?, field(12..14)?),
    };
    let civil = DateTime::new(
        year,
        month,
        day,
        i8::try_from(hour).ok()?,
        i8::try_from(minute).ok()?,
        i8::try_from(second).ok()?,
        0,
    )
    .ok()?;
    let zone = if utc { &TimeZone::UTC } else { tz };
    let seconds = zone
        .to_ambiguous_timestamp(civil)
        .compatible()
        .ok()?
        .as_second();
    (seconds > 0).then_some(seconds)
}

/// OpenSSH's `match_pattern_list`: whether `s` matches some pattern of the list and no
/// negated one (`!pattern`). Patterns use `*` (any run) and `?` (any one character).
pub fn pattern_list_matches<'a>(s: &str, patterns: impl IntoIterator<Item = &'a str>) -> bool {
    let mut positive = false;
    for pattern in patterns {
        match pattern.strip_prefix('!') {
            Some(negated) if pattern_matches(s, negated) => return false,
            Some(_) => {}
            None => positive |= pattern_matches(s, pattern),
        }
    }
    positive
}

/// Whether `s` matches the wildcard `pattern` (`*` any run of characters, `?` any one).
pub fn pattern_matches(s: &str, pattern: &str) -> bool {
    let s: Vec<char> = s.chars().collect();
    let p: Vec<char> = pattern.chars().collect();
    let (mut si, mut pi) = (0, 0);
    // Where the last `*` was in the pattern, and the position in `s` it matched up to.
    let mut star: Option<(usize, usize)> = None;
    while si < s.len() {
        match p.get(pi) {
            Some('*') => {
                star = Some((pi, si));
                pi += 1;
            }
            Some(&c) if c == '?' || c == s[si] => {
                si += 1;
                pi += 1;
            }
            _ => match star {
                Some((star_pi, star_si)) => {
                    pi = star_pi + 1;
                    si = star_si + 1;
                    star = Some((star_pi, star_si + 1));
                }
                None => return false,
            },
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}
