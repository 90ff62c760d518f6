//! `ehas-hil bridge --measure`: the round trip a controller sees, command out to the feedback
//! that answers it, three ways on this machine, in one process (threads):
//!
//! * **local**: the controller on the plant's iceoryx2 services;
//! * **bridged**: the controller on the services a remote-side bridge recreates, through a
//!   plant-side bridge and Zenoh over tcp on 127.0.0.1 (both bridges as in production,
//!   [`super::run_plant_side`] and [`super::run_remote_side`]);
//! * **udp**: the same payloads (a command frame out, a feedback frame back) over UDP on
//!   127.0.0.1, blocking sockets: what a home-made socket protocol would cost at best.
//!
//! The "plant" is an echo: a thread that answers every command sample at once with a feedback
//! frame echoing its sequence (no 1 ms tick, so the figures are the transport's alone).

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::config::HilConfig;
use crate::ipc::client::IoxController;
use crate::ipc::plant::{IoxPlant, IoxStatusPublisher};
use crate::ipc::{CommandSource, FeedbackSink};
use crate::rt::clock::monotonic_ns;
use crate::wire::{CommandFrame, FeedbackFrame, PlantDescription};

use super::{frame_bytes, frame_from_bytes, BridgeError, BridgeOptions};

/// Round-trip percentiles of one path, µs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Rtt {
    /// Round trips measured (after the warm-up).
    pub rounds: usize,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Largest, µs.
    pub max_us: f64,
}

impl Rtt {
    fn of(mut ns: Vec<u64>) -> Rtt {
        ns.sort_unstable();
        let q = |p: f64| {
            let i = ((ns.len() as f64 - 1.0) * p).round() as usize;
            ns.get(i).copied().unwrap_or(0) as f64 / 1e3
        };
        Rtt {
            rounds: ns.len(),
            p50_us: q(0.5),
            p99_us: q(0.99),
            max_us: q(1.0),
        }
    }
}

/// The three round trips and the bridge's addition.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MeasureReport {
    /// Controller on the plant's own services.
    pub local_iceoryx2: Rtt,
    /// Controller through the two bridges and Zenoh (tcp, loopback).
    pub bridged_zenoh: Rtt,
    /// UDP loopback, the same payload sizes.
    pub udp_loopback: Rtt,
    /// bridged - local, p50 and p99, µs.
    pub added_p50_us: f64,
    /// bridged - local p99, µs.
    pub added_p99_us: f64,
}

const WARMUP: usize = 100;

/// The echo "plant" on `cfg`'s prefix until `stop`.
fn echo_plant(cfg: &HilConfig, ready: &AtomicBool, stop: &AtomicBool) -> Result<(), BridgeError> {
    let mut plant = IoxPlant::create(cfg, false)?;
    let d = PlantDescription {
        count: 1,
        tick_ns: 1_000_000,
        ..PlantDescription::default()
    };
    let status = IoxStatusPublisher::create(cfg, &d)?;
    status.publish(&crate::wire::Status::default())?;
    ready.store(true, Ordering::Release);
    let mut f = FeedbackFrame::default();
    f.header.count = 1;
    while !stop.load(Ordering::Relaxed) {
        status.serve_late_subscribers();
        match plant.take_newest()? {
            (Some(c), _) => {
                f.header.tick += 1;
                f.header.command_sequence = c.header.sequence;
                f.header.command_send_time_ns = c.header.send_time_ns;
                f.header.publish_time_ns = monotonic_ns();
                plant.publish(&f)?;
            }
            (None, _) => std::thread::yield_now(),
        }
    }
    Ok(())
}

/// `rounds` round trips of a controller on `cfg`'s prefix.
fn controller_rtt(cfg: &HilConfig, rounds: usize) -> Result<Rtt, BridgeError> {
    let ctl = IoxController::connect(cfg, "ehas-hil-measure", Duration::from_secs(30))?;
    let mut c = CommandFrame::default();
    c.header.count = 1;
    let mut ns = Vec::with_capacity(rounds);
    for i in 0..rounds + WARMUP {
        let seq = i as u64 + 1;
        c.header.sequence = seq;
        let t0 = monotonic_ns();
        c.header.send_time_ns = t0;
        ctl.send(&c)?;
        let start = Instant::now();
        loop {
            if let Some(f) = ctl.wait_feedback(Duration::from_millis(100))? {
                if f.header.command_sequence == seq {
                    break;
                }
            }
            if start.elapsed() > Duration::from_secs(5) {
                return Err(BridgeError::Measure(format!(
                    "no answer to command {seq} within 5 s"
                )));
            }
        }
        if i >= WARMUP {
            ns.push(monotonic_ns() - t0);
        }
    }
    Ok(Rtt::of(ns))
}

fn udp_rtt(rounds: usize) -> std::io::Result<Rtt> {
    let server = UdpSocket::bind("127.0.0.1:0")?;
    let client = UdpSocket::bind("127.0.0.1:0")?;
    client.connect(server.local_addr()?)?;
    server.set_read_timeout(Some(Duration::from_secs(5)))?;
    client.set_read_timeout(Some(Duration::from_secs(5)))?;
    let total = rounds + WARMUP;
    let echo = std::thread::spawn(move || -> std::io::Result<()> {
        let mut buf = vec![0u8; 65536];
        let fb = FeedbackFrame::default();
        for _ in 0..total {
            let (n, from) = server.recv_from(&mut buf)?;
            if let Some(c) = frame_from_bytes::<CommandFrame>(&buf[..n]) {
                let mut f = fb;
                f.header.command_sequence = c.header.sequence;
                server.send_to(frame_bytes(&f), from)?;
            }
        }
        Ok(())
    });
    let mut c = CommandFrame::default();
    let mut buf = vec![0u8; 65536];
    let mut ns = Vec::with_capacity(rounds);
    for i in 0..total {
        c.header.sequence = i as u64 + 1;
        let t0 = monotonic_ns();
        client.send(frame_bytes(&c))?;
        let n = client.recv(&mut buf)?;
        if n != std::mem::size_of::<FeedbackFrame>() {
            return Err(std::io::Error::other("short UDP answer"));
        }
        if i >= WARMUP {
            ns.push(monotonic_ns() - t0);
        }
    }
    echo.join()
        .map_err(|_| std::io::Error::other("UDP echo thread panicked"))??;
    Ok(Rtt::of(ns))
}

/// The local round trip, then the bridged one through two bridges in threads (stopped by
/// `stop` when done).
fn local_and_bridged(
    plant_cfg: &HilConfig,
    remote_cfg: &HilConfig,
    prefix: &str,
    port: u16,
    rounds: usize,
    stop: &Arc<AtomicBool>,
) -> Result<(Rtt, Rtt), BridgeError> {
    let local = controller_rtt(plant_cfg, rounds)?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let side = |connect: bool| BridgeOptions {
        connect: if connect { vec![ep.clone()] } else { vec![] },
        listen: if connect { vec![] } else { vec![ep.clone()] },
        key_prefix: prefix.to_string(),
        poll: Duration::from_micros(50),
        duration: None,
        description_wait: Duration::from_secs(30),
    };
    let pb = {
        let (cfg, o, stop) = (plant_cfg.clone(), side(false), stop.clone());
        std::thread::spawn(move || super::run_plant_side(&cfg, &o, &stop))
    };
    let rb = {
        let (cfg, o, stop) = (remote_cfg.clone(), side(true), stop.clone());
        std::thread::spawn(move || super::run_remote_side(&cfg, &o, &stop))
    };
    let bridged = controller_rtt(remote_cfg, rounds);
    stop.store(true, Ordering::Relaxed);
    for h in [pb, rb] {
        match h.join() {
            Ok(r) => {
                r?;
            }
            Err(_) => return Err(BridgeError::Measure("a bridge thread panicked".into())),
        }
    }
    Ok((local, bridged?))
}

/// Runs the three measurements with `rounds` round trips each; `cfg` gives the iceoryx2
/// settings, `prefix` a service prefix of its own (`<prefix>` and `<prefix>-remote` are
/// created), `port` a free tcp port on 127.0.0.1 for Zenoh.
pub fn measure(
    cfg: &HilConfig,
    prefix: &str,
    port: u16,
    rounds: usize,
) -> Result<MeasureReport, BridgeError> {
    super::check_frame::<CommandFrame>()?;
    super::check_frame::<FeedbackFrame>()?;
    let with_prefix = |p: &str| {
        let mut c = cfg.clone();
        c.server.ipc.service_prefix = p.to_string();
        c
    };
    let plant_cfg = with_prefix(prefix);
    let remote_cfg = with_prefix(&format!("{prefix}-remote"));
    let stop = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(AtomicBool::new(false));
    let plant = {
        let (cfg, stop, ready) = (plant_cfg.clone(), stop.clone(), ready.clone());
        std::thread::spawn(move || echo_plant(&cfg, &ready, &stop))
    };
    while !ready.load(Ordering::Acquire) && !plant.is_finished() {
        std::thread::sleep(Duration::from_millis(5));
    }
    let result = local_and_bridged(&plant_cfg, &remote_cfg, prefix, port, rounds, &stop);
    stop.store(true, Ordering::Relaxed);
    let plant_res = plant.join();
    let (local, bridged) = result?;
    match plant_res {
        Ok(r) => r?,
        Err(_) => {
            return Err(BridgeError::Measure(
                "the echo plant thread panicked".into(),
            ))
        }
    }
    let udp = udp_rtt(rounds).map_err(|e| BridgeError::Measure(format!("UDP loopback: {e}")))?;
    Ok(MeasureReport {
        added_p50_us: bridged.p50_us - local.p50_us,
        added_p99_us: bridged.p99_us - local.p99_us,
        local_iceoryx2: local,
        bridged_zenoh: bridged,
        udp_loopback: udp,
    })
}
