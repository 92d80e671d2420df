//! A test time-stamping authority: a PKI made with the real `openssl` CLI in a tempdir and an
//! HTTP server on 127.0.0.1 that answers each POSTed `TimeStampReq` with
//! `openssl ts -reply`.
//!
//! Reusable by any integration test: `mod tsa_server;` (this file is `tests/tsa_server/mod.rs`,
//! so cargo does not build it as a test of its own). It needs `/usr/bin/openssl` (OpenSSL 3)
//! and the `tempfile` dev-dependency; nothing else.
//!
//! ```ignore
//! let tsa = TestTsa::start(Options::rsa());
//! let reply = tsa::post(&tsa.url, &request_der)?;       // the module under test
//! std::fs::read(&tsa.ca_pem)                            // the root CA, PEM
//! ```
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The OpenSSL binary used.
pub const OPENSSL: &str = "/usr/bin/openssl";

/// The TSA policy the test TSA stamps under.
pub const POLICY: &str = "1.2.3.4.1";

/// The key type of the CAs and the TSA.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyKind {
    /// RSA 2048.
    Rsa,
    /// ECDSA P-256.
    EcP256,
    /// ECDSA P-384.
    EcP384,
}

impl KeyKind {
    fn newkey_args(self) -> Vec<&'static str> {
        match self {
            KeyKind::Rsa => vec!["-newkey", "rsa:2048"],
            KeyKind::EcP256 => vec!["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256"],
            KeyKind::EcP384 => vec!["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-384"],
        }
    }
}

/// Where the TSA certificate's issuer is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Chain {
    /// Root CA → TSA.
    Direct,
    /// Root CA → intermediate CA → TSA, the intermediate carried in each token
    /// (`certs` in the TSA config).
    IntermediateInToken,
    /// Root CA → intermediate CA → TSA, the intermediate not in the tokens (give
    /// `intermediate_pem` with the root to verify).
    IntermediateNotCarried,
}

/// How the test TSA is made.
#[derive(Clone, Debug)]
pub struct Options {
    /// The key type of the CAs and the TSA.
    pub key: KeyKind,
    /// The chain above the TSA certificate.
    pub chain: Chain,
    /// The message digests the TSA accepts (`digests` in its config): leave out sha256 to make
    /// it reject our requests (status rejection, failInfo badAlg).
    pub digests: &'static str,
    /// `signer_digest` of the TSA config.
    pub signer_digest: &'static str,
    /// Validity of the TSA certificate in days (0: it expires the second it is made).
    pub tsa_days: u32,
}

impl Options {
    /// RSA, direct chain, sha256 accepted.
    pub fn rsa() -> Self {
        Options {
            key: KeyKind::Rsa,
            chain: Chain::Direct,
            digests: "sha256, sha384, sha512",
            signer_digest: "sha256",
            tsa_days: 365,
        }
    }

    /// The same with another key type.
    pub fn with_key(key: KeyKind) -> Self {
        Options { key, ..Self::rsa() }
    }
}

/// The extensions of a proper TSA certificate (RFC 3161 §2.3).
pub const TSA_EXTENSIONS: &str = "basicConstraints = critical,CA:FALSE\n\
     keyUsage = critical,digitalSignature,nonRepudiation\n\
     extendedKeyUsage = critical,timeStamping\n\
     subjectKeyIdentifier = hash\n\
     authorityKeyIdentifier = keyid\n";

const CA_EXTENSIONS: &str = "basicConstraints = critical,CA:TRUE\n\
     keyUsage = critical,keyCertSign,cRLSign\n\
     subjectKeyIdentifier = hash\n";

/// A key and certificate that re-sign tokens ([`TestTsa::make_signer`]).
pub struct Signer {
    /// Its name (file names in the tempdir).
    pub name: String,
    /// Its certificate (PEM).
    pub cert: PathBuf,
    /// Its key (PEM).
    pub key: PathBuf,
}

/// A running test TSA. Dropping it stops the server.
pub struct TestTsa {
    /// The tempdir holding the keys, certificates, config, requests and replies.
    pub dir: tempfile::TempDir,
    /// `http://127.0.0.1:PORT/`.
    pub url: String,
    /// The root CA certificate (PEM).
    pub ca_pem: PathBuf,
    /// The root CA's key (PEM).
    pub ca_key: PathBuf,
    /// The intermediate CA certificate (PEM), if `chain` has one.
    pub intermediate_pem: Option<PathBuf>,
    /// The intermediate CA's key.
    pub intermediate_key: Option<PathBuf>,
    /// The TSA certificate (PEM).
    pub tsa_pem: PathBuf,
    /// The TSA's key (PEM).
    pub tsa_key: PathBuf,
    /// Another root CA, unrelated to the TSA (PEM).
    pub other_ca_pem: PathBuf,
    /// The config for `openssl ts -reply`.
    pub config: PathBuf,
    /// The options it was made with.
    pub options: Options,
    requests: Arc<AtomicUsize>,
    stop: Arc<AtomicBool>,
    port: u16,
    thread: Option<JoinHandle<()>>,
}

/// Runs openssl with `args` in `dir`; panics with its stderr if it fails (test set-up).
pub fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new(OPENSSL)
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run /usr/bin/openssl");
    assert!(
        out.status.success(),
        "openssl {} failed: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A self-signed CA `name` (files `name.pem`, `name.key` in `dir`), valid ten years.
pub fn make_root(dir: &Path, name: &str, cn: &str, key: KeyKind) -> (PathBuf, PathBuf) {
    make_root_days(dir, name, cn, key, 3650)
}

/// [`make_root`] valid for `days` (0: it expires the second it is made).
pub fn make_root_days(
    dir: &Path,
    name: &str,
    cn: &str,
    key: KeyKind,
    days: u32,
) -> (PathBuf, PathBuf) {
    let ext = dir.join(format!("{name}.ext"));
    std::fs::write(&ext, format!("[v3]\n{CA_EXTENSIONS}")).expect("write ext");
    let (pem, key_path, csr) = (
        format!("{name}.pem"),
        format!("{name}.key"),
        format!("{name}.csr"),
    );
    let subj = format!("/CN={cn}/O=dossier tests");
    let mut args = vec!["req", "-new", "-nodes"];
    args.extend(key.newkey_args());
    args.extend(["-keyout", &key_path, "-out", &csr, "-subj", &subj]);
    openssl(dir, &args);
    // Self-signed by `x509 -req -signkey` (`req -x509` refuses `-days 0`).
    let (serial, days) = (format!("0x{:x}", serial_counter()), days.to_string());
    openssl(
        dir,
        &[
            "x509",
            "-req",
            "-in",
            &csr,
            "-signkey",
            &key_path,
            "-set_serial",
            &serial,
            "-days",
            &days,
            "-extfile",
            ext.to_str().expect("utf-8 path"),
            "-extensions",
            "v3",
            "-out",
            &pem,
        ],
    );
    (dir.join(pem), dir.join(key_path))
}

/// A certificate `name` for a new key, issued by `issuer` (`.pem`/`.key`) with the
/// extensions `extensions` (x509v3_config lines), valid for `days`.
pub fn make_cert(
    dir: &Path,
    name: &str,
    cn: &str,
    key: KeyKind,
    issuer: (&Path, &Path),
    extensions: &str,
    days: u32,
) -> (PathBuf, PathBuf) {
    let (pem, key_path, csr) = (
        format!("{name}.pem"),
        format!("{name}.key"),
        format!("{name}.csr"),
    );
    let subj = format!("/CN={cn}/O=dossier tests");
    let mut args = vec!["req", "-new", "-nodes"];
    args.extend(key.newkey_args());
    args.extend(["-keyout", &key_path, "-out", &csr, "-subj", &subj]);
    openssl(dir, &args);
    let ext = dir.join(format!("{name}.ext"));
    std::fs::write(&ext, format!("[v3]\n{extensions}")).expect("write ext");
    let serial = format!("0x{:x}", serial_counter());
    let days = days.to_string();
    openssl(
        dir,
        &[
            "x509",
            "-req",
            "-in",
            &csr,
            "-CA",
            issuer.0.to_str().expect("utf-8 path"),
            "-CAkey",
            issuer.1.to_str().expect("utf-8 path"),
            "-set_serial",
            &serial,
            "-days",
            &days,
            "-extfile",
            ext.to_str().expect("utf-8 path"),
            "-extensions",
            "v3",
            "-out",
            &pem,
        ],
    );
    (dir.join(pem), dir.join(key_path))
}

fn serial_counter() -> u64 {
    static NEXT: AtomicUsize = AtomicUsize::new(0x1000);
    NEXT.fetch_add(1, Ordering::Relaxed) as u64
}

impl TestTsa {
    /// Makes the PKI and starts the server.
    pub fn start(options: Options) -> Self {
        let dir = tempfile::tempdir().expect("tempdir");
        let d = dir.path();
        let key = options.key;
        let (ca_pem, ca_key) = make_root(d, "ca", "Test Root CA", key);
        let (other_ca_pem, _) = make_root(d, "other-ca", "Other Root CA", key);
        let (intermediate_pem, intermediate_key, issuer) = match options.chain {
            Chain::Direct => (None, None, (ca_pem.clone(), ca_key.clone())),
            Chain::IntermediateInToken | Chain::IntermediateNotCarried => {
                let ext = format!("{CA_EXTENSIONS}authorityKeyIdentifier = keyid\n");
                let (p, k) = make_cert(
                    d,
                    "intermediate",
                    "Test Intermediate CA",
                    key,
                    (&ca_pem, &ca_key),
                    &ext,
                    1825,
                );
                (Some(p.clone()), Some(k.clone()), (p, k))
            }
        };
        let (tsa_pem, tsa_key) = make_cert(
            d,
            "tsa",
            "Test TSA",
            key,
            (&issuer.0, &issuer.1),
            TSA_EXTENSIONS,
            options.tsa_days,
        );
        std::fs::write(d.join("tsaserial"), "01\n").expect("write serial");
        let certs_line = match (options.chain, &intermediate_pem) {
            (Chain::IntermediateInToken, Some(p)) => format!("certs = {}\n", p.display()),
            _ => String::new(),
        };
        let config = d.join("tsa.cnf");
        std::fs::write(
            &config,
            format!(
                "[ tsa ]\n\
                 default_tsa = tsa_config\n\
                 [ tsa_config ]\n\
                 serial = {serial}\n\
                 crypto_device = builtin\n\
                 signer_cert = {cert}\n\
                 {certs_line}\
                 signer_key = {key}\n\
                 signer_digest = {signer_digest}\n\
                 default_policy = {POLICY}\n\
                 other_policies = 1.2.3.4.5\n\
                 digests = {digests}\n\
                 accuracy = secs:1, millisecs:500, microsecs:100\n\
                 clock_precision_digits = 0\n\
                 ordering = yes\n\
                 tsa_name = yes\n\
                 ess_cert_id_chain = no\n\
                 ess_cert_id_alg = sha256\n",
                serial = d.join("tsaserial").display(),
                cert = tsa_pem.display(),
                key = tsa_key.display(),
                signer_digest = options.signer_digest,
                digests = options.digests,
            ),
        )
        .expect("write tsa.cnf");

        let listener = TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
        let port = listener.local_addr().expect("local addr").port();
        let stop = Arc::new(AtomicBool::new(false));
        let requests = Arc::new(AtomicUsize::new(0));
        let thread = {
            let (stop, requests) = (stop.clone(), requests.clone());
            let (dir, config) = (d.to_path_buf(), config.clone());
            std::thread::spawn(move || {
                for stream in listener.incoming() {
                    if stop.load(Ordering::SeqCst) {
                        break;
                    }
                    let Ok(stream) = stream else { continue };
                    let n = requests.fetch_add(1, Ordering::SeqCst);
                    // A failed exchange is the client's problem: the test sees it.
                    let _ = serve(stream, &dir, &config, n);
                }
            })
        };
        TestTsa {
            dir,
            url: format!("http://127.0.0.1:{port}/"),
            ca_pem,
            ca_key,
            intermediate_pem,
            intermediate_key,
            tsa_pem,
            tsa_key,
            other_ca_pem,
            config,
            options,
            requests,
            stop,
            port,
            thread: Some(thread),
        }
    }

    /// How many HTTP requests the server has taken.
    pub fn requests(&self) -> usize {
        self.requests.load(Ordering::SeqCst)
    }

    /// A path in the TSA's tempdir.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// A new signer `name` for [`TestTsa::resign`]: a new key and a certificate for it,
    /// issued by the root CA, with subject `CN=<cn>,O=dossier tests` and `extensions`
    /// (x509v3_config lines, e.g. [`TSA_EXTENSIONS`] or some without the timeStamping EKU).
    /// Make it before the token it will re-sign: its validity starts now, and a token's
    /// genTime must fall in it.
    pub fn make_signer(&self, name: &str, cn: &str, extensions: &str) -> Signer {
        self.make_signer_by(name, cn, extensions, (&self.ca_pem, &self.ca_key))
    }

    /// [`TestTsa::make_signer`] with another issuer (certificate and key, PEM).
    pub fn make_signer_by(
        &self,
        name: &str,
        cn: &str,
        extensions: &str,
        issuer: (&Path, &Path),
    ) -> Signer {
        let (cert, key) = make_cert(
            self.dir.path(),
            name,
            cn,
            self.options.key,
            issuer,
            extensions,
            365,
        );
        Signer {
            name: name.to_string(),
            cert,
            key,
        }
    }

    /// Re-signs the TSTInfo of `token` (DER) with `openssl cms -sign` as `signer`: an ESS
    /// signing-certificate-v2 attribute (`-cades`), digest sha256, the signer's certificate
    /// included; `extra` adds arguments (e.g. `-keyopt rsa_padding_mode:pss`). Returns the new
    /// token (DER), also written to `<name>.der` in the tempdir.
    pub fn resign(&self, token: &[u8], signer: &Signer, extra: &[&str]) -> Vec<u8> {
        let d = self.dir.path();
        let name = &signer.name;
        let token_path = d.join(format!("{name}-orig.der"));
        std::fs::write(&token_path, token).expect("write token");
        let tst = format!("{name}-tst.der");
        // The encapsulated TSTInfo, without checking anything.
        openssl(
            d,
            &[
                "cms",
                "-verify",
                "-noverify",
                "-nosigs",
                "-inform",
                "DER",
                "-in",
                token_path.to_str().expect("utf-8 path"),
                "-out",
                &tst,
            ],
        );
        let out = format!("{name}.der");
        let mut args = vec![
            "cms",
            "-sign",
            "-binary",
            "-nodetach",
            "-cades",
            "-nosmimecap",
            "-md",
            "sha256",
            "-econtent_type",
            "1.2.840.113549.1.9.16.1.4",
            "-in",
            &tst,
            "-signer",
            signer.cert.to_str().expect("utf-8 path"),
            "-inkey",
            signer.key.to_str().expect("utf-8 path"),
            "-outform",
            "DER",
            "-out",
            &out,
        ];
        args.extend_from_slice(extra);
        openssl(d, &args);
        std::fs::read(d.join(out)).expect("read re-signed token")
    }

    /// Runs `openssl ts -verify` on `token` (DER) for the SHA-256 `digest` with `cafile` as
    /// `-CAfile` and the TSA certificate as `-untrusted`; returns whether it exited 0, and its
    /// output.
    pub fn openssl_verify(&self, token: &[u8], digest: &[u8; 32], cafile: &Path) -> (bool, String) {
        self.openssl_verify_with(token, digest, cafile, &self.tsa_pem)
    }

    /// [`TestTsa::openssl_verify`] with another `-untrusted` certificate (a re-signer's).
    pub fn openssl_verify_with(
        &self,
        token: &[u8],
        digest: &[u8; 32],
        cafile: &Path,
        untrusted: &Path,
    ) -> (bool, String) {
        let d = self.dir.path();
        let n = self.requests.fetch_add(0, Ordering::SeqCst);
        let token_path = d.join(format!("verify-{n}-{}.der", serial_counter()));
        std::fs::write(&token_path, token).expect("write token");
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        let out = Command::new(OPENSSL)
            .args(["ts", "-verify", "-token_in", "-in"])
            .arg(&token_path)
            .args(["-digest", &hex, "-CAfile"])
            .arg(cafile)
            .arg("-untrusted")
            .arg(untrusted)
            .output()
            .expect("run openssl ts -verify");
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        (out.status.success(), text)
    }
}

impl Drop for TestTsa {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wake the accept loop.
        let _ = TcpStream::connect(("127.0.0.1", self.port));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Answers one HTTP request on `stream`: a POST with a `TimeStampReq` body gets
/// `openssl ts -reply`'s reply; anything else a 400 or 500.
fn serve(stream: TcpStream, dir: &Path, config: &Path, n: usize) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    stream.set_write_timeout(Some(Duration::from_secs(10)))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut request_line = String::new();
    reader.read_line(&mut request_line)?;
    let mut content_length = None;
    let mut content_type = String::new();
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line)? == 0 {
            break;
        }
        let line = line.trim_end();
        if line.is_empty() {
            break;
        }
        if let Some((name, value)) = line.split_once(':') {
            let value = value.trim();
            if name.eq_ignore_ascii_case("content-length") {
                content_length = value.parse::<usize>().ok();
            } else if name.eq_ignore_ascii_case("content-type") {
                content_type = value.to_string();
            }
        }
    }
    let mut stream = stream;
    let Some(len) = content_length.filter(|l| *l <= 1 << 20) else {
        return respond(
            &mut stream,
            "400 Bad Request",
            "text/plain",
            b"need Content-Length",
        );
    };
    if !request_line.starts_with("POST ") || content_type != "application/timestamp-query" {
        return respond(
            &mut stream,
            "400 Bad Request",
            "text/plain",
            b"need a POST of application/timestamp-query",
        );
    }
    let mut body = vec![0; len];
    reader.read_exact(&mut body)?;
    let (query, reply) = (
        dir.join(format!("req-{n}.der")),
        dir.join(format!("resp-{n}.der")),
    );
    std::fs::write(&query, &body)?;
    let out = Command::new(OPENSSL)
        .args(["ts", "-reply", "-config"])
        .arg(config)
        .arg("-queryfile")
        .arg(&query)
        .arg("-out")
        .arg(&reply)
        .output()?;
    if !out.status.success() {
        return respond(
            &mut stream,
            "500 Internal Server Error",
            "text/plain",
            &out.stderr,
        );
    }
    let bytes = std::fs::read(&reply)?;
    respond(&mut stream, "200 OK", "application/timestamp-reply", &bytes)
}

fn respond(
    stream: &mut TcpStream,
    status: &str,
    content_type: &str,
    body: &[u8],
) -> std::io::Result<()> {
    write!(
        stream,
        "HTTP/1.1 {status}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    stream.write_all(body)?;
    stream.flush()?;
    let _ = stream.shutdown(Shutdown::Write);
    Ok(())
}

/// A one-shot HTTP server answering every request with `status`, `content_type` and `body`
/// (for the client's error paths). Returns its URL; the thread ends after `count` requests.
pub fn canned_server(
    status: &'static str,
    content_type: &'static str,
    body: Vec<u8>,
    count: usize,
) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    let port = listener.local_addr().expect("local addr").port();
    std::thread::spawn(move || {
        for stream in listener.incoming().take(count) {
            let Ok(mut stream) = stream else { continue };
            let _ = stream.set_read_timeout(Some(Duration::from_secs(10)));
            // Read the request head and body (by Content-Length) before answering.
            let mut reader = BufReader::new(match stream.try_clone() {
                Ok(s) => s,
                Err(_) => continue,
            });
            let mut len = 0usize;
            loop {
                let mut line = String::new();
                if reader.read_line(&mut line).unwrap_or(0) == 0 || line.trim_end().is_empty() {
                    break;
                }
                if let Some((k, v)) = line.split_once(':')
                    && k.eq_ignore_ascii_case("content-length")
                {
                    len = v.trim().parse().unwrap_or(0);
                }
            }
            let mut sink = vec![0; len.min(1 << 20)];
            let _ = reader.read_exact(&mut sink);
            let _ = respond(&mut stream, status, content_type, &body);
        }
    });
    format!("http://127.0.0.1:{port}/")
}
