//! A fleet split over two hosts made of network namespaces: host A runs the launcher with the
//! planner, tracker, simulator and half the robots; host B the agents of the other half. Each
//! host has its own network (a veth pair between them), `/dev/shm` and `/tmp/iceoryx2`, so
//! nothing crosses but zenoh. Making namespaces needs root: the tests are ignored by default and
//! CI runs them as root (`cargo test -p tests --test two_hosts -- --ignored`).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use tests::launcher::{DEADLINE, report, wait};
use tests::{Child, TempDir, binary, unique_namespace, workspace_root};

/// Two network namespaces joined by a veth pair, removed on drop.
struct Hosts {
    a: String,
    b: String,
    /// Host A's address on the link.
    addr_a: String,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("ip runs");
    assert!(out.status.success(), "ip {args:?}: {out:?}");
}

impl Hosts {
    fn new() -> Hosts {
        // Names and a subnet of this process's own, one pair per test.
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed) % 2;
        let n = std::process::id() % 100 * 2 + k + 20;
        let (a, b) = (format!("fleet-a-{n}"), format!("fleet-b-{n}"));
        let (va, vb) = (format!("fa{n}"), format!("fb{n}"));
        let (addr_a, addr_b) = (format!("10.213.{n}.1"), format!("10.213.{n}.2"));
        let hosts = Hosts {
            a: a.clone(),
            b: b.clone(),
            addr_a: addr_a.clone(),
        };
        // What a killed run of this pid left behind.
        for ns in [&a, &b] {
            let _ = Command::new("ip").args(["netns", "del", ns]).output();
        }
        ip(&["netns", "add", &a]);
        ip(&["netns", "add", &b]);
        ip(&[
            "link", "add", &va, "netns", &a, "type", "veth", "peer", "name", &vb, "netns", &b,
        ]);
        for (ns, dev, addr) in [(&a, &va, &addr_a), (&b, &vb, &addr_b)] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/30"), "dev", dev]);
            ip(&["-n", ns, "link", "set", dev, "up"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        hosts
    }

    /// `program args` on host `ns`, in a mount namespace with its own `/dev/shm` and
    /// `/tmp/iceoryx2`.
    fn command(ns: &str, program: &Path, args: &[String]) -> Command {
        let mut cmd = Command::new("ip");
        cmd.args([
            "netns",
            "exec",
            ns,
            "unshare",
            "--mount",
            "--propagation",
            "private",
        ])
        .args(["sh", "-c"])
        .arg(
            "mount -t tmpfs tmpfs /dev/shm && mkdir -p /tmp/iceoryx2 && \
                 mount -t tmpfs tmpfs /tmp/iceoryx2 && exec \"$0\" \"$@\"",
        )
        .arg(program)
        .args(args)
        .current_dir(workspace_root())
        .stdin(Stdio::null());
        cmd
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in [&self.a, &self.b] {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

/// crossing-8 with r1–r4 on host A and r5–r8 on host B over `scheme` (`tcp` or `tls`).
fn split_run(scheme: &str) {
    let dir = TempDir::new(&format!("two-hosts-{scheme}"));
    let hosts = Hosts::new();
    let ns = unique_namespace("split");
    let endpoint = format!("{scheme}/{}:7447", hosts.addr_a);
    let out = dir.0.join("run");
    let mut tls_a = Vec::new();
    let mut tls_b = Vec::new();
    if scheme == "tls" {
        let certs = dir.0.join("certs");
        let made = Command::new(binary("fleet", "fleet"))
            .arg("certs")
            .arg(&certs)
            .args([
                "--name",
                "host-a",
                "--name",
                "host-b",
                "--ip",
                &hosts.addr_a,
            ])
            .output()
            .expect("fleet certs");
        assert!(made.status.success(), "{made:?}");
        tls_a = vec![
            "--tls".to_owned(),
            certs.join("host-a").display().to_string(),
        ];
        tls_b = vec![
            "--tls".to_owned(),
            certs.join("host-b").display().to_string(),
        ];
    }
    let s = |v: &[&str]| v.iter().map(|x| (*x).to_owned()).collect::<Vec<String>>();
    let mut a_args = s(&[
        "run",
        "scenarios/crossing-8.toml",
        "--quiet",
        "--namespace",
        &ns,
    ]);
    a_args.extend(["--out".to_owned(), out.display().to_string()]);
    a_args.extend(s(&[
        "--listen",
        &endpoint,
        "--external-agents",
        "r5,r6,r7,r8",
    ]));
    a_args.extend(tls_a);
    let mut fleet = Child(
        Hosts::command(&hosts.a, &binary("fleet", "fleet"), &a_args)
            .stdout(Stdio::null())
            .spawn()
            .expect("host A's launcher"),
    );
    // Host B's agent waits up to 60 s for host A's launcher to listen.
    let config = dir.0.join("b.json5");
    std::fs::write(
        &config,
        "{ mode: \"client\", connect: { timeout_ms: { client: 60000 }, \
         exit_on_failure: { client: true } }, scouting: { multicast: { enabled: false } } }",
    )
    .expect("host B's zenoh file");
    let mut b_args = s(&[
        "--scenario",
        "scenarios/crossing-8.toml",
        "--robots",
        "r5,r6,r7,r8",
    ]);
    b_args.extend(s(&["--namespace", &ns, "--connect", &endpoint, "--config"]));
    b_args.push(config.display().to_string());
    b_args.extend(tls_b);
    let mut agent = Child::spawn(Hosts::command(
        &hosts.b,
        &binary("robot-agent", "robot-agent"),
        &b_args,
    ));
    let status = wait(&mut fleet, DEADLINE);
    let r = report(&out);
    assert!(
        status.success(),
        "the split run over {scheme} failed ({status}): {r:#}"
    );
    let robots = r["robots"].as_array().expect("robots");
    assert_eq!(robots.len(), 8);
    for robot in robots {
        assert_eq!(robot["arrived"], true, "{robot:#}");
        assert_eq!(robot["collisions"], 0, "{robot:#}");
    }
    assert!(r["contacts"].as_array().is_some_and(Vec::is_empty), "{r:#}");
    let stopped = agent.interrupt(Duration::from_secs(60));
    assert!(
        stopped.is_some_and(|s| s.success()),
        "host B's agent stops on SIGINT: {stopped:?}"
    );
}

#[test]
#[ignore = "needs root (network namespaces): cargo test -p tests --test two_hosts -- --ignored"]
fn crossing_8_split_over_two_hosts_over_tcp() {
    split_run("tcp");
}

#[test]
#[ignore = "needs root (network namespaces): cargo test -p tests --test two_hosts -- --ignored"]
fn crossing_8_split_over_two_hosts_over_tls() {
    split_run("tls");
}
