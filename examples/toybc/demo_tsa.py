#!/usr/bin/env python3
"""A throwaway RFC 3161 time-stamping authority on 127.0.0.1, for the example's history.

The example campaign's history ends with `dossier ledger timestamp --tsa URL`. A real release
would ask a public authority (for instance https://freetsa.org/tsr); this machine has no
network, so `history.sh` starts this one: a root CA and a TSA certificate made with the
`openssl` CLI in a temporary directory, and an HTTP server that answers each POSTed
TimeStampReq with `openssl ts -reply`. The CA certificate is written to CA_OUT (the example
ships it as `examples/toybc/demo-tsa-ca.pem`, so a reviewer can run `dossier verify ARCHIVE
--tsa-ca examples/toybc/demo-tsa-ca.pem`); the keys vanish with the directory. Trusting this
CA means trusting whoever ran the history, which is exactly what a public TSA removes: it is a
demonstration of the mechanism, not a trusted time.

    python3 examples/toybc/demo_tsa.py CA_OUT    (prints the URL, then serves until killed)
"""

import http.server
import os
import subprocess
import sys
import tempfile

TSA_EXT = """[v3]
basicConstraints = critical,CA:FALSE
keyUsage = critical,digitalSignature,nonRepudiation
extendedKeyUsage = critical,timeStamping
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid
"""
CA_EXT = """[v3]
basicConstraints = critical,CA:TRUE
keyUsage = critical,keyCertSign,cRLSign
subjectKeyIdentifier = hash
"""


def openssl(d, *args):
    subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True)


def make_pki(d):
    with open(os.path.join(d, "ca.ext"), "w") as f:
        f.write(CA_EXT)
    with open(os.path.join(d, "tsa.ext"), "w") as f:
        f.write(TSA_EXT)
    openssl(d, "req", "-new", "-nodes", "-newkey", "rsa:2048", "-keyout", "ca.key",
            "-out", "ca.csr", "-subj", "/CN=dossier example demo CA (not a trusted authority)")
    openssl(d, "x509", "-req", "-in", "ca.csr", "-signkey", "ca.key", "-days", "3650",
            "-set_serial", "1", "-extfile", "ca.ext", "-extensions", "v3", "-out", "ca.pem")
    openssl(d, "req", "-new", "-nodes", "-newkey", "rsa:2048", "-keyout", "tsa.key",
            "-out", "tsa.csr", "-subj", "/CN=dossier example demo TSA")
    openssl(d, "x509", "-req", "-in", "tsa.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
            "-days", "3650", "-set_serial", "2", "-extfile", "tsa.ext", "-extensions", "v3",
            "-out", "tsa.pem")
    with open(os.path.join(d, "serial"), "w") as f:
        f.write("01\n")
    with open(os.path.join(d, "tsa.cnf"), "w") as f:
        f.write(f"""[ tsa ]
default_tsa = tsa_config
[ tsa_config ]
serial = {d}/serial
crypto_device = builtin
signer_cert = {d}/tsa.pem
signer_key = {d}/tsa.key
signer_digest = sha256
default_policy = 1.2.3.4.1
digests = sha256, sha384, sha512
accuracy = secs:1
ordering = yes
tsa_name = yes
ess_cert_id_chain = no
ess_cert_id_alg = sha256
""")


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    d = tempfile.mkdtemp(prefix="demo-tsa-")
    make_pki(d)
    with open(os.path.join(d, "ca.pem"), "rb") as src, open(sys.argv[1], "wb") as dst:
        dst.write(src.read())

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_POST(self):
            body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
            req, resp = os.path.join(d, "req.der"), os.path.join(d, "resp.der")
            with open(req, "wb") as f:
                f.write(body)
            openssl(d, "ts", "-reply", "-config", os.path.join(d, "tsa.cnf"),
                    "-queryfile", req, "-out", resp)
            with open(resp, "rb") as f:
                reply = f.read()
            self.send_response(200)
            self.send_header("Content-Type", "application/timestamp-reply")
            self.send_header("Content-Length", str(len(reply)))
            self.end_headers()
            self.wfile.write(reply)

        def log_message(self, *_):
            pass

    server = http.server.HTTPServer(("127.0.0.1", 0), Handler)
    print(f"http://127.0.0.1:{server.server_address[1]}/", flush=True)
    server.serve_forever()


if __name__ == "__main__":
    main()
