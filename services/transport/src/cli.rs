//! The command-line pieces every devvfs process shares (feature `cli`): the credential flags of
//! servers and clients as clap argument groups, and the one `main()` shape (logs, clap, exit
//! statuses 0 / 1 / 2) of the `learner`, `actor` and `devvfs-train-*` binaries.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser};

use crate::auth::{AuthConfig, AuthError, ClientAuth, ClientTls, ServerTls, Token};

/// `--token-file FILE`: the shared token, for a server that wants one or a client calling one.
#[derive(Args, Clone, Debug, Default)]
pub struct TokenArgs {
    /// File holding the shared token (one line of 16 to 4096 visible ASCII characters; chmod 600). Without it, the token in the environment variable DEVVFS_TOKEN, if set
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
}

impl TokenArgs {
    /// The token of `--token-file`, else of DEVVFS_TOKEN, else none.
    pub fn token(&self) -> Result<Option<Token>, AuthError> {
        Token::from_file_or_env(self.token_file.as_deref())
    }
}

/// A server's credentials: a shared token, or mutual TLS (all three PEM files). A server on a
/// non-loopback address needs one of them ([`AuthConfig::check_bind`]).
#[derive(Args, Clone, Debug, Default)]
pub struct ServerAuthArgs {
    #[command(flatten)]
    pub token: TokenArgs,
    /// Mutual TLS: this server's certificate (PEM), with --tls-key and --tls-client-ca
    #[arg(long, value_name = "PEM", requires_all = ["tls_key", "tls_client_ca"], conflicts_with = "token_file")]
    pub tls_cert: Option<PathBuf>,
    /// Mutual TLS: this server's private key (PEM)
    #[arg(long, value_name = "PEM", requires_all = ["tls_cert", "tls_client_ca"])]
    pub tls_key: Option<PathBuf>,
    /// Mutual TLS: the CA whose client certificates are let in (PEM)
    #[arg(long, value_name = "PEM", visible_alias = "client-ca", requires_all = ["tls_cert", "tls_key"])]
    pub tls_client_ca: Option<PathBuf>,
}

impl ServerAuthArgs {
    /// The policy these flags ask for (clap has checked that the TLS files come together).
    pub fn config(&self) -> Result<AuthConfig, AuthError> {
        Ok(match (&self.tls_cert, &self.tls_key, &self.tls_client_ca) {
            (Some(cert), Some(key), Some(ca)) => AuthConfig::MutualTls(ServerTls::from_files(cert, key, ca)?),
            _ => self.token.token()?.map_or(AuthConfig::None, AuthConfig::Token),
        })
    }
}

/// A client's credentials, when the server asks for them: a shared token, or mutual TLS over an
/// `https://` URL (the server's CA, this client's certificate and key).
#[derive(Args, Clone, Debug, Default)]
pub struct ClientAuthArgs {
    #[command(flatten)]
    pub token: TokenArgs,
    /// Mutual TLS: the CA of the server's certificate (PEM), with --tls-cert and --tls-key and an https:// URL
    #[arg(long, value_name = "PEM", requires_all = ["tls_cert", "tls_key"], conflicts_with = "token_file")]
    pub tls_ca: Option<PathBuf>,
    /// Mutual TLS: this client's certificate (PEM)
    #[arg(long, value_name = "PEM", requires_all = ["tls_ca", "tls_key"])]
    pub tls_cert: Option<PathBuf>,
    /// Mutual TLS: this client's private key (PEM)
    #[arg(long, value_name = "PEM", requires_all = ["tls_ca", "tls_cert"])]
    pub tls_key: Option<PathBuf>,
    /// Mutual TLS: the name in the server's certificate (default: the URL's host)
    #[arg(long, value_name = "NAME", requires = "tls_ca")]
    pub tls_domain: Option<String>,
}

impl ClientAuthArgs {
    /// The credentials these flags give (clap has checked that the TLS files come together).
    pub fn config(&self) -> Result<ClientAuth, AuthError> {
        Ok(match (&self.tls_ca, &self.tls_cert, &self.tls_key) {
            (Some(ca), Some(cert), Some(key)) => {
                let mut tls = ClientTls::from_files(ca, cert, key)?;
                tls.domain = self.tls_domain.clone();
                ClientAuth::MutualTls(tls)
            }
            _ => self.token.token()?.map_or(ClientAuth::None, ClientAuth::Token),
        })
    }
}

/// A value parser for durations in seconds: a finite number in (0, 1e7).
pub fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 && x < 1e7 => Ok(x),
        _ => Err(format!("{s:?} is not a positive number of seconds")),
    }
}

/// An error and its causes, `error: cause: cause`, leaving out a cause that its error's message
/// already ends with (errors whose message shows their source, e.g. `"{path}: {source}"`).
pub fn chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.is_empty() {
            out = text;
        } else if !out.ends_with(&text) {
            out = format!("{out}: {text}");
        }
    }
    out
}

/// Logs (tracing) to stderr, filtered by `RUST_LOG` (else `default_filter`, e.g. "info"),
/// coloured only on a terminal.
pub fn init_tracing(default_filter: &str) {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| default_filter.into()))
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
}

/// The one `main()` of the process binaries. Logs at info ([`init_tracing`]); parses the
/// command line into `A` (`--help`: exit 0; a usage error: clap's message, exit 2); `check`
/// turns the flags into what to run (an error: `NAME: error: causes` ([`chain`]) and the usage,
/// exit 2); `run` runs it (an error: `NAME: error: causes`, exit 1; done: exit 0).
pub fn run_main<A, P, E1, E2>(check: impl FnOnce(A) -> Result<P, E1>, run: impl FnOnce(P) -> Result<(), E2>) -> ExitCode
where
    A: Parser,
    E1: Into<anyhow::Error>,
    E2: Into<anyhow::Error>,
{
    init_tracing("info");
    let args = A::parse();
    let mut cmd = A::command();
    let name = cmd.get_name().to_string();
    let plan = match check(args) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{name}: {}\n\n{}", chain(&e.into()), cmd.render_usage());
            return ExitCode::from(2);
        }
    };
    match run(plan) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {}", chain(&e.into()));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[derive(Parser)]
    struct Server {
        #[command(flatten)]
        auth: ServerAuthArgs,
    }

    #[derive(Parser)]
    struct Client {
        #[command(flatten)]
        auth: ClientAuthArgs,
    }

    #[test]
    fn a_chain_shows_each_cause_once() {
        #[derive(Debug, thiserror::Error)]
        #[error("reading f: {0}")]
        struct Shows(#[source] std::io::Error);
        let e = anyhow::Error::new(Shows(std::io::Error::other("gone"))).context("starting");
        assert_eq!(chain(&e), "starting: reading f: gone");
    }

    #[test]
    fn tls_files_come_together_and_exclude_a_token() {
        Server::command().debug_assert();
        Client::command().debug_assert();
        let server = |a: &[&str]| Server::try_parse_from(std::iter::once("s").chain(a.iter().copied())).map(|s| s.auth);
        assert!(server(&["--tls-cert", "c", "--tls-key", "k"]).is_err());
        assert!(server(&["--token-file", "t", "--tls-cert", "c", "--tls-key", "k", "--tls-client-ca", "a"]).is_err());
        let a = server(&["--tls-cert", "c", "--tls-key", "k", "--client-ca", "a"]).unwrap();
        assert_eq!(a.tls_client_ca, Some(PathBuf::from("a")), "--client-ca is --tls-client-ca");
        let client = |a: &[&str]| Client::try_parse_from(std::iter::once("c").chain(a.iter().copied())).map(|s| s.auth);
        assert!(client(&["--tls-domain", "learner"]).is_err());
        assert!(client(&["--tls-ca", "a", "--tls-cert", "c"]).is_err());
        assert!(client(&["--tls-ca", "a", "--tls-cert", "c", "--tls-key", "k", "--tls-domain", "learner"]).is_ok());
    }
}
