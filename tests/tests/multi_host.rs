//! Several hosts on one machine: two actors, each in its own network namespace (a veth pair
//! into a bridge, addresses in a private /24), train CartPole-v1 PPO with a learner in the
//! root namespace bound on the bridge's address with a shared token. Needs root and `ip`
//! (iproute2); otherwise it prints `SKIPPED multi_host: <reason>` and passes. The learner runs
//! with `--no-shm`: namespaces still share this machine's /dev/shm and boot id, so actors would
//! otherwise move their data path to shared memory, which separate hosts cannot.

use std::path::{Path, PathBuf};
use std::process::Command;

use devvfs_e2e::{bin, test_dir, write_token, Carrier, Cluster, LearnerArgs, Proc, S};
use devvfs_transport::{ClientAuth, Token};

fn ip(args: &[&str]) -> Result<(), String> {
    let o = Command::new("ip").args(args).output().map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr).trim()))
    }
}

/// Why this test cannot run here, if it cannot.
fn cannot_run() -> Option<String> {
    let uid = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("Uid:")).and_then(|l| l.split_whitespace().nth(2).map(str::to_string)));
    if uid.as_deref() != Some("0") {
        return Some(format!("not root (effective uid {})", uid.as_deref().unwrap_or("unknown")));
    }
    match Command::new("ip").arg("-V").output() {
        Ok(o) if o.status.success() => None,
        Ok(o) => Some(format!("`ip -V` failed: {}", String::from_utf8_lossy(&o.stderr).trim())),
        Err(e) => Some(format!("`ip` (iproute2) is missing: {e}")),
    }
}

/// A bridge with `n` namespaces hanging off it; everything is removed when dropped (also when
/// the test panics).
struct Net {
    bridge: String,
    namespaces: Vec<String>,
    veths: Vec<String>,
    /// The bridge's address (the learner's host) and each namespace's.
    host_ip: String,
    ns_ips: Vec<String>,
}

impl Net {
    fn new(n: usize) -> Result<Net, String> {
        let tag = format!("dvf{}", std::process::id() % 100_000);
        // A private /24 not in use here.
        let routes = Command::new("ip").args(["-4", "route"]).output().map(|o| String::from_utf8_lossy(&o.stdout).into_owned()).unwrap_or_default();
        let third = (0..250u32).map(|i| (std::process::id() + i) % 250 + 1).find(|k| !routes.contains(&format!("10.213.{k}."))).ok_or("no free 10.213.x.0/24")?;
        let prefix = format!("10.213.{third}");
        let mut net = Net { bridge: format!("{tag}br"), namespaces: Vec::new(), veths: Vec::new(), host_ip: format!("{prefix}.1"), ns_ips: Vec::new() };
        // Leftovers of an earlier run that had this process id and was killed before its Drop.
        let _ = ip(&["link", "del", &net.bridge]);
        for i in 0..n {
            let _ = ip(&["netns", "del", &format!("{tag}n{i}")]);
            let _ = ip(&["link", "del", &format!("{tag}v{i}")]);
        }
        ip(&["link", "add", &net.bridge, "type", "bridge"])?;
        ip(&["addr", "add", &format!("{}/24", net.host_ip), "dev", &net.bridge])?;
        ip(&["link", "set", &net.bridge, "up"])?;
        for i in 0..n {
            let (ns, veth, peer) = (format!("{tag}n{i}"), format!("{tag}v{i}"), format!("{tag}p{i}"));
            ip(&["netns", "add", &ns])?;
            net.namespaces.push(ns.clone());
            ip(&["link", "add", &veth, "type", "veth", "peer", "name", &peer])?;
            net.veths.push(veth.clone());
            ip(&["link", "set", &veth, "master", &net.bridge])?;
            ip(&["link", "set", &veth, "up"])?;
            ip(&["link", "set", &peer, "netns", &ns])?;
            let addr = format!("{prefix}.{}", 10 + i);
            ip(&["-n", &ns, "addr", "add", &format!("{addr}/24"), "dev", &peer])?;
            ip(&["-n", &ns, "link", "set", &peer, "up"])?;
            ip(&["-n", &ns, "link", "set", "lo", "up"])?;
            net.ns_ips.push(addr);
        }
        Ok(net)
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for ns in &self.namespaces {
            let _ = ip(&["netns", "del", ns]);
        }
        for v in &self.veths {
            let _ = ip(&["link", "del", v]);
        }
        let _ = ip(&["link", "del", &self.bridge]);
    }
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn actors_in_their_own_network_namespaces_train_with_a_learner_on_the_bridge() {
    if let Some(why) = cannot_run() {
        println!("SKIPPED multi_host: {why}");
        return;
    }
    // Declared first, so dropped last: the processes die before their namespaces go.
    let net = match Net::new(2) {
        Ok(n) => n,
        Err(e) => {
            println!("SKIPPED multi_host: creating network namespaces failed: {e}");
            return;
        }
    };
    let out = test_dir("multi-host");
    let (token_file, token) = write_token(&out);
    // 16 updates of two actors' 256 steps each: long enough that the run is still going when
    // the status below is first read (with 4 updates it could be over by then on a loaded
    // machine, one actor already gone: live_actors 1).
    let learner = LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "5", "--steps", "8192", "--no-shm", "--token-file", path(&token_file), "--min-actors", "2"]);
    let listen = format!("{}:0", net.host_ip);
    let mut c = Cluster::start(&out, learner.listen(&listen).auth(ClientAuth::Token(Token::new(&token).unwrap())), &[], Carrier::Auto);
    assert!(c.url.starts_with(&format!("http://{}:", net.host_ip)), "the learner is on the bridge: {}", c.url);
    let actor_bin: PathBuf = bin("actor");
    let ip_bin = PathBuf::from("ip");
    for (i, ns) in net.namespaces.iter().enumerate() {
        let name = format!("host{i}");
        let actor = Proc::spawn_cmd(&ip_bin, &format!("actor-{i}"), &["netns", "exec", ns, path(&actor_bin), "--learner", &c.url, "--token-file", path(&token_file), "--name", &name], &out);
        c.actors.push(actor);
    }
    let s = c.wait_status(60 * S, "a round with both namespaced actors", |s| s.last_round_actors == 2 && s.policy_version >= 2);
    assert_eq!(s.live_actors, 2);
    c.learner_finishes(60 * S);
    c.actors_finish(20 * S);
    let lines = c.progress();
    assert_eq!(lines.len(), 16, "{lines:?}");
    assert!(lines.iter().all(|l| l["actors"].as_array().map(|a| a.len()) == Some(2)), "both actors in every round: {lines:?}");
    eprintln!("multi_host: {} updates over {} namespaces ({:?}) to {}", lines.len(), net.namespaces.len(), net.ns_ips, c.url);
    let _ = std::fs::remove_dir_all(&out);
}
