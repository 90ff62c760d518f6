//! Error paths on the real-time thread: a failed receive or publish allocates nothing, a
//! failed publish is recorded as not published, and iceoryx2's log messages never reach
//! stderr from the loop's thread.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::{CommandSource, FeedbackSink, IpcError, Port, PortError};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::rt::looper::{LoopSettings, RtLoop, SharedCounters};
use ehas_hil::telemetry::tick::TickRecord;
use ehas_hil::telemetry::HistSet;
use ehas_hil::wire::v1::{Command, ABI_VERSION};
use ehas_hil::wire::{CommandFrame, FeedbackFrame, ShadowFrame};

#[path = "support/loop_rig.rs"]
mod loop_rig;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

/// IPC whose receive fails on every 5th call and whose publish fails on every 3rd, with the
/// errors the iceoryx2 implementation returns; it can also log through iceoryx2's logger.
struct Failing {
    receives: u64,
    publishes: u64,
    log_from_receive: bool,
}

impl CommandSource for Failing {
    fn take_newest(&mut self) -> Result<(Option<CommandFrame>, u32), IpcError> {
        self.receives += 1;
        if self.log_from_receive {
            // what iceoryx2 does inside `receive` when a connection update fails
            iceoryx2_log::warn!("iceoryx2-message-from-the-real-time-thread");
        }
        if self.receives.is_multiple_of(5) {
            return Err(PortError::receive(
                Port::Command,
                iceoryx2::port::ReceiveError::ExceedsMaxBorrows,
            )
            .into());
        }
        let c = Command {
            version: ABI_VERSION,
            sequence: self.receives,
            current_ma: 1.0,
            ..Command::default()
        };
        Ok((Some(c.to_frame()), 1))
    }
}

impl FeedbackSink for Failing {
    fn publish(&mut self, _: &FeedbackFrame) -> Result<(), IpcError> {
        self.publishes += 1;
        if self.publishes.is_multiple_of(3) {
            return Err(PortError::send(
                Port::Feedback,
                iceoryx2::port::SendError::ConnectionBrokenSinceSenderNoLongerExists,
            )
            .into());
        }
        Ok(())
    }
    fn publish_shadow(&mut self, _: &ShadowFrame) -> Result<(), IpcError> {
        Ok(())
    }
}

fn run(io: &mut Failing, ticks: u64) -> (Vec<TickRecord>, SharedCounters, counting_alloc::Heap) {
    let cfg = HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &[]).expect("config");
    let mut engine = Engine::new(&cfg, PlantMode::Simplified);
    let (mut ch, mut ends) = loop_rig::channels(10_000);
    let rec_rx = &mut ends;
    let settings = loop_rig::settings(1_000_000, ticks);
    let counters = SharedCounters::default();
    let stop = AtomicBool::new(false);
    let mut warm = RtLoop::new(
        LoopSettings {
            max_ticks: Some(20),
            ..settings
        },
        Box::new(HistSet::new(1_000_000_000)),
    );
    warm.run(&mut engine, io, &mut ch, &counters, &stop);
    while rec_rx.pop().is_some() {}
    io.receives = 0;
    io.publishes = 0;
    let counters = SharedCounters::default();
    let mut lp = RtLoop::new(
        LoopSettings {
            max_ticks: Some(20 + ticks),
            ..settings
        },
        Box::new(HistSet::new(1_000_000_000)),
    );
    let ((), heap) = counting_alloc::count(|| {
        lp.run(&mut engine, io, &mut ch, &counters, &stop);
    });
    let mut recs = Vec::new();
    while let Some(r) = rec_rx.pop() {
        recs.push(r);
    }
    (recs, counters, heap)
}

#[test]
fn a_failed_publish_is_recorded_as_not_published_and_errors_allocate_nothing() {
    let mut io = Failing {
        receives: 0,
        publishes: 0,
        log_from_receive: false,
    };
    let (recs, counters, heap) = run(&mut io, 300);
    assert_eq!(recs.len(), 300);
    for (i, r) in recs.iter().enumerate() {
        let nth = i as u64 + 1;
        assert_eq!(
            r.published,
            !nth.is_multiple_of(3),
            "tick {}: published flag of publish number {nth}",
            r.feedback.tick
        );
    }
    let failed_publishes = 300 / 3;
    let failed_receives = 300 / 5;
    assert_eq!(
        counters.ipc_errors.load(Ordering::Relaxed),
        failed_publishes + failed_receives,
        "every failure counted"
    );
    assert_eq!(heap.allocs, 0, "allocations on the error paths: {heap:?}");
    assert_eq!(heap.frees, 0, "frees on the error paths: {heap:?}");
}

/// Runs in a child process (this test binary, re-run with `EHAS_RT_LOG_CHILD=1`): the loop
/// runs while iceoryx2 logs from inside receive, and a message is logged off the loop too.
#[test]
fn child_iceoryx2_logs_on_the_loop_thread() {
    if std::env::var_os("EHAS_RT_LOG_CHILD").is_none() {
        return;
    }
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .init();
    // what every iceoryx2 user in the plant does first (iox::iceoryx2_config)
    assert!(
        ehas_hil::ipc::log::install(),
        "the plant's logger is in force"
    );
    let mut io = Failing {
        receives: 0,
        publishes: 0,
        log_from_receive: true,
    };
    let (recs, _, heap) = run(&mut io, 100);
    assert_eq!(recs.len(), 100);
    assert_eq!(
        heap.allocs, 0,
        "logging on the loop thread allocated: {heap:?}"
    );
    iceoryx2_log::warn!("iceoryx2-message-off-the-real-time-thread");
    println!(
        "SUPPRESSED {}",
        ehas_hil::ipc::log::suppressed_on_real_time()
    );
}

#[test]
fn iceoryx2_never_writes_to_stderr_from_the_loop_thread() {
    let out = std::process::Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "--exact",
            "child_iceoryx2_logs_on_the_loop_thread",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("EHAS_RT_LOG_CHILD", "1")
        .output()
        .expect("run the child");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child failed:\n{stdout}\n{stderr}");
    assert!(
        !stderr.contains("iceoryx2-message-from-the-real-time-thread")
            && !stdout.contains("iceoryx2-message-from-the-real-time-thread"),
        "iceoryx2 wrote from the loop's thread:\n{stderr}"
    );
    assert!(
        stderr.contains("iceoryx2-message-off-the-real-time-thread"),
        "off the loop's thread iceoryx2's messages still reach the log:\n{stderr}"
    );
    // 20 warm-up receives and 100 measured ones, each logging once
    assert!(
        stdout.contains("SUPPRESSED 120"),
        "the suppressed messages are counted:\n{stdout}"
    );
}
