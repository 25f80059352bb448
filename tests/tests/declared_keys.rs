//! A wildcard subscriber that declares the exact keys it expects (`Bus::subscribe_among`)
//! still gets everything its wildcard matches: the samples of the declared keys, those of a
//! key it did not declare, and garbage as garbage.

use std::time::Duration;

use map::motion::Twist;
use proto::codec::WireEncoding;
use proto::msg::VelocityCommand;
use tests::{TempDir, listening_bus, unique_namespace};
use transport::Incoming;

#[tokio::test(flavor = "multi_thread")]
async fn a_subscriber_among_declared_keys_gets_every_key_its_wildcard_matches() {
    let ns = unique_namespace("declared");
    let dir = TempDir::new("declared");
    let endpoint = dir.endpoint(&ns);
    let router = listening_bus(&ns, &endpoint, false).await;
    let mut config = transport::TransportConfig::new(&ns);
    config.connect = vec![endpoint.clone()];
    config.mode = Some(transport::ZenohMode::Client);
    config.shm = false;
    let client = transport::Bus::open(config, proto::keys::Role::Client)
        .await
        .expect("client bus");
    let keys = client.keys().clone();
    let declared = keys
        .for_robots(["r1", "r2"], proto::keys::Keys::robot_cmd)
        .expect("keys");
    let mut inbox = client
        .subscribe_among::<VelocityCommand>(&keys.all_robot_cmds(), &declared, 64)
        .await
        .expect("subscriber");
    let mut publishers = Vec::new();
    for id in ["r1", "r2", "r3"] {
        let key = keys.robot_cmd(id).expect("key");
        publishers.push((
            id,
            router
                .publisher::<VelocityCommand>(&key)
                .await
                .expect("pub"),
        ));
    }
    let garbage = router
        .raw_publisher(&keys.robot_cmd("r1").expect("key"))
        .await
        .expect("raw publisher");
    // Until every robot's command and one malformed sample came, republishing: the
    // subscription reaches the router some time after it was made.
    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    let (mut seen, mut malformed) = (std::collections::BTreeSet::new(), 0);
    while seen.len() < 3 || malformed == 0 {
        assert!(
            tokio::time::Instant::now() < deadline,
            "heard {seen:?} and {malformed} malformed samples"
        );
        for (id, publisher) in &publishers {
            let cmd = VelocityCommand::new(id, 1.0, Twist::ZERO);
            publisher.put(&cmd).await.expect("put");
        }
        let junk = b"not a command".to_vec();
        garbage.put(junk, WireEncoding::Json).await.expect("put");
        let wait = tokio::time::sleep(Duration::from_millis(200));
        tokio::pin!(wait);
        loop {
            tokio::select! {
                _ = &mut wait => break,
                incoming = inbox.recv() => match incoming.expect("open") {
                    Incoming::Message { key, message } => {
                        assert_eq!(proto::keys::robot_of(&key), Some(message.robot.as_str()));
                        seen.insert(message.robot);
                    }
                    Incoming::Malformed { .. } => malformed += 1,
                },
            }
        }
    }
    assert_eq!(
        seen.into_iter().collect::<Vec<_>>(),
        ["r1", "r2", "r3"],
        "the declared keys and the one not declared"
    );
}
