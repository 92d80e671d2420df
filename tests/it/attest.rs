//! Who and when, end to end: `ledger sign` and `ledger timestamp` on a real project, checked
//! by `ledger verify` and `verify ARCHIVE` against an allowed-signers file and a CA, and by
//! `ssh-keygen -Y verify` and `openssl ts -verify`; the forgeries a reviewer would try are each
//! a finding.

use std::path::Path;
use std::process::Command;

use base64::Engine as _;

use super::harness::{Output, Project, run_in};
use super::tsa_server::{Options, TestTsa};

fn dossier(p: &Project, args: &[&str]) -> Output {
    p.run(args)
}

fn ok(p: &Project, args: &[&str]) -> Output {
    let out = dossier(p, args);
    assert_eq!(
        out.code, 0,
        "dossier {args:?}\n{}{}",
        out.stdout, out.stderr
    );
    out
}

/// `dossier init`, frozen and run: a ledger with a freeze and a checkpoint.
fn project() -> Project {
    let p = Project::empty();
    let out = run_in(p.path(), &["init"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    ok(&p, &["freeze", "main", "--yes"]);
    ok(&p, &["run", "-q"]);
    p
}

fn keygen(dir: &Path, name: &str, kind: &[&str]) -> std::path::PathBuf {
    let path = dir.join(name);
    let out = Command::new("ssh-keygen")
        .args(["-q", "-N", "", "-C", name])
        .args(kind)
        .arg("-f")
        .arg(&path)
        .output()
        .expect("ssh-keygen");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    path
}

fn entries(p: &Project) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p.join("dossier.ledger"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Rewrites the last entry of the ledger with `edit`, recomputing its whole-entry digest (a
/// consistent forgery: nothing after it could catch it).
fn forge_last(p: &Project, edit: impl FnOnce(&mut serde_json::Value)) {
    let text = std::fs::read_to_string(p.join("dossier.ledger")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut v: serde_json::Value = serde_json::from_str(lines.last().unwrap()).unwrap();
    edit(&mut v);
    let mut entry: dossier::ledger::chain::Entry = serde_json::from_value(v).unwrap();
    entry.digest = entry.whole_digest();
    *lines.last_mut().unwrap() =
        String::from_utf8(dossier::base::canonical::bytes(&entry)).unwrap();
    std::fs::write(p.join("dossier.ledger"), lines.join("\n") + "\n").unwrap();
}

#[test]
fn a_head_signed_by_dossier_verifies_with_ssh_keygen_and_an_unknown_key_is_a_finding() {
    let p = project();
    let keys = tempfile::tempdir().unwrap();
    let alice = keygen(keys.path(), "alice", &["-t", "ed25519"]);
    let bob = keygen(keys.path(), "bob", &["-t", "ecdsa", "-b", "256"]);
    let out = ok(&p, &["ledger", "sign", "--key", alice.to_str().unwrap()]);
    assert!(out.stderr.starts_with("signed head "), "{}", out.stderr);
    ok(&p, &["ledger", "sign", "--key", bob.to_str().unwrap()]);
    let allowed = keys.path().join("allowed_signers");
    let pubkey = |k: &Path| std::fs::read_to_string(k.with_extension("pub")).unwrap();
    std::fs::write(
        &allowed,
        format!(
            "alice@example.org {}bob@example.org namespaces=\"dossier-ledger\" {}",
            pubkey(&alice),
            pubkey(&bob)
        ),
    )
    .unwrap();
    let verified = ok(
        &p,
        &[
            "ledger",
            "verify",
            "--allowed-signers",
            allowed.to_str().unwrap(),
        ],
    );
    let e = entries(&p);
    let n = e.len();
    assert!(
        verified.stderr.contains(&format!(
            "signed: entry {} (the head at entry {}) by alice@example.org",
            n - 1,
            n - 2
        )),
        "{}",
        verified.stderr
    );
    assert!(
        verified.stderr.contains("by bob@example.org"),
        "{}",
        verified.stderr
    );
    // ssh-keygen accepts dossier's signatures, over the head's 64 hex characters.
    for (entry, who) in [
        (&e[n - 2], "alice@example.org"),
        (&e[n - 1], "bob@example.org"),
    ] {
        let sig = keys.path().join("head.sig");
        std::fs::write(&sig, entry["signature"].as_str().unwrap()).unwrap();
        let mut child = Command::new("ssh-keygen")
            .args(["-Y", "verify", "-n", "dossier-ledger", "-I", who, "-f"])
            .arg(&allowed)
            .arg("-s")
            .arg(&sig)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        use std::io::Write as _;
        child
            .stdin
            .take()
            .unwrap()
            .write_all(entry["prev"].as_str().unwrap().as_bytes())
            .unwrap();
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // A file that does not allow bob: his signature is a finding, named by entry.
    let only_alice = keys.path().join("only_alice");
    std::fs::write(&only_alice, format!("alice@example.org {}", pubkey(&alice))).unwrap();
    let out = dossier(
        &p,
        &[
            "ledger",
            "verify",
            "--allowed-signers",
            only_alice.to_str().unwrap(),
        ],
    );
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains(&format!(
            "entry {n}: its signature of entry {}'s hash is valid, but not by a signer you allow",
            n - 1
        )) && out.stderr.contains("NOT ALLOWED signer: entry"),
        "{}",
        out.stderr
    );
    // The release says the same; and without the file, who signed is said unchecked.
    let archive = p.join("release.tar");
    ok(&p, &["pack", "--out", archive.to_str().unwrap()]);
    let out = run_in(
        p.path(),
        &[
            "verify",
            archive.to_str().unwrap(),
            "--allowed-signers",
            only_alice.to_str().unwrap(),
        ],
    );
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(out.stderr.contains("error[attestation]"), "{}", out.stderr);
    let out = run_in(p.path(), &["verify", archive.to_str().unwrap()]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr.contains("not checked against allowed signers"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_key_s_validity_is_judged_now_not_at_the_entry_s_own_claimed_time() {
    let p = project();
    let keys = tempfile::tempdir().unwrap();
    let dana = keygen(keys.path(), "dana", &["-t", "ed25519"]);
    ok(&p, &["ledger", "sign", "--key", dana.to_str().unwrap()]);
    let pubkey = std::fs::read_to_string(dana.with_extension("pub")).unwrap();
    let expired = keys.path().join("expired");
    std::fs::write(
        &expired,
        format!("dana@example.org valid-before=\"20200101\" {pubkey}"),
    )
    .unwrap();
    let verify = |p: &Project| {
        dossier(
            p,
            &[
                "ledger",
                "verify",
                "--allowed-signers",
                expired.to_str().unwrap(),
            ],
        )
    };
    let out = verify(&p);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(out.stderr.contains("NOT ALLOWED signer"), "{}", out.stderr);
    // Back-dating the entry (its digest recomputed) changes nothing: its `at` is the author's.
    forge_last(&p, |e| {
        e["at"] = serde_json::json!("2019-06-01T00:00:00.000000Z")
    });
    let out = verify(&p);
    assert!(out.stderr.contains("NOT ALLOWED signer"), "{}", out.stderr);
    // A `namespace` field that is not dossier's is a bad signature entry.
    forge_last(&p, |e| e["namespace"] = serde_json::json!("git"));
    let out = dossier(&p, &["ledger", "verify"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("its `namespace` is `git`"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_signature_made_by_ssh_keygen_is_accepted_in_a_sign_entry() {
    let p = project();
    let keys = tempfile::tempdir().unwrap();
    let carol = keygen(keys.path(), "carol", &["-t", "rsa", "-b", "2048"]);
    // dossier signs; then the signature is replaced by ssh-keygen's own over the same head.
    ok(&p, &["ledger", "sign", "--key", carol.to_str().unwrap()]);
    let head = entries(&p).last().unwrap()["prev"]
        .as_str()
        .unwrap()
        .to_owned();
    let msg = keys.path().join("head");
    std::fs::write(&msg, &head).unwrap();
    let out = Command::new("ssh-keygen")
        .args(["-Y", "sign", "-n", "dossier-ledger", "-f"])
        .arg(&carol)
        .arg(&msg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs = std::fs::read_to_string(keys.path().join("head.sig")).unwrap();
    forge_last(&p, |e| e["signature"] = serde_json::json!(theirs));
    let allowed = keys.path().join("allowed");
    let pubkey = std::fs::read_to_string(carol.with_extension("pub")).unwrap();
    std::fs::write(&allowed, format!("carol@example.org {pubkey}")).unwrap();
    let out = ok(
        &p,
        &[
            "ledger",
            "verify",
            "--allowed-signers",
            allowed.to_str().unwrap(),
        ],
    );
    assert!(
        out.stderr.contains("by carol@example.org"),
        "{}",
        out.stderr
    );
    assert!(entries(&p).last().unwrap()["signature"] == theirs.as_str());
}

#[test]
fn a_timestamp_from_a_real_tsa_is_trusted_by_dossier_and_openssl_and_forgeries_are_findings() {
    let tsa = TestTsa::start(Options::rsa());
    let p = project();
    let out = ok(&p, &["ledger", "timestamp", "--tsa", &tsa.url]);
    assert!(
        out.stderr.starts_with("timestamped head "),
        "{}",
        out.stderr
    );
    let ca = tsa.ca_pem.to_str().unwrap().to_owned();
    let out = ok(&p, &["ledger", "verify", "--tsa-ca", &ca]);
    let e = entries(&p);
    let n = e.len();
    assert!(
        out.stderr
            .contains(&format!("timestamped: entries 1–{} existed before", n - 1)),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("trusted)"), "{}", out.stderr);
    // A CA file that is not PEM is the reviewer's mistake, said as such (exit 2), not the
    // release's.
    let out = dossier(&p, &["ledger", "verify", "--tsa-ca", "dossier.yaml"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("`--tsa-ca` `dossier.yaml`: the CA certificates could not be read"),
        "{}",
        out.stderr
    );
    // Without the CA the token's time is said, and said not trusted.
    let out = ok(&p, &["ledger", "verify"]);
    assert!(out.stderr.contains("not trusted"), "{}", out.stderr);
    // openssl accepts the token dossier stored, for the head it covers.
    let last = e.last().unwrap();
    let token = base64::engine::general_purpose::STANDARD
        .decode(last["token"].as_str().unwrap())
        .unwrap();
    let covered: [u8; 32] = hex::decode(last["prev"].as_str().unwrap())
        .unwrap()
        .try_into()
        .unwrap();
    let (accepted, why) = tsa.openssl_verify(&token, &covered, &tsa.ca_pem);
    assert!(accepted, "{why}");
    // The release: trusted with the CA, each entry proven before the token's time.
    let archive = p.join("release.tar");
    ok(&p, &["pack", "--out", archive.to_str().unwrap()]);
    let out = run_in(
        p.path(),
        &[
            "verify",
            archive.to_str().unwrap(),
            "--tsa-ca",
            &ca,
            "--json",
        ],
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let report: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(
        report["attestations"]["timestamps"][0]["verdict"],
        "trusted"
    );
    assert_eq!(
        report["attestations"]["proven_before"]["1"][0],
        last["gen_time"]
    );
    // A TSA certificate from another CA: a finding.
    let other = tsa.other_ca_pem.to_str().unwrap();
    let out = dossier(&p, &["ledger", "verify", "--tsa-ca", other]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains(&format!("entry {n}: its time-stamp token")),
        "{}",
        out.stderr
    );
    let out = run_in(
        p.path(),
        &["verify", archive.to_str().unwrap(), "--tsa-ca", other],
    );
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(out.stderr.contains("error[attestation]"), "{}", out.stderr);

    // The token with one changed byte (the entry's digest recomputed): a finding.
    let mut flipped = token.clone();
    let i = flipped.len() / 2;
    flipped[i] ^= 0x01;
    let b64 = base64::engine::general_purpose::STANDARD.encode(&flipped);
    let saved = std::fs::read(p.join("dossier.ledger")).unwrap();
    forge_last(&p, |e| e["token"] = serde_json::json!(b64));
    let out = dossier(&p, &["ledger", "verify", "--tsa-ca", &ca]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains(&format!("entry {n}: its time-stamp token")),
        "{}",
        out.stderr
    );
    std::fs::write(p.join("dossier.ledger"), &saved).unwrap();

    // A genuine token for another hash: a finding that says so.
    let other_head = [7u8; 32];
    let (req, nonce) = dossier::ledger::tsa::request(&other_head).unwrap();
    let reply = dossier::ledger::tsa::post(&tsa.url, &req).unwrap();
    let (wrong, info) = dossier::ledger::tsa::accept_reply(&reply, &other_head, nonce).unwrap();
    let b64 = base64::engine::general_purpose::STANDARD.encode(&wrong);
    forge_last(&p, |e| {
        e["token"] = serde_json::json!(b64);
        e["gen_time"] = serde_json::json!(info.gen_time);
    });
    let out = dossier(&p, &["ledger", "verify", "--tsa-ca", &ca]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(out.stderr.contains("another hash"), "{}", out.stderr);
    std::fs::write(p.join("dossier.ledger"), &saved).unwrap();
    ok(&p, &["ledger", "verify", "--tsa-ca", &ca]);
}

#[test]
fn a_claimed_time_later_than_a_trusted_time_covering_it_is_a_finding() {
    use dossier::ledger::chain::{Kind, Ledger};
    let tsa = TestTsa::start(Options::rsa());
    let p = project();
    // The author's clock ran an hour fast: the next entry claims a time an hour ahead.
    let mut ledger = Ledger::load(p.path()).unwrap();
    let ahead = std::time::SystemTime::now() + std::time::Duration::from_secs(3600);
    let clock = dossier::base::clock::FakeClock::at(
        ahead
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_secs(),
    );
    let body = std::collections::BTreeMap::from([("path".to_owned(), serde_json::json!("x"))]);
    ledger
        .append(
            p.path(),
            &clock,
            &dossier::ledger::git::NoGit,
            Kind::Record,
            "late",
            "00".repeat(32),
            body,
        )
        .unwrap();
    // The TSA's clock is right: it stamps that head now.
    let e = dossier::ledger::attest::timestamp(
        p.path(),
        &mut ledger,
        &clock,
        &dossier::ledger::git::NoGit,
        &tsa.url,
    )
    .unwrap()
    .0;
    // Without the CA it is said, not a finding.
    let out = dossier(&p, &["ledger", "verify"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr
            .contains(&format!("entry {} claims `at`", e.seq - 1))
            && out.stderr.contains("pass `--tsa-ca` to judge it"),
        "{}",
        out.stderr
    );
    let ca = tsa.ca_pem.to_str().unwrap();
    let out = dossier(&p, &["ledger", "verify", "--tsa-ca", ca]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains(&format!("entry {}: it claims `at`", e.seq - 1))
            && out
                .stderr
                .contains(&format!("the trusted time of timestamp entry {}", e.seq)),
        "{}",
        out.stderr
    );
}
