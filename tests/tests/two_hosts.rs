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
    /// Host A's end of the link.
    dev_a: String,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("ip runs");
    assert!(out.status.success(), "ip {args:?}: {out:?}");
}

impl Hosts {
    fn new() -> Hosts {
        // Names and a subnet of this process's own, one pair per test.
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed) % 3;
        let n = std::process::id() % 70 * 3 + k + 20;
        let (a, b) = (format!("fleet-a-{n}"), format!("fleet-b-{n}"));
        let (va, vb) = (format!("fa{n}"), format!("fb{n}"));
        let (addr_a, addr_b) = (format!("10.213.{n}.1"), format!("10.213.{n}.2"));
        let hosts = Hosts {
            a: a.clone(),
            b: b.clone(),
            addr_a: addr_a.clone(),
            dev_a: va.clone(),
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

/// How a split run is made.
struct Split {
    /// `tcp` or `tls`.
    scheme: &'static str,
    /// Host B runs `fleet router`, and its agent reaches host A through it (else directly).
    router_on_b: bool,
    /// The link between the hosts goes down for this long once the robots are on their way.
    link_down: Option<Duration>,
}

/// Lines of trajectory before the link goes down: every robot some 20 s on its way (crossing-8
/// has 8 robots at 10 states a second and lasts about 108 s).
const LINES_BEFORE_FAULT: usize = 1600;

/// `fleet certs` for host A (with its link address) and host B; their `--tls` arguments.
fn certify(dir: &Path, addr_a: &str) -> (Vec<String>, Vec<String>) {
    let certs = dir.join("certs");
    let made = Command::new(binary("fleet", "fleet"))
        .arg("certs")
        .arg(&certs)
        .args(["--name", "host-a", "--name", "host-b", "--ip", addr_a])
        .output()
        .expect("fleet certs");
    assert!(made.status.success(), "{made:?}");
    let tls = |name: &str| vec!["--tls".to_owned(), certs.join(name).display().to_string()];
    (tls("host-a"), tls("host-b"))
}

/// Waits until `csv` has `lines` lines, while `child` runs.
fn wait_for_lines(child: &mut Child, csv: &Path, lines: usize) {
    let until = std::time::Instant::now() + DEADLINE;
    loop {
        let n = std::fs::read_to_string(csv).map_or(0, |t| t.lines().count());
        if n >= lines {
            return;
        }
        assert!(
            child.0.try_wait().ok().flatten().is_none(),
            "the run ended before {lines} lines of trajectory ({n})"
        );
        assert!(
            std::time::Instant::now() < until,
            "no {lines} lines in time"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| (*x).to_owned()).collect()
}

/// crossing-8 with r1–r4 on host A and r5–r8 on host B.
fn split_run(split: &Split) {
    let scheme = split.scheme;
    let dir = TempDir::new(&format!("two-hosts-{scheme}"));
    let hosts = Hosts::new();
    let ns = unique_namespace("split");
    let endpoint = format!("{scheme}/{}:7447", hosts.addr_a);
    let out = dir.0.join("run");
    let (tls_a, tls_b) = if scheme == "tls" {
        certify(&dir.0, &hosts.addr_a)
    } else {
        (Vec::new(), Vec::new())
    };
    let mut a_args = strings(&[
        "run",
        "scenarios/crossing-8.toml",
        "--quiet",
        "--namespace",
        &ns,
    ]);
    a_args.extend(["--out".to_owned(), out.display().to_string()]);
    a_args.extend(strings(&[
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
    // Host B's router links to host A's launcher (retrying until it listens); the agent
    // reaches host A through it, over the router's unix socket, or else directly.
    let mut _router = None;
    let agent_endpoint = if split.router_on_b {
        let socket = format!("unixsock-stream/{}", dir.0.join("b.sock").display());
        let mut r_args = strings(&["router", "--listen", &socket, "--connect", &endpoint]);
        r_args.extend(tls_b.iter().cloned());
        _router = Some(Child::spawn(Hosts::command(
            &hosts.b,
            &binary("fleet", "fleet"),
            &r_args,
        )));
        socket
    } else {
        endpoint.clone()
    };
    // Host B's agent waits up to 60 s for what it connects to.
    let config = dir.0.join("b.json5");
    std::fs::write(
        &config,
        "{ mode: \"client\", connect: { timeout_ms: { client: 60000 }, \
         exit_on_failure: { client: true } }, scouting: { multicast: { enabled: false } } }",
    )
    .expect("host B's zenoh file");
    let mut b_args = strings(&[
        "--scenario",
        "scenarios/crossing-8.toml",
        "--robots",
        "r5,r6,r7,r8",
    ]);
    b_args.extend(strings(&[
        "--namespace",
        &ns,
        "--connect",
        &agent_endpoint,
        "--config",
    ]));
    b_args.push(config.display().to_string());
    if !split.router_on_b {
        b_args.extend(tls_b);
    }
    let mut agent = Child::spawn(Hosts::command(
        &hosts.b,
        &binary("robot-agent", "robot-agent"),
        &b_args,
    ));
    if let Some(down) = split.link_down {
        wait_for_lines(&mut fleet, &out.join("trajectory.csv"), LINES_BEFORE_FAULT);
        let dev = &hosts.dev_a;
        ip(&["-n", &hosts.a, "link", "set", dev, "down"]);
        // The fault lasts this long: the one wait of a fixed length, and what is tested.
        std::thread::sleep(down);
        ip(&["-n", &hosts.a, "link", "set", dev, "up"]);
        assert!(
            fleet.0.try_wait().ok().flatten().is_none(),
            "the run was still on when the link came back"
        );
    }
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
    split_run(&Split {
        scheme: "tcp",
        router_on_b: false,
        link_down: None,
    });
}

#[test]
#[ignore = "needs root (network namespaces): cargo test -p tests --test two_hosts -- --ignored"]
fn crossing_8_split_over_two_hosts_over_tls_through_host_b_router() {
    split_run(&Split {
        scheme: "tls",
        router_on_b: true,
        link_down: None,
    });
}

#[test]
#[ignore = "needs root (network namespaces): cargo test -p tests --test two_hosts -- --ignored"]
fn crossing_8_split_completes_after_the_link_is_down_for_2_s() {
    split_run(&Split {
        scheme: "tcp",
        router_on_b: false,
        link_down: Some(Duration::from_secs(2)),
    });
}
