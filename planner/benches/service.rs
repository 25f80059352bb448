//! The planner service's overhead: plan round trip over zenoh on loopback minus the planning
//! time the service reports, p50 and p99, for both encodings.
//!
//! `cargo bench -p planner --bench service`. Service and client run in this process on two
//! zenoh sessions joined by a TCP loopback link, the deployment's shape on one host.

use std::sync::Arc;
use std::time::{Duration, Instant};

use planner::service::{self, ServiceConfig, ServiceStats};
use proto::Scenario;
use proto::codec::WireEncoding;
use proto::keys::Role;
use proto::msg::PlanRequest;
use transport::{Bus, TransportConfig};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let scenario = Scenario::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/env2.toml"
        ))
        .expect("env2");
        // A free loopback port for this run.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("port");
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let ns = format!("bench-{}", std::process::id());
        let mut server = TransportConfig::new(&ns);
        server.listen = vec![endpoint.clone()];
        server.shm = false;
        let bus = Arc::new(Bus::open(server, Role::Planner).await.expect("service bus"));
        let shutdown = tokio_util::sync::CancellationToken::new();
        let task = tokio::spawn(service::run(
            ServiceConfig::new(scenario),
            bus.clone(),
            shutdown.clone(),
            Arc::new(ServiceStats::default()),
        ));
        println!("plan round trip minus planning time (open map, T = 60), 500 requests each");
        println!(
            "{:<8} {:>12} {:>12} {:>12} {:>12}",
            "encoding", "overhead p50", "overhead p99", "rtt p50", "plan p50"
        );
        for encoding in [WireEncoding::Bincode, WireEncoding::Json] {
            let mut client = TransportConfig::new(&ns);
            client.connect = vec![endpoint.clone()];
            client.shm = false;
            client.encoding = encoding;
            let c = Bus::open(client, Role::Client).await.expect("client bus");
            c.wait_for(Role::Planner, Duration::from_secs(10))
                .await
                .expect("service");
            let request = PlanRequest {
                iterations: Some(60),
                obstacles: Some(Vec::new()),
                ..PlanRequest::new("bench", [30.0, 30.0], [160.0, 160.0])
            };
            for _ in 0..50 {
                let _ = c.request_plan(&request, Duration::from_secs(5)).await;
            }
            let (mut overhead, mut rtt, mut plan) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..500 {
                let t = Instant::now();
                let reply = c
                    .request_plan(&request, Duration::from_secs(5))
                    .await
                    .expect("reply");
                let us = t.elapsed().as_secs_f64() * 1e6;
                rtt.push(us);
                plan.push(reply.elapsed_ms * 1e3);
                overhead.push(us - reply.elapsed_ms * 1e3);
            }
            for v in [&mut overhead, &mut rtt, &mut plan] {
                v.sort_by(f64::total_cmp);
            }
            println!(
                "{:<8} {:>9.1} µs {:>9.1} µs {:>9.1} µs {:>9.1} µs",
                format!("{encoding:?}").to_lowercase(),
                percentile(&overhead, 0.5),
                percentile(&overhead, 0.99),
                percentile(&rtt, 0.5),
                percentile(&plan, 0.5)
            );
            c.close().await;
        }
        shutdown.cancel();
        let _ = task.await;
    });
}
