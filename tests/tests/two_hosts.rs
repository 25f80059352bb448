//! A fleet split over hosts made of network namespaces: host A runs the launcher with the
//! planner, tracker, simulator and half the robots; host B (and C) the agents of the others,
//! directly connected to A or through a `fleet router` of their own. Each host has its own
//! network (a veth pair to A), `/dev/shm` and `/tmp/iceoryx2`, so nothing crosses but zenoh.
//! Making namespaces needs root: the tests are ignored by default and CI runs them as root
//! (`cargo test -p tests --test two_hosts -- --ignored`).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use tests::launcher::{DEADLINE, report, wait};
use tests::{Child, TempDir, binary, unique_namespace, workspace_root};

/// Host A and the other hosts, each joined to A by a veth pair of its own; removed on drop.
struct Hosts {
    a: String,
    others: Vec<Remote>,
}

/// A host other than A, and its link to A.
struct Remote {
    ns: String,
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
    /// Host A and `others` more hosts (B, C, …), each linked to A.
    fn new(others: usize) -> Hosts {
        // Names and subnets of this process's own, one set per test.
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed) % 4;
        let n = std::process::id() % 50 * 4 + k + 20;
        let a = format!("fleet-a-{n}");
        let names: Vec<String> = (0..others)
            .map(|j| format!("fleet-{}-{n}", char::from(b'b' + j as u8)))
            .collect();
        // What a killed run of this pid left behind.
        for ns in std::iter::once(&a).chain(&names) {
            let _ = Command::new("ip").args(["netns", "del", ns]).output();
        }
        ip(&["netns", "add", &a]);
        ip(&["-n", &a, "link", "set", "lo", "up"]);
        let mut hosts = Hosts {
            a: a.clone(),
            others: Vec::new(),
        };
        for (j, ns) in names.into_iter().enumerate() {
            ip(&["netns", "add", &ns]);
            let (va, vo) = (format!("fa{j}-{n}"), format!("fo{j}-{n}"));
            let net = 213 + j;
            let (addr_a, addr_o) = (format!("10.{net}.{n}.1"), format!("10.{net}.{n}.2"));
            ip(&[
                "link", "add", &va, "netns", &a, "type", "veth", "peer", "name", &vo, "netns", &ns,
            ]);
            for (host, dev, addr) in [(&a, &va, &addr_a), (&ns, &vo, &addr_o)] {
                ip(&["-n", host, "addr", "add", &format!("{addr}/30"), "dev", dev]);
                ip(&["-n", host, "link", "set", dev, "up"]);
            }
            ip(&["-n", &ns, "link", "set", "lo", "up"]);
            hosts.others.push(Remote {
                ns,
                addr_a,
                dev_a: va,
            });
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
        for ns in std::iter::once(&self.a).chain(self.others.iter().map(|o| &o.ns)) {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

/// How a split run is made.
struct Split {
    /// `tcp` or `tls`.
    scheme: &'static str,
    /// The hosts beside A: the robots whose agents each runs.
    remotes: Vec<Side>,
    /// The link between A and the first other host goes down for this long once the robots
    /// are on their way.
    link_down: Option<Duration>,
}

/// What a host beside A runs.
struct Side {
    /// The robots of its agent, e.g. `r5,r6`.
    robots: &'static str,
    /// It runs `fleet router`, and its agent reaches host A through it (else directly).
    router: bool,
}

/// Lines of trajectory before the link goes down: every robot some 20 s on its way (crossing-8
/// has 8 robots at 10 states a second and lasts about 108 s).
const LINES_BEFORE_FAULT: usize = 1600;

/// `fleet certs` for host A (with its addresses) and `others` hosts b, c, …; the `--tls`
/// arguments of host A, then of each other host.
fn certify(dir: &Path, addrs_a: &[&str], others: usize) -> (Vec<String>, Vec<Vec<String>>) {
    let certs = dir.join("certs");
    let names: Vec<String> = (0..others)
        .map(|j| format!("host-{}", char::from(b'b' + j as u8)))
        .collect();
    let mut cmd = Command::new(binary("fleet", "fleet"));
    cmd.arg("certs").arg(&certs).args(["--name", "host-a"]);
    for name in &names {
        cmd.args(["--name", name]);
    }
    for addr in addrs_a {
        cmd.args(["--ip", addr]);
    }
    let made = cmd.output().expect("fleet certs");
    assert!(made.status.success(), "{made:?}");
    let tls = |name: &str| vec!["--tls".to_owned(), certs.join(name).display().to_string()];
    (tls("host-a"), names.iter().map(|n| tls(n)).collect())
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

/// Starts on `host` what it runs for the split: a router if asked, and the agent of its
/// robots, connected to `endpoint` (host A's, on its link) directly or through the router.
fn start_side(
    dir: &Path,
    host: &str,
    side: &Side,
    endpoint: &str,
    ns: &str,
    tls: &[String],
) -> (Option<Child>, Child) {
    let mut router = None;
    let agent_endpoint = if side.router {
        let socket = format!(
            "unixsock-stream/{}",
            dir.join(format!("{host}.sock")).display()
        );
        let mut args = strings(&["router", "--listen", &socket, "--connect", endpoint]);
        args.extend(tls.iter().cloned());
        router = Some(Child::spawn(Hosts::command(
            host,
            &binary("fleet", "fleet"),
            &args,
        )));
        socket
    } else {
        endpoint.to_owned()
    };
    // The agent waits up to 60 s for what it connects to.
    let config = dir.join(format!("{host}.json5"));
    std::fs::write(
        &config,
        "{ mode: \"client\", connect: { timeout_ms: { client: 60000 }, \
         exit_on_failure: { client: true } }, scouting: { multicast: { enabled: false } } }",
    )
    .expect("the agent's zenoh file");
    let mut args = strings(&[
        "--scenario",
        "scenarios/crossing-8.toml",
        "--robots",
        side.robots,
    ]);
    args.extend(strings(&[
        "--namespace",
        ns,
        "--connect",
        &agent_endpoint,
        "--config",
    ]));
    args.push(config.display().to_string());
    if !side.router {
        args.extend(tls.iter().cloned());
    }
    let agent = Child::spawn(Hosts::command(
        host,
        &binary("robot-agent", "robot-agent"),
        &args,
    ));
    (router, agent)
}

/// crossing-8 with r1–r4 on host A and the other robots on the hosts of `split.remotes`.
fn split_run(split: &Split) {
    let scheme = split.scheme;
    let dir = TempDir::new(&format!("two-hosts-{scheme}"));
    let hosts = Hosts::new(split.remotes.len());
    let ns = unique_namespace("split");
    let endpoints: Vec<String> = hosts
        .others
        .iter()
        .map(|o| format!("{scheme}/{}:7447", o.addr_a))
        .collect();
    let out = dir.0.join("run");
    let (tls_a, tls_others) = if scheme == "tls" {
        let addrs: Vec<&str> = hosts.others.iter().map(|o| o.addr_a.as_str()).collect();
        certify(&dir.0, &addrs, hosts.others.len())
    } else {
        (Vec::new(), vec![Vec::new(); hosts.others.len()])
    };
    let external: Vec<&str> = split.remotes.iter().map(|r| r.robots).collect();
    let mut a_args = strings(&[
        "run",
        "scenarios/crossing-8.toml",
        "--quiet",
        "--namespace",
        &ns,
        "--external-agents",
        &external.join(","),
    ]);
    a_args.extend(["--out".to_owned(), out.display().to_string()]);
    for endpoint in &endpoints {
        a_args.extend(["--listen".to_owned(), endpoint.clone()]);
    }
    a_args.extend(tls_a);
    let mut fleet = Child(
        Hosts::command(&hosts.a, &binary("fleet", "fleet"), &a_args)
            .stdout(Stdio::null())
            .spawn()
            .expect("host A's launcher"),
    );
    let mut sides: Vec<(Option<Child>, Child)> = Vec::new();
    for (((remote, side), endpoint), tls) in hosts
        .others
        .iter()
        .zip(&split.remotes)
        .zip(&endpoints)
        .zip(&tls_others)
    {
        sides.push(start_side(&dir.0, &remote.ns, side, endpoint, &ns, tls));
    }
    if let Some(down) = split.link_down {
        wait_for_lines(&mut fleet, &out.join("trajectory.csv"), LINES_BEFORE_FAULT);
        let dev = &hosts.others[0].dev_a;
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
    for (_router, mut agent) in sides {
        let stopped = agent.interrupt(Duration::from_secs(60));
        assert!(
            stopped.is_some_and(|s| s.success()),
            "an agent of another host stops on SIGINT: {stopped:?}"
        );
    }
}

const R5_TO_R8: &str = "r5,r6,r7,r8";

#[test]
#[ignore = "needs root (network namespaces): cargo test -p tests --test two_hosts -- --ignored"]
fn crossing_8_split_over_two_hosts_over_tcp() {
    split_run(&Split {
        scheme: "tcp",
        remotes: vec![Side {
            robots: R5_TO_R8,
            router: false,
        }],
        link_down: None,
    });
}

#[test]
#[ignore = "needs root (network namespaces): cargo test -p tests --test two_hosts -- --ignored"]
fn crossing_8_split_over_two_hosts_over_tls_through_host_b_router() {
    split_run(&Split {
        scheme: "tls",
        remotes: vec![Side {
            robots: R5_TO_R8,
            router: true,
        }],
        link_down: None,
    });
}

#[test]
#[ignore = "needs root (network namespaces): cargo test -p tests --test two_hosts -- --ignored"]
fn crossing_8_split_completes_after_the_link_is_down_for_2_s() {
    split_run(&Split {
        scheme: "tcp",
        remotes: vec![Side {
            robots: R5_TO_R8,
            router: false,
        }],
        link_down: Some(Duration::from_secs(2)),
    });
}

#[test]
#[ignore = "needs root (network namespaces): cargo test -p tests --test two_hosts -- --ignored"]
fn crossing_8_split_over_three_hosts_over_tls() {
    split_run(&Split {
        scheme: "tls",
        remotes: vec![
            Side {
                robots: "r5,r6",
                router: true,
            },
            Side {
                robots: "r7,r8",
                router: false,
            },
        ],
        link_down: None,
    });
}
