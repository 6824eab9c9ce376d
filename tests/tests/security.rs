//! Security of the learner's gRPC server over the real binaries: a non-loopback bind without
//! credentials is refused; with a shared token or mutual TLS, calls without valid credentials
//! get UNAUTHENTICATED (or, for a certificate from a foreign CA, fail the TLS handshake) and an
//! actor with them trains. Certificates are made here (rcgen), so nothing on disk expires.

use std::path::{Path, PathBuf};

use devvfs_e2e::{stderr_of, test_dir, write_token, Carrier, Cluster, LearnerArgs, Proc, S};
use devvfs_proto::v1::learner_client::LearnerClient;
use devvfs_proto::v1::{LearnerStatus, RegisterRequest, StatusRequest};
use devvfs_transport::{ClientAuth, ClientTls, Token};
use tonic::transport::{Certificate, ClientTlsConfig, Endpoint, Identity};
use tonic::{Code, Request, Status};

/// 5 updates of one actor (CartPole-v1 zoo preset: 8 envs x 32 steps).
const STEPS: &str = "1280";

/// One raw call on a fresh connection: GetStatus, or Register when `register`.
fn call(endpoint: Endpoint, token: Option<&str>, register: bool) -> Result<LearnerStatus, Status> {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let fut = async {
            let channel = endpoint.connect().await.map_err(|e| Status::unavailable(format!("connect: {e:?}")))?;
            let mut client = LearnerClient::new(channel);
            fn meta<T>(req: &mut Request<T>, token: Option<&str>) {
                if let Some(t) = token {
                    req.metadata_mut().insert("authorization", format!("Bearer {t}").parse().unwrap());
                }
                req.set_timeout(5 * S);
            }
            if register {
                let mut req = Request::new(RegisterRequest { actor_name: "raw".into(), protocol_version: devvfs_proto::PROTOCOL_VERSION, ..Default::default() });
                meta(&mut req, token);
                client.register(req).await.map(|_| LearnerStatus::default())
            } else {
                let mut req = Request::new(StatusRequest {});
                meta(&mut req, token);
                client.get_status(req).await.map(|r| r.into_inner())
            }
        };
        tokio::time::timeout(15 * S, fut).await.unwrap_or_else(|_| Err(Status::deadline_exceeded("no answer in 15 s")))
    })
}

fn plain(port: u16) -> Endpoint {
    Endpoint::from_shared(format!("http://127.0.0.1:{port}")).unwrap().connect_timeout(5 * S)
}

#[test]
fn binding_all_interfaces_without_credentials_is_refused() {
    let out = test_dir("sec-refuse");
    let o = out.to_str().unwrap();
    let mut l = Proc::spawn("learner", "learner", &["--env", "CartPole-v1", "--out", o, "--listen", "0.0.0.0:0"], &out);
    let status = l.wait_exit(30 * S).expect("the learner refuses at once");
    assert_eq!(status.code(), Some(2), "exit status {status:?}");
    let err = stderr_of(&out, "learner");
    assert!(err.contains("refusing to serve on 0.0.0.0:0 without credentials"), "{err}");
    assert!(err.contains("--token-file") && err.contains("--tls-client-ca"), "the message says what to pass: {err}");
    assert!(!out.join("learner.addr").exists(), "it never listened");
    // Credentials that cannot be read or are not credentials are refused too, naming the file.
    let missing = out.join("no-such-token");
    let mut l = Proc::spawn("learner", "learner-missing", &["--env", "CartPole-v1", "--out", o, "--listen", "0.0.0.0:0", "--token-file", missing.to_str().unwrap()], &out);
    assert_eq!(l.wait_exit(30 * S).expect("exits").code(), Some(2));
    assert!(stderr_of(&out, "learner-missing").contains("no-such-token"));
    let short = out.join("short-token");
    std::fs::write(&short, "abc\n").unwrap();
    let mut l = Proc::spawn("learner", "learner-short", &["--env", "CartPole-v1", "--out", o, "--listen", "0.0.0.0:0", "--token-file", short.to_str().unwrap()], &out);
    assert_eq!(l.wait_exit(30 * S).expect("exits").code(), Some(2));
    assert!(stderr_of(&out, "learner-short").contains("bad token"), "{}", stderr_of(&out, "learner-short"));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn token_guards_every_call_and_an_actor_with_it_trains() {
    let out = test_dir("sec-token");
    let (token_file, token) = write_token(&out);
    let tf = token_file.to_str().unwrap();
    let learner = LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "3", "--steps", STEPS, "--no-shm", "--token-file", tf]);
    let mut c = Cluster::start(&out, learner.listen("0.0.0.0:0").auth(ClientAuth::Token(Token::new(&token).unwrap())), &[], Carrier::Auto);
    let port = c.port();
    // No token, a wrong token: UNAUTHENTICATED, status calls included.
    let wrong = format!("{}x", &token[..token.len() - 1]);
    assert_eq!(call(plain(port), None, false).unwrap_err().code(), Code::Unauthenticated);
    assert_eq!(call(plain(port), Some(&wrong), false).unwrap_err().code(), Code::Unauthenticated);
    assert_eq!(call(plain(port), None, true).unwrap_err().code(), Code::Unauthenticated);
    assert_eq!(call(plain(port), Some(&wrong), true).unwrap_err().code(), Code::Unauthenticated);
    let st = call(plain(port), Some(&token), false).expect("the right token is let in");
    assert_eq!(st.live_actors, 0, "no actor got in without the token");
    // An actor without the token is refused for good (exit 1), not retried.
    let s = c.add_actor("bare", Carrier::Auto, &["--give-up-after-s", "60"]).wait_exit(30 * S).expect("the actor without a token gives up");
    assert_eq!(s.code(), Some(1));
    assert!(c.stderr("actor-bare").contains("Unauthenticated"), "{}", c.stderr("actor-bare"));
    // With it, an actor trains the run to its end.
    an_actor_trains_the_run(&mut c, &["--token-file", tf]);
    let _ = std::fs::remove_dir_all(&out);
}

/// An actor with `credentials` trains the learner's run (STEPS) to its end: 5 updates.
fn an_actor_trains_the_run(c: &mut Cluster, credentials: &[&str]) {
    c.add_actor("a", Carrier::Auto, credentials);
    c.wait_status(60 * S, "2 updates", |s| s.policy_version >= 2);
    c.learner_finishes(60 * S);
    c.actors_finish(20 * S);
    assert_eq!(c.progress().len(), 5);
}

/// A CA and what it signs, as PEM files in a folder.
struct Pki {
    ca_cert: rcgen::Certificate,
    issuer: rcgen::Issuer<'static, rcgen::KeyPair>,
}

impl Pki {
    fn new(name: &str) -> Pki {
        let mut p = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
        p.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
        p.distinguished_name.push(rcgen::DnType::CommonName, name);
        p.key_usages = vec![rcgen::KeyUsagePurpose::KeyCertSign, rcgen::KeyUsagePurpose::DigitalSignature];
        let key = rcgen::KeyPair::generate().unwrap();
        let ca_cert = p.self_signed(&key).unwrap();
        Pki { ca_cert, issuer: rcgen::Issuer::new(p, key) }
    }

    /// (certificate PEM, key PEM) for `names`, for a server or a client.
    fn leaf(&self, names: &[&str], server: bool) -> (String, String) {
        let mut p = rcgen::CertificateParams::new(names.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap();
        p.distinguished_name.push(rcgen::DnType::CommonName, names[0]);
        p.extended_key_usages = vec![if server { rcgen::ExtendedKeyUsagePurpose::ServerAuth } else { rcgen::ExtendedKeyUsagePurpose::ClientAuth }];
        let key = rcgen::KeyPair::generate().unwrap();
        (p.signed_by(&key, &self.issuer).unwrap().pem(), key.serialize_pem())
    }
}

fn write(dir: &Path, name: &str, pem: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, pem).unwrap();
    p
}

#[test]
fn mutual_tls_needs_a_client_certificate_from_the_ca() {
    let out = test_dir("sec-mtls");
    let (ca, foreign) = (Pki::new("devvfs test CA"), Pki::new("someone else's CA"));
    let (server_cert, server_key) = ca.leaf(&["localhost", "127.0.0.1"], true);
    let (client_cert, client_key) = ca.leaf(&["actor"], false);
    let (alien_cert, alien_key) = foreign.leaf(&["intruder"], false);
    let ca_file = write(&out, "ca.pem", &ca.ca_cert.pem());
    let (sc, sk) = (write(&out, "server.pem", &server_cert), write(&out, "server.key", &server_key));
    let (cc, ck) = (write(&out, "client.pem", &client_cert), write(&out, "client.key", &client_key));
    let path = |p: &PathBuf| p.to_str().unwrap().to_string();
    let (ca_s, sc_s, sk_s, cc_s, ck_s) = (path(&ca_file), path(&sc), path(&sk), path(&cc), path(&ck));
    let learner = LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "4", "--steps", STEPS, "--no-shm", "--tls-cert", &sc_s, "--tls-key", &sk_s, "--tls-client-ca", &ca_s]);
    let auth = ClientAuth::MutualTls(ClientTls::from_files(&ca_file, &cc, &ck).unwrap());
    let mut c = Cluster::start(&out, learner.listen("0.0.0.0:0").auth(auth), &[], Carrier::Auto);
    let (port, url) = (c.port(), c.url.clone());
    let tls = |identity: Option<(&str, &str)>| {
        let mut t = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(ca.ca_cert.pem()));
        if let Some((c, k)) = identity {
            t = t.identity(Identity::from_pem(c, k));
        }
        Endpoint::from_shared(url.clone()).unwrap().connect_timeout(5 * S).tls_config(t).unwrap()
    };
    // TLS without a client certificate: the handshake completes (client auth is optional at
    // the TLS level) and every call is answered UNAUTHENTICATED.
    assert_eq!(call(tls(None), None, false).unwrap_err().code(), Code::Unauthenticated);
    assert_eq!(call(tls(None), None, true).unwrap_err().code(), Code::Unauthenticated);
    // A certificate from another CA fails the TLS handshake: no call gets through.
    let alien = call(tls(Some((&alien_cert, &alien_key))), None, false).expect_err("a foreign certificate is refused");
    eprintln!("foreign CA certificate: {:?} {}", alien.code(), alien.message());
    // Refused in the TLS layer (the learner's rustls sends an alert and drops the connection;
    // the client sees a transport error: UNKNOWN, CANCELLED or UNAVAILABLE, as timing has it),
    // never by the per-call check.
    assert!(!matches!(alien.code(), Code::Ok | Code::Unauthenticated), "{alien:?}");
    // Plain HTTP/2 to the TLS port gets nowhere either.
    assert!(call(plain(port), None, false).is_err());
    // A valid certificate: calls go through, and an actor trains the run to its end.
    assert_eq!(call(tls(Some((&client_cert, &client_key))), None, false).expect("a valid client certificate is let in").live_actors, 0);
    an_actor_trains_the_run(&mut c, &["--tls-ca", &ca_s, "--tls-cert", &cc_s, "--tls-key", &ck_s]);
    let _ = std::fs::remove_dir_all(&out);
}
