//! RFC 3161 time-stamping ([`dossier::ledger::tsa`]) against a real TSA: `openssl ts -reply`
//! behind a local HTTP server ([`super::tsa_server`]), its tokens checked by
//! `openssl ts -verify` too.

use std::time::{SystemTime, UNIX_EPOCH};

use super::tsa_server::{Chain, KeyKind, Options, POLICY, TSA_EXTENSIONS, TestTsa};
use dossier::ledger::tsa::{self as ts, TokenInfo, Trust, TsaError};
use sha2::{Digest, Sha256};

fn head(label: &str) -> [u8; 32] {
    Sha256::digest(label.as_bytes()).into()
}

fn now() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock")
        .as_secs() as i64
}

/// request + post + accept_reply against `tsa`.
fn stamp(tsa: &TestTsa, imprint: &[u8; 32]) -> (Vec<u8>, TokenInfo) {
    let (req, nonce) = ts::request(imprint).expect("request");
    let reply = ts::post(&tsa.url, &req).expect("post");
    ts::accept_reply(&reply, imprint, nonce).expect("accept_reply")
}

fn read(path: &std::path::Path) -> Vec<u8> {
    std::fs::read(path).expect("read file")
}

fn round_trip(key: KeyKind) {
    let tsa = TestTsa::start(Options::with_key(key));
    let imprint = head(&format!("round trip {key:?}"));
    let before = now();
    let (token, info) = stamp(&tsa, &imprint);
    let after = now();
    assert_eq!(tsa.requests(), 1);

    assert!(
        (before - 1..=after + 1).contains(&info.gen_time_unix),
        "{info:?}"
    );
    assert!(
        info.gen_time.ends_with('Z') && info.gen_time.contains('T'),
        "{info:?}"
    );
    assert_eq!(info.policy, POLICY);
    assert_eq!(info.tsa, "O=dossier tests,CN=Test TSA");
    assert_eq!(
        info.serial, "02",
        "openssl ts -reply increments the serial file (01) before use"
    );

    let ca = read(&tsa.ca_pem);
    let (verified, trust) = ts::verify_token(&token, &imprint, Some(&ca)).expect("verify_token");
    assert_eq!(trust, Trust::Trusted);
    assert_eq!(verified, info);
    let (_, trust) = ts::verify_token(&token, &imprint, None).expect("verify_token, no CA");
    assert_eq!(trust, Trust::Unchecked);

    // OpenSSL agrees, and its check can fail.
    let (ok, out) = tsa.openssl_verify(&token, &imprint, &tsa.ca_pem);
    assert!(ok, "openssl ts -verify refused our token: {out}");
    let (ok, _) = tsa.openssl_verify(&token, &head("another"), &tsa.ca_pem);
    assert!(!ok, "openssl ts -verify accepted a token for another hash");

    // A second stamp gets the next serial and its own nonce.
    let (token2, info2) = stamp(&tsa, &imprint);
    assert_ne!(token, token2);
    assert_eq!(info2.serial, "03");
}

#[test]
fn rsa_round_trip_verifies_here_and_with_openssl() {
    round_trip(KeyKind::Rsa);
}

#[test]
fn ecdsa_p256_round_trip_verifies_here_and_with_openssl() {
    round_trip(KeyKind::EcP256);
}

#[test]
fn ecdsa_p384_round_trip_verifies_here_and_with_openssl() {
    round_trip(KeyKind::EcP384);
}

/// The first offset of `needle` in `hay`.
fn find(hay: &[u8], needle: &[u8]) -> usize {
    hay.windows(needle.len())
        .position(|w| w == needle)
        .expect("needle in token")
}

/// The DER of a PEM certificate file.
fn cert_der(tsa: &TestTsa, pem: &std::path::Path) -> Vec<u8> {
    let out = tsa.path("cert-der.der");
    super::tsa_server::openssl(
        tsa.dir.path(),
        &[
            "x509",
            "-in",
            pem.to_str().expect("utf-8"),
            "-outform",
            "DER",
            "-out",
            out.to_str().expect("utf-8"),
        ],
    );
    read(&out)
}

fn flipped(token: &[u8], at: usize) -> Vec<u8> {
    let mut t = token.to_vec();
    t[at] ^= 0x01;
    t
}

#[test]
fn a_changed_byte_is_rejected_where_it_is_changed() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("changed byte");
    let (token, _) = stamp(&tsa, &imprint);
    let ca = read(&tsa.ca_pem);
    let verify = |t: &[u8]| ts::verify_token(t, &imprint, Some(&ca));
    assert!(verify(&token).is_ok());

    // Inside the TSTInfo: the imprint (the token then covers another hash) ...
    let at = find(&token, &imprint) + 5;
    match verify(&flipped(&token, at)) {
        Err(TsaError::CoversAnotherHash { expected, found }) => {
            assert_eq!(expected, hex::encode(imprint));
            assert_ne!(found, expected);
        }
        other => panic!("imprint changed: {other:?}"),
    }
    // ... the genTime's seconds (still a valid time: the message digest no longer matches) ...
    let gen_time = find(&token, &[0x18, 0x0f]);
    let at = gen_time + 2 + 13;
    assert!(token[at].is_ascii_digit());
    match verify(&flipped(&token, at)) {
        Err(TsaError::BadSignature(m)) => assert!(m.contains("message-digest"), "{m}"),
        other => panic!("genTime changed: {other:?}"),
    }
    // ... the policy OID 1.2.3.4.1.
    let at = find(&token, &[0x06, 0x04, 0x2a, 0x03, 0x04, 0x01]) + 5;
    match verify(&flipped(&token, at)) {
        Err(TsaError::BadSignature(m)) => assert!(m.contains("message-digest"), "{m}"),
        other => panic!("policy changed: {other:?}"),
    }
    // The message-digest attribute itself.
    let tst_digest: Vec<u8> = {
        // The TSTInfo is the OCTET STRING right after the id-ct-TSTInfo [0] wrapper: find it
        // by its SEQUENCE header and check the digest is in the signed attributes.
        let oid = [
            0x06, 0x0b, 0x2a, 0x86, 0x48, 0x86, 0xf7, 0x0d, 0x01, 0x09, 0x10, 0x01, 0x04,
        ];
        let o = find(&token[..gen_time], &oid) + oid.len();
        // [0] len(2 bytes: 81 xx) OCTET STRING len(81 xx) TSTInfo
        assert_eq!(token[o], 0xa0);
        let (hl, len) = if token[o + 3] == 0x04 && token[o + 4] == 0x81 {
            (o + 6, usize::from(token[o + 5]))
        } else {
            panic!("unexpected TSTInfo wrapping at {o}")
        };
        Sha256::digest(&token[hl..hl + len]).to_vec()
    };
    let at = find(&token, &tst_digest) + 7;
    match verify(&flipped(&token, at)) {
        Err(TsaError::BadSignature(m)) => assert!(m.contains("message-digest"), "{m}"),
        other => panic!("message-digest attribute changed: {other:?}"),
    }
    // Inside the signature (the token's last bytes), first and last byte.
    for at in [token.len() - 1, token.len() - 200] {
        match verify(&flipped(&token, at)) {
            Err(TsaError::BadSignature(m)) => assert!(m.contains("does not verify"), "{m}"),
            other => panic!("signature changed at {at}: {other:?}"),
        }
    }
    // Inside the TSA certificate it carries: its key and its own signature.
    let cert = cert_der(&tsa, &tsa.tsa_pem);
    let c = find(&token, &cert);
    for at in [c + cert.len() / 2, c + cert.len() - 1] {
        match verify(&flipped(&token, at)) {
            Err(TsaError::BadSignature(m)) => {
                assert!(m.contains("signing-certificate"), "{m}")
            }
            Err(TsaError::Malformed { .. }) => {}
            other => panic!("certificate changed at {at}: {other:?}"),
        }
    }
}

/// Every single-bit change anywhere in a token is rejected, with and without a CA.
fn every_flip_rejected(key: KeyKind) {
    let tsa = TestTsa::start(Options::with_key(key));
    let imprint = head("every flip");
    let (token, _) = stamp(&tsa, &imprint);
    let ca = read(&tsa.ca_pem);
    let mut accepted = vec![];
    for at in 0..token.len() {
        let t = flipped(&token, at);
        if ts::verify_token(&t, &imprint, Some(&ca)).is_ok()
            || ts::verify_token(&t, &imprint, None).is_ok()
        {
            accepted.push(at);
        }
    }
    assert!(
        accepted.is_empty(),
        "{key:?}: a token changed at {accepted:?} was accepted"
    );
}

#[test]
fn every_single_bit_flip_is_rejected_rsa() {
    every_flip_rejected(KeyKind::Rsa);
}

#[test]
fn every_single_bit_flip_is_rejected_ecdsa() {
    every_flip_rejected(KeyKind::EcP256);
}

/// xorshift64*, enough to spread mutations.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn random_mutations_never_panic_and_are_rejected() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("fuzz");
    let (req, nonce) = ts::request(&imprint).expect("request");
    let reply = ts::post(&tsa.url, &req).expect("post");
    let (token, _) = ts::accept_reply(&reply, &imprint, nonce).expect("accept");
    let ca = read(&tsa.ca_pem);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for round in 0..1500 {
        let (base, is_reply) = if round % 3 == 0 {
            (&reply, true)
        } else {
            (&token, false)
        };
        let mut t = base.clone();
        match rng.below(4) {
            0 => {
                // 1-8 random bytes replaced.
                for _ in 0..=rng.below(8) {
                    let at = rng.below(t.len());
                    t[at] = rng.next() as u8;
                }
            }
            1 => t.truncate(rng.below(t.len())),
            2 => {
                // A byte inserted or removed.
                let at = rng.below(t.len());
                if rng.below(2) == 0 {
                    t.remove(at);
                } else {
                    t.insert(at, rng.next() as u8);
                }
            }
            _ => {
                // A length byte (one after a tag-looking byte) set to 0x80-0x84 or 0xff.
                let at = rng.below(t.len() - 1) + 1;
                t[at] = [0x80, 0x81, 0x82, 0x83, 0x84, 0xff][rng.below(6)];
            }
        }
        if t == *base {
            continue;
        }
        if is_reply {
            if let Ok((tok, _)) = ts::accept_reply(&t, &imprint, nonce) {
                // Only changes outside the token (e.g. a status text) may pass.
                assert_eq!(tok, token, "round {round}: a changed token was accepted");
            }
        } else {
            assert!(
                ts::verify_token(&t, &imprint, Some(&ca)).is_err(),
                "round {round}: a changed token was accepted"
            );
            assert!(ts::verify_token(&t, &imprint, None).is_err());
        }
    }
}

#[test]
fn a_token_for_another_hash_covers_another_hash() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("the real head");
    let other = head("another head");
    let (token, _) = stamp(&tsa, &imprint);
    let err = ts::verify_token(&token, &other, Some(&read(&tsa.ca_pem))).expect_err("another hash");
    let message = err.to_string();
    assert!(matches!(err, TsaError::CoversAnotherHash { .. }), "{err:?}");
    assert!(message.contains("covers another hash"), "{message}");
    assert!(message.contains(&hex::encode(imprint)), "{message}");
    assert!(message.contains(&hex::encode(other)), "{message}");

    // A reply for another hash is refused when it comes in.
    let (req, nonce) = ts::request(&imprint).expect("request");
    let reply = ts::post(&tsa.url, &req).expect("post");
    let err = ts::accept_reply(&reply, &other, nonce).expect_err("another hash");
    assert!(matches!(err, TsaError::CoversAnotherHash { .. }), "{err:?}");
}

#[test]
fn a_reply_to_another_request_has_another_nonce() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("nonce");
    let (req, nonce) = ts::request(&imprint).expect("request");
    let reply = ts::post(&tsa.url, &req).expect("post");
    let err = ts::accept_reply(&reply, &imprint, nonce ^ 1).expect_err("another nonce");
    assert!(matches!(err, TsaError::Nonce(_)), "{err:?}");
    assert!(
        err.to_string().contains(&format!("{:x}", nonce ^ 1)),
        "{err}"
    );
    assert!(ts::accept_reply(&reply, &imprint, nonce).is_ok());
}

#[test]
fn a_tsa_from_another_ca_is_not_trusted() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("other ca");
    let (token, _) = stamp(&tsa, &imprint);
    let err =
        ts::verify_token(&token, &imprint, Some(&read(&tsa.other_ca_pem))).expect_err("another CA");
    match &err {
        TsaError::Untrusted { subject, reason } => {
            assert_eq!(subject, "O=dossier tests,CN=Test TSA");
            assert!(
                reason.contains("O=dossier tests,CN=Test Root CA is not among"),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    let (ok, _) = tsa.openssl_verify(&token, &imprint, &tsa.other_ca_pem);
    assert!(!ok, "openssl trusted it too");

    // A second CA with the same name as the real one, but another key: the signature fails.
    let fake_dir = tempfile::tempdir().expect("tempdir");
    let (fake, _) =
        super::tsa_server::make_root(fake_dir.path(), "ca", "Test Root CA", KeyKind::Rsa);
    let err = ts::verify_token(&token, &imprint, Some(&read(&fake))).expect_err("fake CA");
    match &err {
        TsaError::Untrusted { reason, .. } => {
            assert!(reason.contains("does not verify with the key"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    // The real and the fake together: the real one is found.
    let mut both = read(&fake);
    both.extend(read(&tsa.ca_pem));
    assert_eq!(
        ts::verify_token(&token, &imprint, Some(&both))
            .expect("real CA")
            .1,
        Trust::Trusted
    );
}

#[test]
fn signer_certificates_must_be_for_time_stamping() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("eku");
    // openssl ts -reply refuses to sign with a certificate that is not for time-stamping, so
    // its TSTInfo is re-signed with openssl cms by such certificates. Their subject is the
    // TSA's (the TSTInfo names it).
    let base = "basicConstraints = critical,CA:FALSE\nkeyUsage = critical,digitalSignature\n";
    let cases = [
        ("good", TSA_EXTENSIONS.to_string(), ""),
        ("no-eku", base.to_string(), "has no extended key usage"),
        (
            "noncritical",
            format!("{base}extendedKeyUsage = timeStamping\n"),
            "not critical",
        ),
        (
            "codesigning",
            format!("{base}extendedKeyUsage = critical,codeSigning\n"),
            "lacks id-kp-timeStamping",
        ),
        (
            "two-purposes",
            format!("{base}extendedKeyUsage = critical,timeStamping,codeSigning\n"),
            "other extended key usages",
        ),
        (
            "encipher-only",
            "basicConstraints = critical,CA:FALSE\nkeyUsage = critical,keyEncipherment\n\
             extendedKeyUsage = critical,timeStamping\n"
                .to_string(),
            "neither digitalSignature nor nonRepudiation",
        ),
    ];
    let signers: Vec<_> = cases
        .iter()
        .map(|(name, ext, _)| tsa.make_signer(name, "Test TSA", ext))
        .collect();
    let other_name = tsa.make_signer("other-name", "Another TSA", TSA_EXTENSIONS);
    let (token, _) = stamp(&tsa, &imprint);
    let ca = read(&tsa.ca_pem);

    for ((name, _, expected), signer) in cases.iter().zip(&signers) {
        let token = tsa.resign(&token, signer, &[]);
        let (openssl_ok, out) =
            tsa.openssl_verify_with(&token, &imprint, &tsa.ca_pem, &signer.cert);
        if expected.is_empty() {
            // The control: re-signed by a proper TSA certificate, it verifies (here and with
            // openssl), so what fails below fails for the certificate alone.
            let (info, trust) = ts::verify_token(&token, &imprint, Some(&ca)).expect("control");
            assert_eq!(trust, Trust::Trusted);
            assert_eq!(info.tsa, "O=dossier tests,CN=Test TSA");
            assert!(openssl_ok, "openssl refused the control: {out}");
            continue;
        }
        assert!(!openssl_ok, "{name}: openssl accepted it");
        for ca in [Some(ca.as_slice()), None] {
            match ts::verify_token(&token, &imprint, ca) {
                Err(TsaError::SignerCertificate { subject, reason }) => {
                    assert_eq!(subject, "O=dossier tests,CN=Test TSA");
                    assert!(reason.contains(expected), "{name}: {reason}");
                }
                other => panic!("{name}: {other:?}"),
            }
        }
    }

    // A proper TSA certificate, but not of the TSA the TSTInfo names.
    let token = tsa.resign(&token, &other_name, &[]);
    match ts::verify_token(&token, &imprint, Some(&ca)) {
        Err(TsaError::SignerCertificate { subject, reason }) => {
            assert_eq!(subject, "O=dossier tests,CN=Another TSA");
            assert!(
                reason.contains("the TSA the token names (O=dossier tests,CN=Test TSA)"),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    let (ok, _) = tsa.openssl_verify_with(&token, &imprint, &tsa.ca_pem, &other_name.cert);
    assert!(!ok, "openssl accepted another TSA's name");
}

#[test]
fn rsa_pss_signatures_verify() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("pss");
    let signer = tsa.make_signer("pss", "Test TSA", TSA_EXTENSIONS);
    let (token, _) = stamp(&tsa, &imprint);
    let pss = tsa.resign(&token, &signer, &["-keyopt", "rsa_padding_mode:pss"]);
    // id-RSASSA-PSS is in it.
    find(
        &pss,
        &[
            0x06, 0x09, 0x2a, 0x86, 0x48, 0x86, 0xf7, 0x0d, 0x01, 0x01, 0x0a,
        ],
    );
    let ca = read(&tsa.ca_pem);
    assert_eq!(
        ts::verify_token(&pss, &imprint, Some(&ca)).expect("PSS").1,
        Trust::Trusted
    );
    // openssl ts -verify handles no PSS (its PKCS#7 code checks PKCS#1 v1.5 padding);
    // openssl cms -verify does, and agrees, also when the signature is changed.
    let cms_verify = |token: &[u8]| {
        let path = tsa.path("pss-check.der");
        std::fs::write(&path, token).expect("write");
        std::process::Command::new(super::tsa_server::OPENSSL)
            .args([
                "cms",
                "-verify",
                "-binary",
                "-inform",
                "DER",
                "-purpose",
                "timestampsign",
                "-in",
            ])
            .arg(&path)
            .arg("-CAfile")
            .arg(&tsa.ca_pem)
            .args(["-out", "/dev/null"])
            .output()
            .expect("openssl cms -verify")
    };
    let out = cms_verify(&pss);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!cms_verify(&flipped(&pss, pss.len() - 1)).status.success());
    let bad = flipped(&pss, pss.len() - 1);
    assert!(matches!(
        ts::verify_token(&bad, &imprint, Some(&ca)),
        Err(TsaError::BadSignature(_))
    ));
}

#[test]
fn without_a_ca_the_token_is_unchecked() {
    let tsa = TestTsa::start(Options::with_key(KeyKind::EcP256));
    let imprint = head("unchecked");
    let (token, info) = stamp(&tsa, &imprint);
    let (same, trust) = ts::verify_token(&token, &imprint, None).expect("no CA");
    assert_eq!(trust, Trust::Unchecked);
    assert_eq!(same, info);
    // Unchecked is still checked: a bad signature is an error.
    let bad = flipped(&token, token.len() - 3);
    assert!(ts::verify_token(&bad, &imprint, None).is_err());
}

#[test]
fn a_rejection_is_reported_with_status_and_failure() {
    let tsa = TestTsa::start(Options {
        digests: "sha384, sha512",
        ..Options::rsa()
    });
    let imprint = head("rejected");
    let (req, nonce) = ts::request(&imprint).expect("request");
    let reply = ts::post(&tsa.url, &req).expect("post");
    let err = ts::accept_reply(&reply, &imprint, nonce).expect_err("rejected");
    let message = err.to_string();
    match &err {
        TsaError::Rejected {
            status,
            status_name,
            fail_info,
            ..
        } => {
            assert_eq!(*status, 2);
            assert_eq!(status_name, "rejection");
            assert!(fail_info.contains("badAlg"), "{fail_info}");
        }
        other => panic!("{other:?}"),
    }
    assert!(
        message.starts_with(
            "the time-stamping authority refused the request: status 2 (rejection); failure: badAlg"
        ),
        "{message}"
    );
    assert!(message.ends_with('"'), "{message}");
}

#[test]
fn chains_through_intermediates() {
    // The intermediate carried in the token: the root alone suffices.
    let tsa = TestTsa::start(Options {
        chain: Chain::IntermediateInToken,
        ..Options::rsa()
    });
    let imprint = head("intermediate");
    let (token, _) = stamp(&tsa, &imprint);
    let root = read(&tsa.ca_pem);
    assert_eq!(
        ts::verify_token(&token, &imprint, Some(&root))
            .expect("through the token's intermediate")
            .1,
        Trust::Trusted
    );
    let (ok, out) = tsa.openssl_verify(&token, &imprint, &tsa.ca_pem);
    assert!(ok, "{out}");
    assert!(ts::verify_token(&token, &imprint, Some(&read(&tsa.other_ca_pem))).is_err());

    // Not carried: the root alone does not suffice; with the intermediate in the PEM it does,
    // and so does the intermediate alone (it is then the trusted CA).
    let tsa = TestTsa::start(Options {
        chain: Chain::IntermediateNotCarried,
        key: KeyKind::EcP256,
        ..Options::rsa()
    });
    let (token, _) = stamp(&tsa, &imprint);
    let root = read(&tsa.ca_pem);
    let intermediate = read(tsa.intermediate_pem.as_ref().expect("intermediate"));
    match ts::verify_token(&token, &imprint, Some(&root)) {
        Err(TsaError::Untrusted { reason, .. }) => {
            assert!(
                reason.contains("CN=Test Intermediate CA is not among"),
                "{reason}"
            )
        }
        other => panic!("{other:?}"),
    }
    let mut both = root.clone();
    both.extend(&intermediate);
    assert_eq!(
        ts::verify_token(&token, &imprint, Some(&both))
            .expect("root + intermediate")
            .1,
        Trust::Trusted
    );
    assert_eq!(
        ts::verify_token(&token, &imprint, Some(&intermediate))
            .expect("intermediate")
            .1,
        Trust::Trusted
    );
    // Pinning the TSA certificate itself.
    assert_eq!(
        ts::verify_token(&token, &imprint, Some(&read(&tsa.tsa_pem)))
            .expect("pinned")
            .1,
        Trust::Trusted
    );
}

#[test]
fn an_intermediate_must_be_a_ca() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("not a CA");
    // A leaf certificate of the root (CA:FALSE) that issued a proper TSA certificate.
    let leaf = tsa.make_signer(
        "leaf",
        "Not a CA",
        "basicConstraints = critical,CA:FALSE\nkeyUsage = critical,digitalSignature\n",
    );
    let signer = tsa.make_signer_by(
        "under-leaf",
        "Test TSA",
        TSA_EXTENSIONS,
        (&leaf.cert, &leaf.key),
    );
    let (token, _) = stamp(&tsa, &imprint);
    let certfile = leaf.cert.to_str().expect("utf-8");
    let token = tsa.resign(&token, &signer, &["-certfile", certfile]);
    let ca = read(&tsa.ca_pem);
    match ts::verify_token(&token, &imprint, Some(&ca)) {
        Err(TsaError::Untrusted { reason, .. }) => assert!(
            reason.contains("O=dossier tests,CN=Not a CA is not a CA certificate"),
            "{reason}"
        ),
        other => panic!("{other:?}"),
    }
    let (ok, _) = tsa.openssl_verify_with(&token, &imprint, &tsa.ca_pem, &signer.cert);
    assert!(!ok, "openssl accepted a chain through a non-CA");
    // Without a CA nothing is said about the chain.
    assert_eq!(
        ts::verify_token(&token, &imprint, None)
            .expect("unchecked")
            .1,
        Trust::Unchecked
    );
}

#[test]
fn a_tsa_certificate_expired_at_gen_time_is_refused() {
    let tsa = TestTsa::start(Options {
        tsa_days: 0,
        ..Options::rsa()
    });
    std::thread::sleep(std::time::Duration::from_millis(1100));
    let imprint = head("expired");
    let (req, nonce) = ts::request(&imprint).expect("request");
    let reply = ts::post(&tsa.url, &req).expect("post");
    match ts::accept_reply(&reply, &imprint, nonce) {
        Err(TsaError::SignerCertificate { reason, .. }) => {
            assert!(
                reason.contains("was not valid at the token's time"),
                "{reason}"
            );
            assert!(reason.contains("expired"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_ca_expired_at_gen_time_is_refused() {
    let tsa = TestTsa::start(Options::rsa());
    let (root, root_key) = super::tsa_server::make_root_days(
        tsa.dir.path(),
        "short-root",
        "Short Root",
        KeyKind::Rsa,
        0,
    );
    let signer = tsa.make_signer_by(
        "under-short",
        "Test TSA",
        TSA_EXTENSIONS,
        (&root, &root_key),
    );
    std::thread::sleep(std::time::Duration::from_millis(1100));
    let imprint = head("expired CA");
    let (token, _) = stamp(&tsa, &imprint);
    let token = tsa.resign(&token, &signer, &[]);
    match ts::verify_token(&token, &imprint, Some(&read(&root))) {
        Err(TsaError::Untrusted { reason, .. }) => assert!(
            reason.contains("the CA certificate O=dossier tests,CN=Short Root was not valid"),
            "{reason}"
        ),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_ca_files_are_reported() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("ca file");
    let (token, _) = stamp(&tsa, &imprint);
    for pem in [
        &b""[..],
        b"not a certificate\n",
        b"-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n",
    ] {
        match ts::verify_token(&token, &imprint, Some(pem)) {
            Err(TsaError::CaPem(m)) => assert!(!m.is_empty()),
            other => panic!("{:?}: {other:?}", String::from_utf8_lossy(pem)),
        }
    }
}

#[test]
fn http_failures_are_reported() {
    let imprint = head("http");
    let (req, _) = ts::request(&imprint).expect("request");

    let url =
        super::tsa_server::canned_server("200 OK", "text/html", b"<html>hi</html>".to_vec(), 1);
    match ts::post(&url, &req) {
        Err(TsaError::ContentType { content_type, .. }) => assert_eq!(content_type, "text/html"),
        other => panic!("{other:?}"),
    }
    let url =
        super::tsa_server::canned_server("404 Not Found", "text/plain", b"no such TSA".to_vec(), 1);
    match ts::post(&url, &req) {
        Err(e @ TsaError::HttpStatus { status: 404, .. }) => {
            assert!(e.to_string().contains("HTTP 404: no such TSA"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    // Nothing listens there any more.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port();
    match ts::post(&format!("http://127.0.0.1:{port}/"), &req) {
        Err(TsaError::Http { url, .. }) => assert!(url.contains(&port.to_string())),
        other => panic!("{other:?}"),
    }
    // A reply that is not a TimeStampResp.
    let url = super::tsa_server::canned_server(
        "200 OK",
        "application/timestamp-reply",
        b"hello".to_vec(),
        1,
    );
    let body = ts::post(&url, &req).expect("post");
    assert!(matches!(
        ts::accept_reply(&body, &imprint, 1),
        Err(TsaError::Malformed { .. })
    ));
}

#[test]
fn a_token_without_certificates_needs_the_tsa_certificate_in_the_pem() {
    let tsa = TestTsa::start(Options::rsa());
    let imprint = head("no certReq");
    // A request without certReq (and without nonce), made by openssl.
    let query = tsa.path("no-cert-req.der");
    super::tsa_server::openssl(
        tsa.dir.path(),
        &[
            "ts",
            "-query",
            "-sha256",
            "-digest",
            &hex::encode(imprint),
            "-no_nonce",
            "-out",
            query.to_str().expect("utf-8"),
        ],
    );
    let reply = ts::post(&tsa.url, &read(&query)).expect("post");
    match ts::accept_reply(&reply, &imprint, 0) {
        Err(TsaError::Malformed { reason, .. }) => {
            assert!(
                reason.contains("does not carry the certificate"),
                "{reason}"
            )
        }
        other => panic!("{other:?}"),
    }
    // The token, cut out of the reply, verifies when the PEM holds the TSA certificate.
    let cut = tsa.path("no-cert-token.der");
    super::tsa_server::openssl(
        tsa.dir.path(),
        &[
            "ts",
            "-reply",
            "-in",
            tsa.path("resp-0.der").to_str().expect("utf-8"),
            "-token_out",
            "-out",
            cut.to_str().expect("utf-8"),
        ],
    );
    let token = read(&cut);
    let mut pem = read(&tsa.ca_pem);
    assert!(ts::verify_token(&token, &imprint, Some(&pem)).is_err());
    pem.extend(read(&tsa.tsa_pem));
    assert_eq!(
        ts::verify_token(&token, &imprint, Some(&pem))
            .expect("with the TSA certificate")
            .1,
        Trust::Trusted
    );
}
