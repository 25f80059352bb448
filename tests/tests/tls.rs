//! TLS links with mutual authentication, on loopback: certificates from `fleet certs`, a
//! listener with `--tls`, and the peers it must refuse (no certificate, another authority,
//! plain tcp).

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use proto::keys::Role;
use proto::msg::TrackBatch;
use tests::{Child, TempDir, binary, free_port, unique_namespace};
use transport::{Bus, TlsIdentity, TransportConfig, ZenohMode};

const DEADLINE: Duration = Duration::from_secs(30);

/// `fleet certs DIR --name NAME...`.
fn certs(dir: &Path, names: &[&str]) {
    let mut cmd = Command::new(binary("fleet", "fleet"));
    cmd.arg("certs").arg(dir);
    for n in names {
        cmd.args(["--name", n]);
    }
    let out = cmd.output().expect("fleet certs runs");
    assert!(out.status.success(), "fleet certs: {out:?}");
}

fn client_config(ns: &str, endpoint: &str, tls: Option<TlsIdentity>) -> TransportConfig {
    let mut config = TransportConfig::new(ns);
    config.connect = vec![endpoint.to_owned()];
    config.mode = Some(ZenohMode::Client);
    config.shm = false;
    config.tls = tls;
    config
}

#[tokio::test(flavor = "multi_thread")]
async fn mutual_tls_admits_its_own_and_refuses_the_rest() {
    let dir = TempDir::new("tls");
    let (fleet, other) = (dir.0.join("fleet"), dir.0.join("other"));
    certs(&fleet, &["hub", "agent"]);
    certs(&other, &["stranger"]);
    let ns = unique_namespace("tls");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let mut config = TransportConfig::new(&ns);
    config.listen = vec![endpoint.clone()];
    config.mode = Some(ZenohMode::Router);
    config.shm = false;
    config.tls = Some(TlsIdentity::at(&fleet.join("hub")));
    let hub = Bus::open(config, Role::Client)
        .await
        .expect("a TLS listener");
    let mut sub = hub
        .hot_subscriber::<TrackBatch>(&hub.keys().tracks())
        .await
        .expect("subscriber");
    let _token = hub.announce(Role::Client, "listener").await.expect("token");

    // A process with a certificate of the fleet's authority (`--tls DIR/NAME`) gets through.
    let mut cmd = Command::new(binary("cli", "fleet-bus"));
    cmd.args([
        "--namespace",
        &ns,
        "--connect",
        &endpoint,
        "--mode",
        "client",
    ])
    .arg("--tls")
    .arg(fleet.join("agent"))
    .args([
        "--no-shm",
        "publish-tracks",
        "--count",
        "5",
        "--interval-ms",
        "5",
    ])
    .args(["--tracks", "2", "--after", "listener"]);
    let _publisher = Child::spawn(cmd);
    for _ in 0..5 {
        let r = tokio::time::timeout(DEADLINE, sub.recv())
            .await
            .expect("samples over TLS in time")
            .expect("open");
        assert_eq!(r.message.tracks.len(), 2);
    }

    // The rest cannot connect: a client that trusts the fleet's authority but has no
    // certificate of its own (the listener asks for one), one whose certificate is of another
    // authority (the listener refuses it), one entirely of another authority (it refuses the
    // listener too), and plain tcp on the TLS port.
    let file = |name: &str, tls: &str| {
        let path = dir.0.join(format!("{name}.json5"));
        let text = format!("{{ transport: {{ link: {{ tls: {{ {tls} }} }} }} }}");
        std::fs::write(&path, text).expect("config file");
        let mut config = client_config(&ns, &endpoint, None);
        config.zenoh_config = Some(path);
        config
    };
    let q = |p: std::path::PathBuf| format!("{:?}", p.display().to_string());
    let anonymous = file(
        "anonymous",
        &format!("root_ca_certificate: {}", q(fleet.join("ca.pem"))),
    );
    let impostor = file(
        "impostor",
        &format!(
            "root_ca_certificate: {}, connect_certificate: {}, connect_private_key: {}, enable_mtls: true",
            q(fleet.join("ca.pem")),
            q(other.join("stranger.pem")),
            q(other.join("stranger.key"))
        ),
    );
    let stranger = client_config(
        &ns,
        &endpoint,
        Some(TlsIdentity::at(&other.join("stranger"))),
    );
    let plain = client_config(&ns, &endpoint.replacen("tls/", "tcp/", 1), None);
    for (who, config) in [
        ("no certificate", anonymous),
        ("a certificate of another authority", impostor),
        ("another authority altogether", stranger),
        ("plain tcp", plain),
    ] {
        let err = Bus::open(config, Role::Client).await.expect_err(who);
        eprintln!("{who}: refused ({err})");
    }
    // The one admitted is still there.
    let admitted = client_config(&ns, &endpoint, Some(TlsIdentity::at(&fleet.join("agent"))));
    Bus::open(admitted, Role::Client)
        .await
        .expect("the fleet's own certificate")
        .close()
        .await;
    // A `--tls` whose files are not there is a clear error before any connection.
    let missing = client_config(&ns, &endpoint, Some(TlsIdentity::at(&fleet.join("nobody"))));
    let err = Bus::open(missing, Role::Client)
        .await
        .expect_err("missing files");
    assert!(err.to_string().contains("nobody.pem is missing"), "{err}");
    hub.close().await;
}

/// docs/deploy.md's mutual TLS pair, on loopback: `planner serve --listen tls/… --tls
/// certs/host-a` and `planner request --connect tls/… --tls certs/host-b`, with the
/// certificates `fleet certs certs --name host-a --name host-b` makes.
#[tokio::test(flavor = "multi_thread")]
async fn the_planner_serves_and_answers_over_mutual_tls() {
    let dir = TempDir::new("tls-planner");
    let certs_dir = dir.0.join("certs");
    certs(&certs_dir, &["host-a", "host-b"]);
    let ns = unique_namespace("tlsplan");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let mut serve = Command::new(binary("planner", "planner"));
    serve
        .args([
            "serve",
            "--namespace",
            &ns,
            "--listen",
            &endpoint,
            "--scenario",
        ])
        .arg(tests::workspace_root().join("scenarios/env2.toml"))
        .arg("--tls")
        .arg(certs_dir.join("host-a"));
    let _serve = Child::spawn(serve);
    // Ready when a client of the same authority sees the planner's token (a client gives up
    // at once while nothing listens yet, so it tries again until the deadline).
    let host_b = || Some(TlsIdentity::at(&certs_dir.join("host-b")));
    let watcher = tokio::time::timeout(DEADLINE, async {
        loop {
            if let Ok(bus) = Bus::open(client_config(&ns, &endpoint, host_b()), Role::Client).await
            {
                break bus;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await
    .expect("the planner listens over TLS in time");
    watcher
        .wait_for(Role::Planner, DEADLINE)
        .await
        .expect("the planner is up");
    let out = Command::new(binary("planner", "planner"))
        .args(["request", "--start", "30,30", "--goal", "160,160", "--json"])
        .args([
            "--iterations",
            "1000",
            "--namespace",
            &ns,
            "--connect",
            &endpoint,
        ])
        .arg("--tls")
        .arg(certs_dir.join("host-b"))
        .output()
        .expect("planner request runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(json["feasible"], true, "{json}");
    watcher.close().await;
}
