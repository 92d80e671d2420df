//! SSH signatures of ledger heads ([`dossier::ledger::sshsig`]): both directions against the real `ssh-keygen`, the rejections, and the
//! allowed_signers parser. The tests need OpenSSH's `ssh-keygen` at `/usr/bin/ssh-keygen`
//! (Debian: `openssh-client`) and fail, rather than skip, without it.

use dossier::ledger::sshsig::*;
use jiff::Timestamp;
use jiff::tz::TimeZone;
use ssh_key::PublicKey;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

const SSH_KEYGEN: &str = "/usr/bin/ssh-keygen";
/// A ledger head: 64 lowercase hex characters.
const HEAD: &[u8] = b"9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08";
const OTHER_HEAD: &[u8] = b"9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a09";

const ED25519: &[&str] = &["-t", "ed25519"];
const ECDSA: &[&str] = &["-t", "ecdsa", "-b", "256"];
const RSA: &[&str] = &["-t", "rsa", "-b", "2048"];

fn ssh_keygen() -> Command {
    assert!(
        Path::new(SSH_KEYGEN).exists(),
        "these tests need OpenSSH's ssh-keygen at {SSH_KEYGEN} (Debian: apt-get install \
         openssh-client)"
    );
    let mut command = Command::new(SSH_KEYGEN);
    // No agent: the key files alone must do.
    command.env_remove("SSH_AUTH_SOCK").stdin(Stdio::null());
    command
}

/// Runs `command` with `input` on standard input.
fn run(mut command: Command, input: &[u8]) -> Output {
    command
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = command.spawn().expect("start ssh-keygen");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input)
        .expect("write to ssh-keygen");
    child.wait_with_output().expect("wait for ssh-keygen")
}

fn run_ok(command: Command) -> Output {
    let shown = format!("{command:?}");
    let out = run(command, b"");
    assert!(
        out.status.success(),
        "{shown} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A new key pair `dir/name` (and `dir/name.pub`, commented `name@test`), no passphrase.
fn keygen(dir: &Path, name: &str, kind: &[&str]) -> PathBuf {
    let path = dir.join(name);
    let mut command = ssh_keygen();
    command
        .args(["-q", "-N", "", "-C", &format!("{name}@test")])
        .args(kind)
        .arg("-f")
        .arg(&path);
    run_ok(command);
    path
}

fn pub_line(key: &Path) -> String {
    let text = std::fs::read_to_string(pub_path(key)).expect("read .pub");
    text.trim().to_owned()
}

fn pub_path(key: &Path) -> PathBuf {
    let mut name = key.as_os_str().to_owned();
    name.push(".pub");
    PathBuf::from(name)
}

/// The fingerprint `ssh-keygen -l -E sha256` prints for the key.
fn keygen_fingerprint(key: &Path) -> String {
    let mut command = ssh_keygen();
    command
        .args(["-l", "-E", "sha256", "-f"])
        .arg(pub_path(key));
    let out = run_ok(command);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.split_whitespace()
        .nth(1)
        .expect("fingerprint")
        .to_owned()
}

static FILES: AtomicUsize = AtomicUsize::new(0);

/// A fresh file name in `dir`.
fn fresh(dir: &Path, stem: &str) -> PathBuf {
    dir.join(format!("{stem}-{}", FILES.fetch_add(1, Ordering::Relaxed)))
}

/// `ssh-keygen -Y sign -f key -n namespace FILE` over a file holding `message`.
fn keygen_sign(key: &Path, namespace: &str, message: &[u8]) -> String {
    let dir = key.parent().expect("key dir");
    let file = fresh(dir, "msg");
    std::fs::write(&file, message).expect("write message");
    let mut command = ssh_keygen();
    command
        .args(["-Y", "sign", "-n", namespace, "-f"])
        .arg(key)
        .arg(&file);
    run_ok(command);
    let mut sig = file.into_os_string();
    sig.push(".sig");
    std::fs::read_to_string(sig).expect("read .sig")
}

/// `ssh-keygen -Y verify -f allowed -I principal -n dossier-ledger -s msg.sig < msg`,
/// with `extra` options (`-O verify-time=...`) and `env` (TZ).
fn keygen_verify(
    dir: &Path,
    allowed: &str,
    principal: &str,
    armored: &str,
    message: &[u8],
    extra: &[&str],
    env: &[(&str, &str)],
) -> Output {
    let allowed_path = fresh(dir, "allowed");
    std::fs::write(&allowed_path, allowed).expect("write allowed_signers");
    let case = fresh(dir, "case");
    std::fs::create_dir(&case).expect("case dir");
    let sig = case.join("msg.sig");
    std::fs::write(&sig, armored).expect("write msg.sig");
    std::fs::write(case.join("msg"), message).expect("write msg");
    let mut command = ssh_keygen();
    command
        .args(["-Y", "verify", "-f"])
        .arg(&allowed_path)
        .args(["-I", principal, "-n", NAMESPACE, "-s"])
        .arg(&sig)
        .args(extra);
    for (name, value) in env {
        command.env(name, value);
    }
    run(command, message)
}

fn assert_keygen_accepts(out: &Output, principal: &str) {
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "ssh-keygen rejected the signature: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains(&format!("Good \"{NAMESPACE}\" signature for {principal}")),
        "{stdout}"
    );
}

fn assert_keygen_rejects(out: &Output) {
    assert!(
        !out.status.success(),
        "ssh-keygen accepted the signature: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

fn now() -> i64 {
    Timestamp::now().as_second()
}

fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("tempdir")
}

fn signers(text: &str) -> AllowedSigners {
    AllowedSigners::parse(text, "allowed_signers").expect("parse allowed_signers")
}

// ---- our signatures, checked by ssh-keygen -------------------------------------------

fn ours_verified_by_ssh_keygen(kind: &[&str], algorithm: &str) {
    let dir = tempdir();
    let key = keygen(dir.path(), "alice", kind);
    let signed = sign(&key, HEAD).expect("sign");
    assert!(
        signed
            .armored
            .starts_with("-----BEGIN SSH SIGNATURE-----\n"),
        "{}",
        signed.armored
    );
    assert!(signed.armored.ends_with("-----END SSH SIGNATURE-----\n"));
    assert!(signed.armored.lines().all(|l| l.len() <= 70));
    assert_eq!(signed.public_key, pub_line(&key));
    assert!(signed.public_key.starts_with(algorithm));
    assert_eq!(signed.fingerprint, keygen_fingerprint(&key));

    let allowed = format!("alice@example.com {}\n", signed.public_key);
    let out = keygen_verify(
        dir.path(),
        &allowed,
        "alice@example.com",
        &signed.armored,
        HEAD,
        &[],
        &[],
    );
    assert_keygen_accepts(&out, "alice@example.com");
    // The same check fails for another head, another principal, another namespace's file.
    let out = keygen_verify(
        dir.path(),
        &allowed,
        "alice@example.com",
        &signed.armored,
        OTHER_HEAD,
        &[],
        &[],
    );
    assert_keygen_rejects(&out);
    let out = keygen_verify(
        dir.path(),
        &allowed,
        "bob@example.com",
        &signed.armored,
        HEAD,
        &[],
        &[],
    );
    assert_keygen_rejects(&out);

    // Given the `.pub`, the private key next to it signs, as with `ssh-keygen -f key.pub`.
    let via_pub = sign(&pub_path(&key), HEAD).expect("sign via .pub");
    assert_eq!(via_pub.public_key, signed.public_key);
    assert_eq!(via_pub.fingerprint, signed.fingerprint);
    let out = keygen_verify(
        dir.path(),
        &allowed,
        "alice@example.com",
        &via_pub.armored,
        HEAD,
        &[],
        &[],
    );
    assert_keygen_accepts(&out, "alice@example.com");

    // And we accept what we made.
    let signer = verify(&signed.armored, HEAD, &signers(&allowed), now()).expect("verify");
    assert_eq!(signer.principals, ["alice@example.com"]);
    assert_eq!(signer.fingerprint, signed.fingerprint);
    assert_eq!(signer.algorithm, algorithm);
}

#[test]
fn ssh_keygen_verifies_our_ed25519_signature() {
    ours_verified_by_ssh_keygen(ED25519, "ssh-ed25519");
}

#[test]
fn ssh_keygen_verifies_our_ecdsa_p256_signature() {
    ours_verified_by_ssh_keygen(ECDSA, "ecdsa-sha2-nistp256");
}

#[test]
fn ssh_keygen_verifies_our_rsa_signature() {
    ours_verified_by_ssh_keygen(RSA, "ssh-rsa");
}

// ---- ssh-keygen's signatures, checked by us ------------------------------------------

fn theirs_verified_by_us(kind: &[&str], algorithm: &str) {
    let dir = tempdir();
    let key = keygen(dir.path(), "alice", kind);
    let theirs = keygen_sign(&key, NAMESPACE, HEAD);
    let allowed = signers(&format!(
        "# ledger signers\n\nbob@example.com {}\nalice@example.com {}\n",
        "ssh-ed25519 AAAAC3NzaC1lZDI1NTE5AAAAILM+rvN+ot98qgEN796jTiQfZfG1KaT0PtFDJ/XFSqti",
        pub_line(&key)
    ));
    let signer = verify(&theirs, HEAD, &allowed, now()).expect("verify");
    assert_eq!(signer.principals, ["alice@example.com"]);
    assert_eq!(signer.fingerprint, keygen_fingerprint(&key));
    assert_eq!(signer.algorithm, algorithm);
    assert!(signer.matches_principal("alice@example.com"));
    assert!(!signer.matches_principal("bob@example.com"));
    assert_eq!(
        verify_self(&theirs, HEAD).expect("verify_self"),
        keygen_fingerprint(&key)
    );
}

#[test]
fn we_verify_ssh_keygen_ed25519_signature() {
    theirs_verified_by_us(ED25519, "ssh-ed25519");
}

#[test]
fn we_verify_ssh_keygen_ecdsa_p256_signature() {
    theirs_verified_by_us(ECDSA, "ecdsa-sha2-nistp256");
}

#[test]
fn we_verify_ssh_keygen_rsa_signature() {
    theirs_verified_by_us(RSA, "ssh-rsa");
}

#[test]
fn ed25519_signature_is_byte_for_byte_the_one_ssh_keygen_makes() {
    // Ed25519 is deterministic, so the same key, namespace, hash and message give the
    // same SSHSIG: the strongest check that we build the format as ssh-keygen does.
    let dir = tempdir();
    let key = keygen(dir.path(), "alice", ED25519);
    assert_eq!(
        sign(&key, HEAD).expect("sign").armored,
        keygen_sign(&key, NAMESPACE, HEAD)
    );
}

// ---- rejections ----------------------------------------------------------------------

/// An ed25519 key `alice`, ssh-keygen's signature of HEAD, and an allowed_signers line.
fn alice(dir: &Path) -> (PathBuf, String, String) {
    let key = keygen(dir, "alice", ED25519);
    let sig = keygen_sign(&key, NAMESPACE, HEAD);
    let line = format!("alice@example.com {}\n", pub_line(&key));
    (key, sig, line)
}

#[test]
fn signature_over_another_message_is_rejected() {
    let dir = tempdir();
    let (key, sig, line) = alice(dir.path());
    let err = verify(&sig, OTHER_HEAD, &signers(&line), now()).expect_err("other head");
    assert!(
        matches!(&err, SigError::BadSignature { fingerprint } if *fingerprint == keygen_fingerprint(&key)),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("does not match the ledger head"),
        "{err}"
    );
    assert!(matches!(
        verify_self(&sig, OTHER_HEAD),
        Err(SigError::BadSignature { .. })
    ));
    assert!(matches!(
        verify_self(&sig, b""),
        Err(SigError::BadSignature { .. })
    ));
}

#[test]
fn signature_in_another_namespace_is_rejected() {
    let dir = tempdir();
    let (key, _, line) = alice(dir.path());
    let sig = keygen_sign(&key, "other", HEAD);
    let err = verify(&sig, HEAD, &signers(&line), now()).expect_err("namespace");
    assert!(
        matches!(&err, SigError::WrongNamespace { found } if found == "other"),
        "{err:?}"
    );
    assert!(matches!(
        verify_self(&sig, HEAD),
        Err(SigError::WrongNamespace { .. })
    ));
    // ssh-keygen agrees.
    assert_keygen_rejects(&keygen_verify(
        dir.path(),
        &line,
        "alice@example.com",
        &sig,
        HEAD,
        &[],
        &[],
    ));
}

#[test]
fn key_not_in_the_file_is_rejected() {
    let dir = tempdir();
    let (key, sig, _) = alice(dir.path());
    let bob = keygen(dir.path(), "bob", ED25519);
    let line = format!("bob@example.com {}\n", pub_line(&bob));
    let err = verify(&sig, HEAD, &signers(&line), now()).expect_err("not in file");
    let fp = keygen_fingerprint(&key);
    assert!(
        matches!(&err, SigError::KeyNotInFile { fingerprint, cert_authority_lines, .. }
            if *fingerprint == fp && cert_authority_lines.is_empty()),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        format!("the key {fp} that signed is not in the allowed signers file `allowed_signers`")
    );
    // Also with an empty file; but the signature itself is sound.
    assert!(matches!(
        verify(&sig, HEAD, &signers(""), now()),
        Err(SigError::KeyNotInFile { .. })
    ));
    assert_eq!(verify_self(&sig, HEAD).expect("verify_self"), fp);
    assert_keygen_rejects(&keygen_verify(
        dir.path(),
        &line,
        "alice@example.com",
        &sig,
        HEAD,
        &[],
        &[],
    ));
}

/// The armored text with the base64 character at `index` (counting base64 characters
/// only, from the start of the body) replaced by another one.
fn flip(armored: &str, index: usize) -> String {
    let mut seen = 0;
    let mut lines = Vec::new();
    for line in armored.lines() {
        if line.starts_with("-----") {
            lines.push(line.to_owned());
            continue;
        }
        let mut out = String::new();
        for c in line.chars() {
            if seen == index && c != '=' {
                out.push(if c == 'A' { 'B' } else { 'A' });
            } else {
                out.push(c);
            }
            seen += 1;
        }
        lines.push(out);
    }
    lines.join("\n") + "\n"
}

fn base64_len(armored: &str) -> usize {
    armored
        .lines()
        .filter(|l| !l.starts_with("-----"))
        .map(|l| l.trim_end_matches('=').len())
        .sum()
}

#[test]
fn one_changed_base64_character_is_rejected() {
    let dir = tempdir();
    let (key, sig, line) = alice(dir.path());
    let allowed = signers(&line);
    let n = base64_len(&sig);
    // The last 64 bytes are the Ed25519 signature proper: a change there is a bad
    // signature, for us and for ssh-keygen.
    let flipped = flip(&sig, n - 20);
    assert_ne!(flipped, sig);
    let err = verify(&flipped, HEAD, &allowed, now()).expect_err("flipped signature");
    assert!(
        matches!(&err, SigError::BadSignature { fingerprint } if *fingerprint == keygen_fingerprint(&key)),
        "{err:?}"
    );
    assert_keygen_rejects(&keygen_verify(
        dir.path(),
        &line,
        "alice@example.com",
        &flipped,
        HEAD,
        &[],
        &[],
    ));
    // A change in the namespace (bytes 69..83 of the blob, base64 characters 92..110).
    let err = verify(&flip(&sig, 100), HEAD, &allowed, now()).expect_err("flipped namespace");
    assert!(matches!(err, SigError::WrongNamespace { .. }), "{err:?}");
    // In the version (0 instead of 1, which ssh-keygen lets through: the version is not
    // signed), a malformed signature.
    let err = verify(&flip(&sig, 13), HEAD, &allowed, now()).expect_err("flipped version");
    assert!(matches!(err, SigError::Malformed { .. }), "{err:?}");
    // Anywhere else, some error too: never a panic, never an acceptance (the last
    // character carries padding bits, which the strict base64 decoder rejects).
    let accepted: Vec<usize> = (0..n)
        .filter(|&index| verify(&flip(&sig, index), HEAD, &allowed, now()).is_ok())
        .collect();
    assert!(
        accepted.is_empty(),
        "changes of base64 characters {accepted:?} were accepted"
    );
}

#[test]
fn expired_and_not_yet_valid_keys_are_rejected() {
    let dir = tempdir();
    let (key, sig, _) = alice(dir.path());
    let key_line = pub_line(&key);
    let fp = keygen_fingerprint(&key);

    let past = format!("alice@example.com valid-before=\"20200101Z\" {key_line}\n");
    let err = verify(&sig, HEAD, &signers(&past), now()).expect_err("expired");
    assert!(
        matches!(&err, SigError::Expired { fingerprint, line: 1, valid_before, .. }
            if *fingerprint == fp && valid_before == "2020-01-01T00:00:00Z"),
        "{err:?}"
    );
    assert!(
        err.to_string()
            .contains("valid only until 2020-01-01T00:00:00Z"),
        "{err}"
    );
    assert_keygen_rejects(&keygen_verify(
        dir.path(),
        &past,
        "alice@example.com",
        &sig,
        HEAD,
        &[],
        &[],
    ));

    let future = format!("alice@example.com valid-after=\"21000101Z\" {key_line}\n");
    let err = verify(&sig, HEAD, &signers(&future), now()).expect_err("not yet valid");
    assert!(
        matches!(&err, SigError::NotYetValid { line: 1, .. }),
        "{err:?}"
    );
    assert_keygen_rejects(&keygen_verify(
        dir.path(),
        &future,
        "alice@example.com",
        &sig,
        HEAD,
        &[],
        &[],
    ));

    // The window's ends are included, as ssh-keygen has them: judged at the given time.
    let window = format!(
        "alice@example.com valid-after=\"20300101Z\",valid-before=\"20300101123045Z\" {key_line}\n"
    );
    let allowed = signers(&window);
    let (after, before) = (1_893_456_000, 1_893_501_045);
    for (at, ok) in [
        (after - 1, false),
        (after, true),
        (before, true),
        (before + 1, false),
    ] {
        let ours = verify(&sig, HEAD, &allowed, at);
        assert_eq!(ours.is_ok(), ok, "at {at}: {ours:?}");
        let time = Timestamp::from_second(at)
            .expect("time")
            .strftime("%Y%m%d%H%M%SZ")
            .to_string();
        let out = keygen_verify(
            dir.path(),
            &window,
            "alice@example.com",
            &sig,
            HEAD,
            &["-O", &format!("verify-time={time}")],
            &[],
        );
        assert_eq!(out.status.success(), ok, "ssh-keygen at {time}");
    }
    // A later line that is valid still accepts the key.
    let two = format!("{past}carol@example.com {key_line}\n");
    let signer = verify(&sig, HEAD, &signers(&two), now()).expect("second line");
    assert_eq!(signer.principals, ["carol@example.com"]);
}

#[test]
fn namespaces_option_restricts_the_key() {
    let dir = tempdir();
    let (key, sig, _) = alice(dir.path());
    let key_line = pub_line(&key);
    let other = format!("alice@example.com namespaces=\"git,file\" {key_line}\n");
    let err = verify(&sig, HEAD, &signers(&other), now()).expect_err("namespace not allowed");
    assert!(
        matches!(&err, SigError::NamespaceNotAllowed { line: 1, namespaces, .. } if namespaces == "git,file"),
        "{err:?}"
    );
    assert_keygen_rejects(&keygen_verify(
        dir.path(),
        &other,
        "alice@example.com",
        &sig,
        HEAD,
        &[],
        &[],
    ));
    for allowed in [
        "git,dossier-ledger",
        "dossier-*",
        "git,!file,dossier-l?dger",
    ] {
        let text = format!("alice@example.com namespaces=\"{allowed}\" {key_line}\n");
        verify(&sig, HEAD, &signers(&text), now()).expect(allowed);
        assert_keygen_accepts(
            &keygen_verify(dir.path(), &text, "alice@example.com", &sig, HEAD, &[], &[]),
            "alice@example.com",
        );
    }
    let negated = format!("alice@example.com namespaces=\"*,!dossier-*\" {key_line}\n");
    assert!(matches!(
        verify(&sig, HEAD, &signers(&negated), now()),
        Err(SigError::NamespaceNotAllowed { .. })
    ));
    assert_keygen_rejects(&keygen_verify(
        dir.path(),
        &negated,
        "alice@example.com",
        &sig,
        HEAD,
        &[],
        &[],
    ));
}

#[test]
fn cert_authority_lines_are_reported_not_accepted() {
    let dir = tempdir();
    let (key, sig, _) = alice(dir.path());
    // The signer's own key on a cert-authority line does not make it a signer (nor does
    // it for ssh-keygen).
    let text = format!("# CA\n*@example.com cert-authority {}\n", pub_line(&key));
    let err = verify(&sig, HEAD, &signers(&text), now()).expect_err("CA line");
    assert!(
        matches!(&err, SigError::KeyNotInFile { cert_authority_lines, .. } if *cert_authority_lines == [2]),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("line 2 is a cert-authority line"),
        "{err}"
    );
    assert_keygen_rejects(&keygen_verify(
        dir.path(),
        &text,
        "alice@example.com",
        &sig,
        HEAD,
        &[],
        &[],
    ));

    // A signature made with a certificate is refused as such, even where ssh-keygen
    // would accept it.
    let ca = keygen(dir.path(), "ca", ED25519);
    let mut command = ssh_keygen();
    command
        .args(["-q", "-s"])
        .arg(&ca)
        .args(["-I", "alice-cert", "-n", "alice@example.com"])
        .arg(pub_path(&key));
    run_ok(command);
    let cert = dir.path().join("alice-cert.pub");
    let cert_sig = keygen_sign(&cert, NAMESPACE, HEAD);
    let ca_text = format!("*@example.com cert-authority {}\n", pub_line(&ca));
    assert_keygen_accepts(
        &keygen_verify(
            dir.path(),
            &ca_text,
            "alice@example.com",
            &cert_sig,
            HEAD,
            &[],
            &[],
        ),
        "alice@example.com",
    );
    let err = verify(&cert_sig, HEAD, &signers(&ca_text), now()).expect_err("certificate");
    assert!(
        matches!(&err, SigError::Certificate { key_id, ca_fingerprint }
            if key_id == "alice-cert" && *ca_fingerprint == keygen_fingerprint(&ca)),
        "{err:?}"
    );
    assert!(matches!(
        verify_self(&cert_sig, HEAD),
        Err(SigError::Certificate { .. })
    ));
}

#[test]
fn malformed_signatures_are_rejected() {
    let dir = tempdir();
    let (_, sig, line) = alice(dir.path());
    let allowed = signers(&line);
    let no_footer = sig.replace("-----END SSH SIGNATURE-----", "");
    let truncated: String =
        sig.lines().take(2).collect::<Vec<_>>().join("\n") + "\n-----END SSH SIGNATURE-----\n";
    let wrong_label = sig.replace("SSH SIGNATURE", "PGP SIGNATURE");
    let junk_after = format!("{sig}junk\n");
    for bad in [
        "",
        "garbage",
        &no_footer,
        &truncated,
        &wrong_label,
        &junk_after,
    ] {
        let err = verify(bad, HEAD, &allowed, now()).expect_err("malformed");
        assert!(
            matches!(err, SigError::Malformed { .. }),
            "{bad:?}: {err:?}"
        );
        assert!(
            err.to_string().starts_with("the signature is malformed: "),
            "{err}"
        );
    }
    // Whitespace around the armor is tolerated.
    verify(
        &format!("\n  {}  \n\n", sig.trim_end()),
        HEAD,
        &allowed,
        now(),
    )
    .expect("trimmed");
    verify(&sig.replace('\n', "\r\n"), HEAD, &allowed, now()).expect("CRLF");
}

#[test]
fn mangled_input_never_panics() {
    let dir = tempdir();
    let (_, sig, line) = alice(dir.path());
    let allowed = signers(&line);
    // Every truncation of the armor (short of dropping just the final newline).
    for end in 0..sig.trim_end().len() {
        if let Some(cut) = sig.get(..end) {
            assert!(
                verify(cut, HEAD, &allowed, now()).is_err(),
                "truncated at {end}"
            );
        }
    }
    // Random single and double character changes to an allowed_signers file, from a
    // fixed-seed generator: parse returns, whatever the line becomes.
    let text = format!(
        "# c\n*@example.com,\"A B\" namespaces=\"x,y\",valid-after=\"20300101Z\",cert-authority {line}"
    );
    let alphabet: Vec<char> = " \t\r\n\",=\\#*?!@åZ0129abAZ+/".chars().collect();
    let chars: Vec<char> = text.chars().collect();
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = |bound: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        usize::try_from(state % bound as u64).unwrap_or(0)
    };
    for _ in 0..3000 {
        let mut mangled = chars.clone();
        for _ in 0..2 {
            let at = next(mangled.len());
            match next(3) {
                0 => mangled[at] = alphabet[next(alphabet.len())],
                1 => {
                    mangled.remove(at);
                }
                _ => mangled.insert(at, alphabet[next(alphabet.len())]),
            }
        }
        let mangled: String = mangled.into_iter().collect();
        if let Ok(parsed) = AllowedSigners::parse(&mangled, "f") {
            let _ = verify(&sig, HEAD, &parsed, now());
        }
    }
}

// ---- keys that cannot sign -----------------------------------------------------------

#[test]
fn encrypted_key_is_refused_with_a_clear_error() {
    let dir = tempdir();
    let path = dir.path().join("locked");
    let mut command = ssh_keygen();
    command
        .args(["-q", "-t", "ed25519", "-N", "secret", "-f"])
        .arg(&path);
    run_ok(command);
    for given in [path.clone(), pub_path(&path)] {
        let err = sign(&given, HEAD).expect_err("encrypted");
        assert!(
            matches!(&err, SigError::Encrypted { path: p } if *p == path),
            "{err:?}"
        );
        assert!(
            err.to_string()
                .starts_with(&format!("the key at `{}` is encrypted; ", path.display())),
            "{err}"
        );
    }
}

#[test]
fn unusable_key_files_are_refused() {
    let dir = tempdir();
    let alice = keygen(dir.path(), "alice", ED25519);
    let bob = keygen(dir.path(), "bob", ED25519);

    let missing = dir.path().join("missing");
    assert!(matches!(
        sign(&missing, HEAD),
        Err(SigError::ReadKey { .. })
    ));

    // A .pub next to the wrong private key.
    let mixed = dir.path().join("mixed");
    std::fs::copy(&alice, &mixed).expect("copy");
    std::fs::copy(pub_path(&bob), pub_path(&mixed)).expect("copy");
    let err = sign(&pub_path(&mixed), HEAD).expect_err("mismatch");
    assert!(matches!(err, SigError::KeyMismatch { .. }), "{err:?}");

    // A public key where the private key should be.
    let public = dir.path().join("public-only");
    std::fs::copy(pub_path(&alice), &public).expect("copy");
    let err = sign(&public, HEAD).expect_err("public key");
    assert!(
        matches!(&err, SigError::NotAPrivateKey { detail, .. } if detail.contains("public key")),
        "{err:?}"
    );

    let junk = dir.path().join("junk");
    std::fs::write(&junk, "not a key\n").expect("write");
    assert!(matches!(
        sign(&junk, HEAD),
        Err(SigError::NotAPrivateKey { .. })
    ));
    std::fs::write(&junk, [0xff, 0xfe, 0x00]).expect("write");
    assert!(matches!(
        sign(&junk, HEAD),
        Err(SigError::NotAPrivateKey { .. })
    ));

    // The old PEM format.
    let rsa = keygen(dir.path(), "rsa", RSA);
    let mut command = ssh_keygen();
    command
        .args(["-q", "-p", "-P", "", "-N", "", "-m", "PEM", "-f"])
        .arg(&rsa);
    run_ok(command);
    let err = sign(&rsa, HEAD).expect_err("PEM");
    assert!(matches!(err, SigError::LegacyKeyFormat { .. }), "{err:?}");
    assert!(err.to_string().contains("ssh-keygen -p -f"), "{err}");
}

#[test]
fn unsupported_key_type_is_refused() {
    let dir = tempdir();
    let key = keygen(dir.path(), "p384", &["-t", "ecdsa", "-b", "384"]);
    let err = sign(&key, HEAD).expect_err("p384");
    assert!(
        matches!(&err, SigError::UnsupportedAlgorithm { algorithm } if algorithm == "ecdsa-sha2-nistp384"),
        "{err:?}"
    );
    let sig = keygen_sign(&key, NAMESPACE, HEAD);
    assert!(matches!(
        verify_self(&sig, HEAD),
        Err(SigError::UnsupportedAlgorithm { .. })
    ));
}

// ---- allowed_signers parsing ---------------------------------------------------------

const KEY: &str =
    "ssh-ed25519 AAAAC3NzaC1lZDI1NTE5AAAAILM+rvN+ot98qgEN796jTiQfZfG1KaT0PtFDJ/XFSqti";

#[test]
fn parses_comments_blank_lines_patterns_and_options() {
    let text = format!(
        "# allowed signers for the ledger\n\
         \n   \t\n\
         \t# an indented comment\n\
         alice@example.com,*@ops.example.com {KEY} alice's laptop\n\
         bob@example.com,\"Bob Builder\"   NAMESPACES=\"dossier-ledger,git\",Valid-After=\"20300101Z\"  {KEY}\r\n\
         \x20 ?arol@example.com namespaces=\"a\\\"b,c d\",valid-before=\"203001011230UTC\"\t{KEY}\n\
         *@example.com cert-authority,namespaces=\"file\" {KEY}\n\
         dave@example.com ssh-ed25519 \t AAAAC3NzaC1lZDI1NTE5AAAAILM+rvN+ot98qgEN796jTiQfZfG1KaT0PtFDJ/XFSqti\n"
    );
    let parsed = AllowedSigners::parse(&text, "allowed_signers").expect("parse");
    assert_eq!(parsed.len(), 5);
    let e = &parsed.entries;
    assert_eq!(
        (e[0].line, e[1].line, e[2].line, e[3].line, e[4].line),
        (5, 6, 7, 8, 9)
    );
    assert_eq!(e[0].principals, ["alice@example.com", "*@ops.example.com"]);
    assert!(e[0].namespaces.is_none() && !e[0].cert_authority);
    assert_eq!(e[1].principals, ["bob@example.com", "Bob Builder"]);
    assert_eq!(e[1].namespaces.as_deref(), Some("dossier-ledger,git"));
    assert_eq!(e[1].valid_after, Some(1_893_456_000));
    assert_eq!(e[2].principals, ["?arol@example.com"]);
    assert_eq!(e[2].namespaces.as_deref(), Some("a\"b,c d"));
    assert_eq!(e[2].valid_before, Some(1_893_501_000));
    assert!(e[3].cert_authority);
    assert_eq!(e[3].namespaces.as_deref(), Some("file"));
    assert_eq!(e[4].principals, ["dave@example.com"]);
    let key = PublicKey::from_openssh(KEY).expect("key");
    assert!(e.iter().all(|entry| entry.key == *key.key_data()));
    assert!(AllowedSigners::parse("", "f").expect("empty").is_empty());
    assert!(
        AllowedSigners::parse("# only\n\n", "f")
            .expect("comments")
            .is_empty()
    );
}

#[test]
fn ssh_keygen_reads_the_lines_we_accept() {
    // ssh-keygen stops at the first line it cannot parse, so its finding the key on the
    // last line shows that it also reads every line before it.
    let dir = tempdir();
    let (key, sig, _) = alice(dir.path());
    let text = format!(
        "# comment\n\n  \t# indented comment\n\
         x@example.com,*@ops.example.com {KEY} a comment\n\
         bob@example.com,\"Bob Builder\"   NAMESPACES=\"dossier-ledger,git\",Valid-After=\"20200101Z\"  {KEY}\n\
         ?arol@example.com namespaces=\"a\\\"b,c d\",valid-before=\"203001011230UTC\"\t{KEY}\n\
         *@example.com cert-authority,namespaces=\"file\" {KEY}\n\
         *@example.com,!mallory@example.com namespaces=\"dossier-*\",valid-after=\"20200101\" {}\n",
        pub_line(&key)
    );
    let allowed = signers(&text);
    let signer = verify(&sig, HEAD, &allowed, now()).expect("verify");
    assert_eq!(signer.principals, ["*@example.com", "!mallory@example.com"]);
    for (identity, ok) in [
        ("alice@example.com", true),
        ("mallory@example.com", false),
        ("alice@example.org", false),
    ] {
        assert_eq!(signer.matches_principal(identity), ok, "{identity}");
        let out = keygen_verify(dir.path(), &text, identity, &sig, HEAD, &[], &[]);
        assert_eq!(out.status.success(), ok, "ssh-keygen -I {identity}");
    }
}

#[test]
fn patterns_match_as_in_openssh() {
    for (s, pattern, ok) in [
        ("alice@example.com", "alice@example.com", true),
        ("alice@example.com", "Alice@example.com", false),
        ("alice@example.com", "*@example.com", true),
        ("alice@example.com", "*", true),
        ("", "*", true),
        ("", "", true),
        ("a", "", false),
        ("alice@example.com", "?lice@*.com", true),
        ("alice@example.com", "?@example.com", false),
        ("alice@example.com", "a*e*e*m", true),
        ("alice@example.com", "a*e*e*x", false),
        ("aaa", "a*a*a", true),
        ("aa", "a*a*a", false),
        ("ålice", "?lice", true),
        ("alice@example.com", "*@*.org", false),
    ] {
        assert_eq!(pattern_matches(s, pattern), ok, "{s:?} ~ {pattern:?}");
    }
    let list = |s, l: &str| pattern_list_matches(s, l.split(','));
    assert!(list("alice@example.com", "bob@x,*@example.com"));
    assert!(!list("alice@example.com", "bob@x,carol@x"));
    assert!(!list("mallory@example.com", "*@example.com,!mallory@*"));
    assert!(!list("mallory@example.com", "!mallory@*,*@example.com"));
    assert!(!list("alice@example.com", "!mallory@*"));
    assert!(list("dossier-ledger", "git,dossier-*"));
}

/// The error message of parsing `text`.
fn parse_error(text: &str) -> String {
    match AllowedSigners::parse(text, "allowed_signers") {
        Ok(_) => panic!("parsed: {text:?}"),
        Err(err @ SigError::Parse { .. }) => err.to_string(),
        Err(other) => panic!("{other:?}"),
    }
}

#[test]
fn bad_lines_report_file_line_and_column() {
    let k = KEY;
    let cases: Vec<(String, &str)> = vec![
        (
            "alice".into(),
            "1:6: expected options or a public key after the principals",
        ),
        (
            "alice   ".into(),
            "1:9: expected options or a public key after the principals",
        ),
        (
            "alice ssh-ed25519 AAAAnotakey".into(),
            "1:7: expected a public key, such as `ssh-ed25519 AAAA...`",
        ),
        ("alice ssh-ed25519".into(), "1:7: expected a public key"),
        (
            format!("alice foo=\"x\" {k}"),
            "1:7: expected an option (cert-authority",
        ),
        (
            format!("alice no-touch-required {k}"),
            "1:7: expected an option",
        ),
        (
            format!("alice namespaces=git {k}"),
            "1:18: expected a '\"' to open the value of namespaces",
        ),
        (
            format!("alice namespaces=\"git {k}"),
            "1:18: expected a closing '\"' for this quote",
        ),
        (
            format!("alice namespaces=\"a\",namespaces=\"b\" {k}"),
            "1:22: expected at most one namespaces option",
        ),
        (
            format!("alice valid-after=\"2030\" {k}"),
            "1:20: expected the valid-after time as YYYYMMDD, YYYYMMDDHHMM or YYYYMMDDHHMMSS",
        ),
        (
            format!("alice valid-after=\"20300230Z\" {k}"),
            "1:20: expected the valid-after time",
        ),
        (
            format!("alice valid-before=\"2030010125\" {k}"),
            "1:21: expected the valid-before time",
        ),
        (
            format!("alice valid-before=\"19700101Z\" {k}"),
            "1:21: expected the valid-before time",
        ),
        (
            format!("alice valid-after=\"20300101Z\",valid-before=\"20300101Z\" {k}"),
            "1:44: expected a valid-before time later than the valid-after time",
        ),
        (
            format!("alice cert-authority, {k}"),
            "1:22: expected another option after ','",
        ),
        (
            format!("alice cert-authorityx {k}"),
            "1:21: expected ',' or a space after the option",
        ),
        (
            "alice namespaces=\"x\"".into(),
            "1:21: expected a public key after the options",
        ),
        (
            "alice namespaces=\"x\" ssh-ed25519 AAAA".into(),
            "1:22: expected a public key, such as",
        ),
        (
            format!("\"alice {k}"),
            "1:1: expected a closing '\"' for this quote",
        ),
        (format!("\"\" {k}"), "1:1: expected at least one principal"),
        (
            format!("\"alice\"x {k}"),
            "1:8: expected a space after the quoted principals",
        ),
        // Columns count characters, not bytes.
        (format!("ålice namespaces=git {k}"), "1:18: expected a '\"'"),
        (
            format!(
                "alice {}",
                k.replace("ssh-ed25519", "ssh-ed25519-cert-v01@openssh.com")
            ),
            "1:7: expected a public key",
        ),
    ];
    for (line, expected) in &cases {
        let message = parse_error(line);
        assert!(
            message.starts_with(&format!("allowed_signers:{expected}")),
            "{line:?}\n  got:      {message}\n  expected: allowed_signers:{expected}"
        );
    }
    // The line number counts comments, blank lines and CRLF line ends.
    let text = format!("# signers\r\n\r\nalice {k}\r\nbob namespaces=git {k}\r\n");
    assert!(
        parse_error(&text).starts_with("allowed_signers:4:16: "),
        "{}",
        parse_error(&text)
    );
}

#[test]
fn times_without_z_are_local_time_as_for_ssh_keygen() {
    let tokyo = TimeZone::get("Asia/Tokyo").expect("the tz database (Debian: tzdata)");
    for (value, seconds) in [
        ("20300101Z", 1_893_456_000),
        ("20300101z", 1_893_456_000),
        ("20300101UTC", 1_893_456_000),
        ("203001011230Z", 1_893_501_000),
        ("20300101123045Z", 1_893_501_045),
        ("20240229Z", 1_709_164_800),
        ("20300101", 1_893_423_600),
    ] {
        assert_eq!(parse_time(value, &tokyo), Some(seconds), "{value}");
    }
    for bad in [
        "",
        "Z",
        "UTC",
        "2030010",
        "203001011",
        "20300101T",
        "2030-1-01",
        "20231301Z",
        "20300101246000Z",
        "+0300101",
    ] {
        assert_eq!(parse_time(bad, &tokyo), None, "{bad:?}");
    }

    // ssh-keygen under TZ=Asia/Tokyo draws the same line.
    let dir = tempdir();
    let (key, sig, _) = alice(dir.path());
    let text = format!(
        "alice@example.com valid-after=\"20300101\" {}\n",
        pub_line(&key)
    );
    let allowed = AllowedSigners::parse_in(&text, "f", &tokyo).expect("parse");
    let at = 1_893_423_600;
    for (when, ok) in [(at - 1, false), (at, true)] {
        assert_eq!(verify(&sig, HEAD, &allowed, when).is_ok(), ok, "at {when}");
        let time = Timestamp::from_second(when)
            .expect("time")
            .strftime("%Y%m%d%H%M%SZ")
            .to_string();
        let out = keygen_verify(
            dir.path(),
            &text,
            "alice@example.com",
            &sig,
            HEAD,
            &["-O", &format!("verify-time={time}")],
            &[("TZ", "Asia/Tokyo")],
        );
        assert_eq!(out.status.success(), ok, "ssh-keygen at {time}");
    }
}
