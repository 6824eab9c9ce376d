//! Who may call a devvfs gRPC server: nobody from outside the host by default, otherwise only
//! holders of a shared token or of a client certificate from the deployment's CA (mutual TLS).
//! Generic over tonic services: the learner's `Learner` service uses it, and so can any other.
//!
//! # Server side (any tonic service)
//!
//! ```ignore
//! let auth = AuthConfig::Token(Token::from_file(path)?);   // or AuthConfig::MutualTls(ServerTls::from_files(cert, key, client_ca)?), or AuthConfig::None
//! auth.check_bind(&addr)?;          // a non-loopback address without credentials is AuthError::InsecureBind
//! auth.server()?                    // tonic Server: TLS set up (mTLS) and the per-call check as a layer
//!     .concurrency_limit_per_connection(16)
//!     .add_service(MyServiceServer::new(svc))
//!     .serve_with_incoming_shutdown(incoming, shutdown)
//!     .await?;
//! ```
//!
//! The check ([`CheckCredentials`], an interceptor applied as a server layer, so it covers every
//! method of every service added, status calls included) answers a call without valid
//! credentials with gRPC status `UNAUTHENTICATED`:
//! - token: the `authorization: Bearer TOKEN` header is compared with the token in constant
//!   time (only the length can leak);
//! - mutual TLS: the server asks for a client certificate but lets the handshake finish without
//!   one (`client_auth_optional`), so that a cert-less caller gets a clear `UNAUTHENTICATED`
//!   instead of a bare handshake failure; a presented certificate is verified by rustls against
//!   the client CA during the handshake (one from another CA fails the handshake), and the check
//!   requires that one was presented.
//!
//! A token alone travels in clear on `http://`: use it on a trusted network (or a private
//! one, such as the hosts of one cluster); use mutual TLS where the network is not trusted.
//!
//! # Client side
//!
//! ```ignore
//! let auth = ClientAuth::Token(token);           // or ClientAuth::MutualTls(ClientTls::from_files(ca, cert, key)?)
//! let endpoint = auth.endpoint(url)?             // checks the scheme (https:// for TLS), sets up TLS
//!     .connect_timeout(Duration::from_secs(2));
//! let client = MyServiceClient::new(auth.wrap(endpoint.connect_lazy()));   // AuthChannel adds the token
//! ```

use std::fmt;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use subtle::ConstantTimeEq;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::{InterceptedService, InterceptorLayer};
use tonic::service::Interceptor;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Identity, Server, ServerTlsConfig};
use tonic::{Request, Status};
use tower_layer::Stack;

/// The metadata key that carries the token.
pub const AUTH_HEADER: &str = "authorization";
/// Shortest token accepted (characters).
pub const MIN_TOKEN_LEN: usize = 16;
/// Longest token accepted (characters).
pub const MAX_TOKEN_LEN: usize = 4096;
/// The environment variable the binaries read a token from when no token file is given.
pub const TOKEN_ENV: &str = "DEVVFS_TOKEN";

/// A bad credential, file or address; every variant says what to fix.
#[derive(Debug, thiserror::Error)]
pub enum AuthError {
    #[error("refusing to serve on {addr} without credentials: a non-loopback address needs a shared token or mutual TLS (or bind a loopback address such as 127.0.0.1)")]
    InsecureBind { addr: SocketAddr },
    #[error("reading {what} {}: {source}", path.display())]
    Read { what: &'static str, path: PathBuf, source: std::io::Error },
    #[error("bad token: {0}")]
    BadToken(String),
    #[error("bad TLS credentials: {0}")]
    Tls(String),
    #[error("{url}: {detail}")]
    Url { url: String, detail: String },
}

/// A shared secret (visible ASCII, 16 to 4096 characters). Its `Debug` does not show it.
#[derive(Clone)]
pub struct Token(Arc<str>);

impl Token {
    /// The token `s` with surrounding whitespace removed.
    pub fn new(s: &str) -> Result<Token, AuthError> {
        let t = s.trim();
        if t.is_empty() {
            return Err(AuthError::BadToken("it is empty".into()));
        }
        if t.len() < MIN_TOKEN_LEN || t.len() > MAX_TOKEN_LEN {
            return Err(AuthError::BadToken(format!("{} characters; a token has {MIN_TOKEN_LEN} to {MAX_TOKEN_LEN}", t.len())));
        }
        if let Some(c) = t.chars().find(|c| !c.is_ascii_graphic()) {
            return Err(AuthError::BadToken(format!("character {c:?} is not visible ASCII (use e.g. hex or base64)")));
        }
        Ok(Token(t.into()))
    }

    /// The token in the file `path` (one line; surrounding whitespace removed). Warns when the
    /// file is readable by other users.
    pub fn from_file(path: &Path) -> Result<Token, AuthError> {
        let s = std::fs::read_to_string(path).map_err(|source| AuthError::Read { what: "token file", path: path.to_path_buf(), source })?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            if let Ok(m) = std::fs::metadata(path) {
                if m.permissions().mode() & 0o077 != 0 {
                    tracing::warn!(path = %path.display(), "the token file is readable by other users (chmod 600 it)");
                }
            }
        }
        Token::new(&s).map_err(|e| match e {
            AuthError::BadToken(m) => AuthError::BadToken(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// The token in `file` if given, else in the environment variable [`TOKEN_ENV`] if set,
    /// else none.
    pub fn from_file_or_env(file: Option<&Path>) -> Result<Option<Token>, AuthError> {
        match file {
            Some(f) => Token::from_file(f).map(Some),
            None => match std::env::var(TOKEN_ENV) {
                Ok(v) if !v.trim().is_empty() => Token::new(&v).map(Some).map_err(|e| match e {
                    AuthError::BadToken(m) => AuthError::BadToken(format!("{TOKEN_ENV}: {m}")),
                    other => other,
                }),
                _ => Ok(None),
            },
        }
    }

    fn bearer(&self) -> MetadataValue<Ascii> {
        // Visible ASCII by construction, so always a valid header value.
        MetadataValue::try_from(format!("Bearer {}", self.0)).expect("visible ASCII")
    }

    /// Whether `header` (the whole `authorization` value) carries this token; constant time in
    /// the token's bytes.
    pub fn matches(&self, header: &[u8]) -> bool {
        let Some(given) = header.strip_prefix(b"Bearer ") else { return false };
        bool::from(given.ct_eq(self.0.as_bytes()))
    }
}

impl fmt::Debug for Token {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Token(<redacted>)")
    }
}

fn read(what: &'static str, path: &Path) -> Result<Vec<u8>, AuthError> {
    std::fs::read(path).map_err(|source| AuthError::Read { what, path: path.to_path_buf(), source })
}

fn pem_check(what: &str, pem: &[u8], label: &str) -> Result<(), AuthError> {
    let s = String::from_utf8_lossy(pem);
    if !s.contains("-----BEGIN ") || !s.contains(label) {
        return Err(AuthError::Tls(format!("the {what} is not PEM with a {label} block")));
    }
    Ok(())
}

/// The server's side of mutual TLS: its certificate chain and key, and the CA that signs the
/// clients' certificates (PEM).
#[derive(Clone)]
pub struct ServerTls {
    cert: Vec<u8>,
    key: Vec<u8>,
    client_ca: Vec<u8>,
}

impl ServerTls {
    pub fn from_pem(cert: impl Into<Vec<u8>>, key: impl Into<Vec<u8>>, client_ca: impl Into<Vec<u8>>) -> Result<ServerTls, AuthError> {
        let t = ServerTls { cert: cert.into(), key: key.into(), client_ca: client_ca.into() };
        pem_check("server certificate", &t.cert, "CERTIFICATE")?;
        pem_check("server key", &t.key, "PRIVATE KEY")?;
        pem_check("client CA", &t.client_ca, "CERTIFICATE")?;
        Ok(t)
    }

    pub fn from_files(cert: &Path, key: &Path, client_ca: &Path) -> Result<ServerTls, AuthError> {
        ServerTls::from_pem(read("TLS certificate", cert)?, read("TLS key", key)?, read("client CA", client_ca)?)
    }
}

impl fmt::Debug for ServerTls {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("ServerTls(..)")
    }
}

/// The client's side of mutual TLS: the CA that signed the server's certificate, the client's
/// certificate chain and key (PEM), and optionally the name to verify the server's
/// certificate against (default: the URL's host).
#[derive(Clone)]
pub struct ClientTls {
    ca: Vec<u8>,
    cert: Vec<u8>,
    key: Vec<u8>,
    pub domain: Option<String>,
}

impl ClientTls {
    pub fn from_pem(ca: impl Into<Vec<u8>>, cert: impl Into<Vec<u8>>, key: impl Into<Vec<u8>>) -> Result<ClientTls, AuthError> {
        let t = ClientTls { ca: ca.into(), cert: cert.into(), key: key.into(), domain: None };
        pem_check("server CA", &t.ca, "CERTIFICATE")?;
        pem_check("client certificate", &t.cert, "CERTIFICATE")?;
        pem_check("client key", &t.key, "PRIVATE KEY")?;
        Ok(t)
    }

    pub fn from_files(ca: &Path, cert: &Path, key: &Path) -> Result<ClientTls, AuthError> {
        ClientTls::from_pem(read("TLS CA", ca)?, read("TLS certificate", cert)?, read("TLS key", key)?)
    }
}

impl fmt::Debug for ClientTls {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ClientTls(domain: {:?})", self.domain)
    }
}

/// A server's credentials policy.
#[derive(Clone, Debug, Default)]
pub enum AuthConfig {
    /// No credentials: only loopback binds are allowed ([`AuthConfig::check_bind`]).
    #[default]
    None,
    /// Every call must carry `authorization: Bearer TOKEN`.
    Token(Token),
    /// TLS, and every call must come over a connection with a client certificate signed by
    /// the client CA.
    MutualTls(ServerTls),
}

/// The per-call check as a server layer.
pub type AuthLayer = InterceptorLayer<CheckCredentials>;
/// What [`AuthConfig::server`] returns: a tonic server with the check as its outermost layer.
pub type AuthServer = Server<Stack<AuthLayer, tower_layer::Identity>>;

impl AuthConfig {
    /// Refuses to serve a non-loopback address (0.0.0.0 included) without credentials.
    pub fn check_bind(&self, addr: &SocketAddr) -> Result<(), AuthError> {
        match self {
            AuthConfig::None if !addr.ip().is_loopback() => Err(AuthError::InsecureBind { addr: *addr }),
            _ => Ok(()),
        }
    }

    /// The per-call check for this policy.
    pub fn check(&self) -> CheckCredentials {
        CheckCredentials(match self {
            AuthConfig::None => Check::Open,
            AuthConfig::Token(t) => Check::Token(t.clone()),
            AuthConfig::MutualTls(_) => Check::ClientCert,
        })
    }

    /// A tonic server builder with TLS set up (mutual TLS) and the check as a layer; add the
    /// services and serve. Bad certificates or keys are [`AuthError::Tls`].
    pub fn server(&self) -> Result<AuthServer, AuthError> {
        let mut b = Server::builder();
        if let AuthConfig::MutualTls(t) = self {
            let tls = ServerTlsConfig::new()
                .identity(Identity::from_pem(&t.cert, &t.key))
                .client_ca_root(Certificate::from_pem(&t.client_ca))
                .client_auth_optional(true)
                .timeout(std::time::Duration::from_secs(10));
            b = b.tls_config(tls).map_err(|e| AuthError::Tls(chain(&e)))?;
        }
        Ok(b.layer(InterceptorLayer::new(self.check())))
    }

    /// Whether this policy needs credentials of its callers.
    pub fn is_open(&self) -> bool {
        matches!(self, AuthConfig::None)
    }
}

#[derive(Clone)]
enum Check {
    Open,
    Token(Token),
    ClientCert,
}

/// The server-side interceptor: `UNAUTHENTICATED` for a call without valid credentials.
#[derive(Clone)]
pub struct CheckCredentials(Check);

impl Interceptor for CheckCredentials {
    fn call(&mut self, req: Request<()>) -> Result<Request<()>, Status> {
        match &self.0 {
            Check::Open => Ok(req),
            Check::Token(t) => match req.metadata().get(AUTH_HEADER) {
                None => Err(Status::unauthenticated("this server needs a token: send `authorization: Bearer TOKEN`")),
                Some(v) if t.matches(v.as_bytes()) => Ok(req),
                Some(_) => Err(Status::unauthenticated("invalid token")),
            },
            Check::ClientCert => match req.peer_certs() {
                // rustls verified the chain against the client CA during the handshake.
                Some(certs) if !certs.is_empty() => Ok(req),
                _ => Err(Status::unauthenticated("this server needs mutual TLS: connect with a client certificate signed by its client CA")),
            },
        }
    }
}

/// A client's credentials.
#[derive(Clone, Debug, Default)]
pub enum ClientAuth {
    #[default]
    None,
    Token(Token),
    MutualTls(ClientTls),
}

/// The client-side interceptor: adds the token header (when there is one) to every call.
#[derive(Clone)]
pub struct AddCredentials(Option<MetadataValue<Ascii>>);

impl Interceptor for AddCredentials {
    fn call(&mut self, mut req: Request<()>) -> Result<Request<()>, Status> {
        if let Some(v) = &self.0 {
            req.metadata_mut().insert(AUTH_HEADER, v.clone());
        }
        Ok(req)
    }
}

/// A channel that sends the client's credentials with every call.
pub type AuthChannel = InterceptedService<Channel, AddCredentials>;

impl ClientAuth {
    /// An endpoint for `url` with TLS set up: `https://` for mutual TLS, `http://` otherwise.
    pub fn endpoint(&self, url: &str) -> Result<Endpoint, AuthError> {
        let bad = |detail: String| AuthError::Url { url: url.to_string(), detail };
        let ep = Endpoint::from_shared(url.to_string()).map_err(|e| bad(e.to_string()))?;
        let https = ep.uri().scheme_str() == Some("https");
        match self {
            ClientAuth::MutualTls(t) => {
                if !https {
                    return Err(bad("mutual TLS needs an https:// URL".into()));
                }
                let mut tls = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(&t.ca)).identity(Identity::from_pem(&t.cert, &t.key));
                if let Some(d) = &t.domain {
                    tls = tls.domain_name(d.clone());
                }
                ep.tls_config(tls).map_err(|e| AuthError::Tls(chain(&e)))
            }
            _ if https => Err(bad("an https:// URL needs TLS credentials (a CA, a client certificate and its key)".into())),
            _ => Ok(ep),
        }
    }

    /// `channel` with these credentials added to every call.
    pub fn wrap(&self, channel: Channel) -> AuthChannel {
        InterceptedService::new(channel, self.interceptor())
    }

    /// The client-side interceptor (for clients built on something other than a [`Channel`]).
    pub fn interceptor(&self) -> AddCredentials {
        AddCredentials(match self {
            ClientAuth::Token(t) => Some(t.bearer()),
            _ => None,
        })
    }
}

/// An error and its sources, one line.
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOKEN: &str = "0123456789abcdef0123";

    fn ca(name: &str) -> (rcgen::Certificate, rcgen::Issuer<'static, rcgen::KeyPair>) {
        let mut p = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
        p.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
        p.distinguished_name.push(rcgen::DnType::CommonName, name);
        let key = rcgen::KeyPair::generate().unwrap();
        let cert = p.self_signed(&key).unwrap();
        (cert, rcgen::Issuer::new(p, key))
    }

    #[test]
    fn tokens_are_checked_for_length_and_characters() {
        assert!(matches!(Token::new("  \n"), Err(AuthError::BadToken(m)) if m.contains("empty")));
        assert!(matches!(Token::new("short"), Err(AuthError::BadToken(m)) if m.contains("16 to")));
        assert!(matches!(Token::new("0123456789abcdef\u{e9}x"), Err(AuthError::BadToken(m)) if m.contains("visible ASCII")));
        let t = Token::new(&format!("  {TOKEN}\n")).unwrap();
        assert_eq!(format!("{t:?}"), "Token(<redacted>)");
        assert!(t.matches(format!("Bearer {TOKEN}").as_bytes()));
        assert!(!t.matches(TOKEN.as_bytes()), "the Bearer prefix is required");
        assert!(!t.matches(format!("Bearer {TOKEN}x").as_bytes()));
        assert!(!t.matches(b"Bearer 0123456789abcdef012X"));
        assert!(!t.matches(b"Bearer "));
    }

    #[test]
    fn token_files_are_read_and_named_in_errors() {
        let dir = std::env::temp_dir().join(format!("devvfs-auth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("token");
        std::fs::write(&f, format!("{TOKEN}\n")).unwrap();
        assert!(Token::from_file(&f).unwrap().matches(format!("Bearer {TOKEN}").as_bytes()));
        std::fs::write(&f, "x").unwrap();
        let e = Token::from_file(&f).unwrap_err().to_string();
        assert!(e.contains(&f.display().to_string()), "{e}");
        let missing = Token::from_file(&dir.join("nope")).unwrap_err();
        assert!(matches!(missing, AuthError::Read { what: "token file", .. }), "{missing}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn only_loopback_binds_go_without_credentials() {
        let open = AuthConfig::None;
        for a in ["127.0.0.1:50051", "127.3.4.5:0", "[::1]:9"] {
            open.check_bind(&a.parse().unwrap()).unwrap();
        }
        for a in ["0.0.0.0:50051", "10.1.2.3:7", "[::]:9"] {
            let e = open.check_bind(&a.parse().unwrap()).unwrap_err();
            assert!(matches!(e, AuthError::InsecureBind { .. }) && e.to_string().contains("shared token or mutual TLS"), "{e}");
        }
        let tok = AuthConfig::Token(Token::new(TOKEN).unwrap());
        tok.check_bind(&"0.0.0.0:1".parse().unwrap()).unwrap();
    }

    #[test]
    fn the_token_check_answers_unauthenticated() {
        let mut check = AuthConfig::Token(Token::new(TOKEN).unwrap()).check();
        let code = |r: Result<Request<()>, Status>| r.map(|_| ()).map_err(|s| s.code());
        assert_eq!(code(check.call(Request::new(()))), Err(tonic::Code::Unauthenticated));
        let mut wrong = Request::new(());
        wrong.metadata_mut().insert(AUTH_HEADER, "Bearer 0123456789abcdef0124".parse().unwrap());
        assert_eq!(code(check.call(wrong)), Err(tonic::Code::Unauthenticated));
        // What the client side adds passes.
        let added = ClientAuth::Token(Token::new(TOKEN).unwrap()).interceptor().call(Request::new(())).unwrap();
        assert_eq!(code(check.call(added)), Ok(()));
        // Mutual TLS: a request from no TLS connection (no peer certificates) is refused.
        let mut mtls = CheckCredentials(Check::ClientCert);
        assert_eq!(code(mtls.call(Request::new(()))), Err(tonic::Code::Unauthenticated));
        assert_eq!(code(AuthConfig::None.check().call(Request::new(()))), Ok(()));
    }

    #[test]
    fn schemes_and_tls_material_are_checked() {
        let none = ClientAuth::None;
        none.endpoint("http://127.0.0.1:1").unwrap();
        assert!(matches!(none.endpoint("https://127.0.0.1:1"), Err(AuthError::Url { .. })));
        assert!(matches!(none.endpoint("not a url"), Err(AuthError::Url { .. })));
        assert!(matches!(ServerTls::from_pem("x", "y", "z"), Err(AuthError::Tls(_))));
        let (ca_cert, issuer) = ca("test CA");
        let key = rcgen::KeyPair::generate().unwrap();
        let leaf = rcgen::CertificateParams::new(vec!["localhost".to_string()]).unwrap().signed_by(&key, &issuer).unwrap();
        let client = ClientTls::from_pem(ca_cert.pem(), leaf.pem(), key.serialize_pem()).unwrap();
        let mtls = ClientAuth::MutualTls(client);
        assert!(matches!(mtls.endpoint("http://127.0.0.1:1"), Err(AuthError::Url { .. })));
        let _guard = tokio::runtime::Runtime::new().unwrap();
        mtls.endpoint("https://localhost:1").unwrap();
        // A server key that does not parse is refused when the server is built.
        let other = rcgen::KeyPair::generate().unwrap().serialize_pem().replace("MI", "mi");
        let bad = AuthConfig::MutualTls(ServerTls::from_pem(leaf.pem(), other, ca_cert.pem()).unwrap());
        assert!(matches!(bad.server(), Err(AuthError::Tls(_))));
        let good = AuthConfig::MutualTls(ServerTls::from_pem(leaf.pem(), key.serialize_pem(), ca_cert.pem()).unwrap());
        good.server().unwrap();
    }
}
