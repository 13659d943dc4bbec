//! Roles on other hosts. Two "hosts" are two iceoryx2 run prefixes (no shared
//! memory in common) joined only through zenoh: over loopback, and with the agent in a
//! network namespace of its own behind a veth pair (as root, which CI is).
#![cfg(feature = "zenoh")]

use mdb_orchestrator::netns::{self, Netns};
use mdb_tests::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// An `orchestrator agent`, killed when dropped.
struct Agent {
    child: Child,
    log: PathBuf,
}

impl Agent {
    fn start(wrapper: &[&str], listen: &str, work: &Path, extra: &[&str]) -> Self {
        std::fs::create_dir_all(work).unwrap();
        let log = work.join("agent.log");
        let err = std::fs::File::create(&log).unwrap();
        let orchestrator = bin("orchestrator");
        let mut cmd = netns::command(wrapper, &orchestrator);
        let child = cmd
            .args(["agent", "--listen", listen])
            .args(extra)
            .arg("--work-dir")
            .arg(work)
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .expect("the agent starts");
        let me = Self { child, log };
        wait_for("the agent to listen", || me.said("agent: listening"));
        me
    }
    fn said(&self, what: &str) -> bool {
        std::fs::read_to_string(&self.log).is_ok_and(|t| t.contains(what))
    }
}

impl Drop for Agent {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Waits for a life in the background to end, killing it after two minutes.
fn finish(up: &mut Child) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = up.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = up.kill();
            panic!("the life did not end within 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The paper's walk (`experiments/walk-2002.toml`): what a split config's values are over
/// (`base = "paper"`: its lives are cheaper than the default's), and so the experiment of the
/// single-host lives it is compared with.
fn paper_file() -> String {
    shipped("walk-2002.toml").to_string_lossy().into_owned()
}

fn split_config(dir: &Path, endpoint: &str, iterations: u32, extra: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("split.toml");
    std::fs::write(
        &p,
        format!(
            "base = \"paper\"\niterations = {iterations}\nseed = 5\n{extra}[hosts.robot]\nendpoint = \"{endpoint}\"\n[placement]\nenvironment = \"robot\"\n"
        ),
    )
    .unwrap();
    p
}

/// The one agent run directory under `work`.
fn agent_run(work: &Path) -> PathBuf {
    let runs: Vec<PathBuf> =
        std::fs::read_dir(work).unwrap().flatten().map(|e| e.path()).filter(|p| p.is_dir()).collect();
    assert_eq!(runs.len(), 1, "one run on the agent: {runs:?}");
    runs[0].clone()
}

/// A split life against the single-host life of the same seed: the same records, to the byte.
fn assert_same_life(split: &Path, local: &Path) {
    for f in ["iterations.csv", "trajectory.csv"] {
        let (a, b) = (std::fs::read(split.join(f)).unwrap(), std::fs::read(local.join(f)).unwrap());
        assert!(a.len() > 1000, "{f} holds the life");
        assert!(a == b, "{f} differs between the split life and the single-host one");
    }
    let (_, rows) = csv(&split.join("iterations.csv"));
    assert_eq!(rows.len(), 60);
}

fn check_split_records(split: &Path, work: &Path) {
    // The status names each role's host; the environment ran behind the agent.
    let st = json(&split.join("status.json"));
    let roles = st["roles"].as_array().unwrap();
    let host = |r: &str| roles.iter().find(|x| x["role"] == r).map(|x| x["host"].clone()).unwrap();
    assert_eq!(host("environment"), "robot");
    assert!(host("world-evolver").is_null(), "unplaced roles run here");
    let out = Command::new(bin("orchestrator")).args(["status"]).arg(split).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let env_line = text.lines().find(|l| l.starts_with("environment")).unwrap_or_default().to_string();
    assert!(env_line.contains("robot"), "{text}");
    assert!(text.lines().any(|l| l.starts_with("world-evolver") && l.contains("local")), "{text}");
    // The agent's own run directory: the environment's log and pair log are there, not here,
    // and its iceoryx2 prefix is not the orchestrator's.
    let there = agent_run(work);
    assert!(there.join("logs/environment.log").is_file());
    assert!(!split.join("logs/environment.log").exists(), "the environment did not run on this host");
    let (p1, p2) = (json(&split.join("run.json"))["prefix"].clone(), json(&there.join("run.json"))["prefix"].clone());
    assert_ne!(p1, p2, "two hosts, two iceoryx2 domains");
    let summary = json(&split.join("summary.json"));
    assert_eq!(summary["transport"], "ipc+zenoh");
    assert!(summary["processes"]["environment"]["cpu_seconds"].as_f64().unwrap() > 0.0, "{summary}");
}

#[test]
fn a_life_with_the_environment_behind_an_agent_is_the_same_life() {
    let dir = scratch("split-loopback");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let work = dir.join("agent");
    let agent = Agent::start(&[], &endpoint, &work, &[]);
    let split = dir.join("split");
    let t0 = Instant::now();
    assert_ok(&up(&split, &["--config", split_config(&dir, &endpoint, 60, "").to_str().unwrap()]));
    let split_s = t0.elapsed();
    let local = dir.join("local");
    assert_ok(&up(&local, &["--iterations", "60", "--seed", "5", "--config", &paper_file()]));
    assert_same_life(&split, &local);
    check_split_records(&split, &work);
    assert!(agent.said("ended"), "the agent saw its run end");
    eprintln!("split life over loopback: {:.1} s", split_s.as_secs_f64());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_agent_is_named_with_its_endpoint_and_how_to_start_it() {
    let dir = scratch("split-noagent");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let cfg = split_config(&dir, &endpoint, 60, "[timeouts]\nstartup_seconds = 3\n");
    let out = up(&dir.join("run"), &["--config", cfg.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("host robot") && err.contains(&endpoint) && err.contains("orchestrator agent --listen"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Voluntary context switches of a process's main thread: how often it woke.
fn wakeups(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/status")).expect("the agent's status");
    let line = status.lines().find(|l| l.starts_with("voluntary_ctxt_switches:")).expect("its switches");
    line.split_whitespace().nth(1).and_then(|v| v.parse().ok()).expect("a count")
}

#[test]
fn an_idle_agent_sleeps_until_asked_and_sigterm_ends_it() {
    let dir = scratch("agent-idle");
    let agent = Agent::start(&[], &format!("tcp/127.0.0.1:{}", free_port()), &dir.join("agent"), &[]);
    let pid = agent.child.id();
    let before = wakeups(pid);
    std::thread::sleep(Duration::from_millis(1500));
    let woke = wakeups(pid) - before;
    // It sleeps on its channel of start requests (it looked at a stop flag 5 times a second).
    assert!(woke <= 1, "the idle agent's main thread woke {woke} times in 1.5 s");
    // SAFETY: signalling our own child, not yet reaped.
    assert_eq!(unsafe { libc::kill(pid as i32, libc::SIGTERM) }, 0);
    wait_for("the agent to stop on SIGTERM", || agent.said("agent: stopped"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_life_with_the_environment_in_another_network_namespace_is_the_same_life() {
    if !netns::available() {
        eprintln!("skipped: network namespaces need root and iproute2 (CI runs as root and installs it)");
        return;
    }
    let tag = format!("{}s", std::process::id() % 100_000);
    let Some(ns) = Netns::new(&tag, "10.231.7.1", "10.231.7.2") else {
        panic!("could not make the namespace mdb-{tag} and its veth pair (ip netns add, ip link add … type veth)");
    };
    let dir = scratch("split-netns");
    let endpoint = "tcp/10.231.7.2:7447";
    let work = dir.join("agent");
    let agent = Agent::start(&ns.exec(), endpoint, &work, &[]);
    let split = dir.join("split");
    let t0 = Instant::now();
    assert_ok(&up(&split, &["--config", split_config(&dir, endpoint, 60, "").to_str().unwrap()]));
    let split_s = t0.elapsed();
    let local = dir.join("local");
    assert_ok(&up(&local, &["--iterations", "60", "--seed", "5", "--config", &paper_file()]));
    assert_same_life(&split, &local);
    check_split_records(&split, &work);
    eprintln!("split life across namespaces: {:.1} s", split_s.as_secs_f64());
    drop(agent);
    drop(ns);
    std::thread::sleep(Duration::from_millis(10));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_partition_mid_life_loses_no_pair_and_marks_the_stale_iterations() {
    if !netns::available() {
        eprintln!("skipped: network namespaces need root and iproute2 (CI runs as root and installs it)");
        return;
    }
    let tag = format!("{}p", std::process::id() % 100_000);
    let Some(ns) = Netns::new(&tag, "10.231.8.1", "10.231.8.2") else {
        panic!("could not make the namespace mdb-{tag} and its veth pair");
    };
    let dir = scratch("split-partition");
    let endpoint = "tcp/10.231.8.2:7447";
    let work = dir.join("agent");
    let _agent = Agent::start(&ns.exec(), endpoint, &work, &[]);
    // The environment waits half a second for a strategy, then acts on its last one (stale).
    let cfg = split_config(&dir, endpoint, 150, "[timeouts]\npeer_seconds = 0.5\n");
    let split = dir.join("split");
    let mut up = spawn_up(&split, &["--config", cfg.to_str().unwrap()]);
    let rows =
        |d: &Path| std::fs::read_to_string(d.join("iterations.csv")).map_or(0, |t| t.lines().count().saturating_sub(1));
    wait_for("30 iterations", || rows(&split) >= 30);
    let cut = rows(&split);
    assert!(ns.link(false), "cut the link");
    std::thread::sleep(Duration::from_secs(3));
    let during = rows(&split);
    assert!(ns.link(true), "restore the link");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = up.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "the life did not end after the link came back");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(status.success(), "the split life failed after the partition: see {}", split.display());
    // No gap, no duplicate: every iteration once, in order.
    let (h, r) = csv(&split.join("iterations.csv"));
    let its: Vec<u64> = column(&h, &r, "iteration").iter().map(|v| v.parse().unwrap()).collect();
    assert_eq!(its, (1..=150).collect::<Vec<u64>>());
    // The robot went on alone while cut off, and those iterations are marked.
    let stale: Vec<u64> =
        column(&h, &r, "stale").iter().zip(&its).filter(|(s, _)| **s == "1").map(|(_, k)| *k).collect();
    assert!(!stale.is_empty(), "no stale iteration while the link was down (rows {cut} to {during})");
    assert!(stale.iter().all(|k| *k as usize > cut.saturating_sub(2)), "stale only from the cut on: {stale:?}");
    // Every pair reached the models: each row has the world model of its own iteration, and the
    // orchestrator's host holds the environment host's pair log, byte for byte.
    assert!(column(&h, &r, "world_model_mse").iter().all(|m| m.parse::<f64>().is_ok_and(f64::is_finite)));
    let there = std::fs::read(agent_run(&work).join("pairs.log")).unwrap();
    let here = std::fs::read(split.join("pairs.log")).unwrap();
    assert!(there.len() > 150 * 40 && there == here, "the pair logs of the two hosts differ");
    let ev = events(&split);
    assert!(!ev.iter().any(|e| e["event"] == "hung" || e["event"] == "error"), "{ev:?}");
    eprintln!(
        "partition: link down 3 s from iteration {cut} ({during} recorded by its end); stale iterations {stale:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A certificate authority and certificates signed by it for 127.0.0.1 (openssl), in `dir`.
fn certificates(dir: &Path) -> bool {
    let script = r#"set -e
ext="basicConstraints=CA:FALSE\nsubjectAltName=IP:127.0.0.1,DNS:localhost\nextendedKeyUsage=serverAuth,clientAuth\nkeyUsage=digitalSignature,keyEncipherment"
ca() { openssl req -x509 -newkey rsa:2048 -nodes -keyout $1.key -out $1.pem -days 2 -subj "/CN=$1" 2>/dev/null; }
leaf() { openssl req -newkey rsa:2048 -nodes -keyout $1.key -out $1.csr -subj "/CN=$1" 2>/dev/null
  openssl x509 -req -in $1.csr -CA $2.pem -CAkey $2.key -CAcreateserial -out $1.pem -days 2 -extfile <(printf "$ext") 2>/dev/null; }
ca ca; leaf agent ca; leaf orchestrator ca; ca other-ca; leaf intruder other-ca
"#;
    std::fs::create_dir_all(dir).unwrap();
    Command::new("bash").arg("-c").arg(script).current_dir(dir).status().is_ok_and(|s| s.success())
}

#[test]
fn over_mutual_tls_the_run_admits_only_peers_signed_by_its_authority() {
    if Command::new("openssl").arg("version").output().is_err() {
        eprintln!("skipped: needs openssl to make the certificates (CI installs it)");
        return;
    }
    let dir = scratch("split-tls");
    let certs = dir.join("certs");
    assert!(certificates(&certs), "openssl could not make the test certificates");
    let port = free_port();
    let work = dir.join("agent");
    let c = |f: &str| certs.join(f).display().to_string();
    let (ca, cert, key) = (c("ca.pem"), c("agent.pem"), c("agent.key"));
    let listen = format!("tls/127.0.0.1:{port}");
    // A tls/ endpoint without the TLS files is refused, naming them.
    let out = Command::new(bin("orchestrator"))
        .args(["agent", "--listen", &listen, "--work-dir"])
        .arg(&work)
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--tls-ca"), "{out:?}");
    let agent = Agent::start(&[], &listen, &work, &["--tls-ca", &ca, "--tls-cert", &cert, "--tls-key", &key]);
    let tls = |name: &str| {
        format!(
            "[tls]\nca = \"{}\"\ncert = \"{}\"\nkey = \"{}\"\n",
            c("ca.pem"),
            c(&format!("{name}.pem")),
            c(&format!("{name}.key"))
        )
    };
    // The run's own orchestrator, with a certificate of the run's authority: the same life.
    let good = dir.join("good");
    let cfg = split_config(&good, &listen, 60, "");
    std::fs::write(&cfg, std::fs::read_to_string(&cfg).unwrap() + &tls("orchestrator")).unwrap();
    assert_ok(&up(&good.join("run"), &["--config", cfg.to_str().unwrap()]));
    let local = dir.join("local");
    assert_ok(&up(&local, &["--iterations", "60", "--seed", "5", "--config", &paper_file()]));
    assert_same_life(&good.join("run"), &local);
    // Peers without the certificate: one signed by another authority, and one without TLS.
    // Neither joins: no agent answers them, and the agent starts no run for them.
    for (name, endpoint, extra) in
        [("intruder", listen.clone(), tls("intruder")), ("plain", format!("tcp/127.0.0.1:{port}"), String::new())]
    {
        let d = dir.join(name);
        let cfg = split_config(&d, &endpoint, 60, "[timeouts]\nstartup_seconds = 3\n");
        std::fs::write(&cfg, std::fs::read_to_string(&cfg).unwrap() + &extra).unwrap();
        let out = up(&d.join("run"), &["--config", cfg.to_str().unwrap()]);
        assert!(!out.status.success(), "{name} joined the run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("no agent answered"), "{name}: {err}");
    }
    let runs = std::fs::read_dir(&work).unwrap().flatten().filter(|e| e.path().is_dir()).count();
    assert_eq!(runs, 1, "the agent served only the run with the right certificate");
    drop(agent);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_role_killed_behind_the_agent_or_here_is_restarted_and_the_life_is_unchanged() {
    let dir = scratch("split-kills");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let work = dir.join("agent");
    let _agent = Agent::start(&[], &endpoint, &work, &[]);
    let cfg = split_config(&dir, &endpoint, 120, "");
    let split = dir.join("split");
    let mut up_split = spawn_up(&split, &["--config", cfg.to_str().unwrap()]);
    // The environment on the agent's host (its agent restarts it), then a model evolver here,
    // which catches up from this host's mirror of the pair log.
    let env = kill_after(&split, 20, "environment");
    let world = kill_after(&split, 60, "world-evolver");
    let status = finish(&mut up_split);
    assert!(status.success(), "the split life failed after the kills: see {}", split.display());
    let local = dir.join("local");
    assert_ok(&up(&local, &["--iterations", "120", "--seed", "5", "--config", &paper_file()]));
    for f in ["iterations.csv", "trajectory.csv"] {
        assert!(std::fs::read(split.join(f)).unwrap() == std::fs::read(local.join(f)).unwrap(), "{f} differs");
    }
    // Both were restarted: each came back as a new process and rejoined the cycle.
    let ev = events(&split);
    for (role, old) in [("environment", env), ("world-evolver", world)] {
        assert!(
            ev.iter().any(|e| e["event"] == "rejoined" && e["role"] == role && e["pid"].as_u64() != Some(old)),
            "{role}: {ev:?}"
        );
    }
    let st = json(&split.join("status.json"));
    let restarts =
        |r: &str| st["roles"].as_array().unwrap().iter().find(|x| x["role"] == r).unwrap()["restarts"].as_u64();
    assert_eq!((restarts("environment"), restarts("world-evolver")), (Some(1), Some(1)));
    let there = events(&agent_run(&work));
    assert!(there.iter().any(|e| e["event"] == "restart" && e["role"] == "environment"), "{there:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn when_the_orchestrator_dies_the_remote_roles_exit_and_the_agent_serves_the_next_run() {
    let dir = scratch("split-orphans");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let work = dir.join("agent");
    let agent = Agent::start(&[], &endpoint, &work, &[]);
    let cfg = split_config(&dir, &endpoint, 300, "");
    let first = dir.join("first");
    let mut up1 = spawn_up(&first, &["--config", cfg.to_str().unwrap()]);
    let env = {
        wait_for("the life to progress", || {
            std::fs::read_to_string(first.join("iterations.csv")).is_ok_and(|t| t.lines().count() > 10)
        });
        pid_of(&first, "environment").expect("the environment's pid")
    };
    assert!(alive(env));
    up1.kill().unwrap();
    up1.wait().unwrap();
    let t0 = Instant::now();
    while alive(env) {
        assert!(t0.elapsed() < Duration::from_secs(15), "the environment outlived its orchestrator by 15 s");
        std::thread::sleep(Duration::from_millis(50));
    }
    eprintln!("the remote environment exited {:.2} s after its orchestrator was killed", t0.elapsed().as_secs_f64());
    wait_for("the agent to end the run", || agent.said("ended"));
    // The agent is free again: the next run goes through.
    let cfg2 = split_config(&dir.join("second"), &endpoint, 10, "");
    assert_ok(&up(&dir.join("second/run"), &["--config", cfg2.to_str().unwrap()]));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_agent_that_comes_back_resumes_its_roles_and_the_life_is_unchanged() {
    let dir = scratch("split-agent-kill");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let work = dir.join("agent");
    let mut agent = Agent::start(&[], &endpoint, &work, &[]);
    let cfg = split_config(&dir, &endpoint, 120, "");
    let split = dir.join("split");
    let mut up_split = spawn_up(&split, &["--config", cfg.to_str().unwrap()]);
    wait_for("the life to progress", || {
        std::fs::read_to_string(split.join("iterations.csv")).is_ok_and(|t| t.lines().count() > 30)
    });
    let env = pid_of(&split, "environment").unwrap();
    // SIGKILL of the agent: its environment dies with it.
    agent.child.kill().unwrap();
    agent.child.wait().unwrap();
    wait_for("the environment to die with its agent", || !alive(env));
    // What keeps the agent running there (systemd, a Slurm step) starts it again.
    std::thread::sleep(Duration::from_secs(1));
    let log = work.join("agent.log");
    std::fs::rename(&log, work.join("agent-1.log")).unwrap();
    let _again = Agent::start(&[], &endpoint, &work, &[]);
    let status = finish(&mut up_split);
    assert!(status.success(), "the split life failed after its agent was killed: see {}", split.display());
    let local = dir.join("local");
    assert_ok(&up(&local, &["--iterations", "120", "--seed", "5", "--config", &paper_file()]));
    for f in ["iterations.csv", "trajectory.csv"] {
        assert!(std::fs::read(split.join(f)).unwrap() == std::fs::read(local.join(f)).unwrap(), "{f} differs");
    }
    let ev = events(&split);
    assert!(ev.iter().any(|e| e["event"] == "host-lost" && e["host"] == "robot"), "{ev:?}");
    assert!(ev.iter().any(|e| e["event"] == "host-back" && e["host"] == "robot"), "{ev:?}");
    assert!(ev.iter().any(|e| e["event"] == "rejoined" && e["role"] == "environment"), "{ev:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
