//! The plant's command drain over real iceoryx2: the newest command by send time wins,
//! whichever publisher it came from, and a controller that floods the command service cannot
//! keep the loop receiving (at most `MAX_COMMANDS_PER_TICK` samples a tick).

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::{IoxController, IoxPlant};
use ehas_hil::ipc::{CommandSource, MAX_COMMANDS_PER_TICK};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::rt::looper::{RtLoop, SharedCounters};
use ehas_hil::telemetry::HistSet;
use ehas_hil::wire::CommandFrame as Command;

#[path = "support/loop_rig.rs"]
mod loop_rig;

fn config(prefix: &str) -> HilConfig {
    let sets = vec![format!("ipc.service_prefix=\"{prefix}\"")];
    HilConfig::load(Path::new("hil-config/gt-fuel.toml"), &sets).expect("config")
}

fn cmd(seq: u64, send_time_ns: u64, current_ma: f64) -> Command {
    let mut c = Command::default();
    c.header.count = 1;
    c.header.sequence = seq;
    c.header.send_time_ns = send_time_ns;
    c.entries[0].current_ma = current_ma;
    c
}

/// Drains until both publishers' samples have been taken (they are delivered at send, but the
/// subscriber may need a call or two to see a new publisher).
fn take_both(plant: &mut IoxPlant) -> (Option<Command>, u32) {
    let mut total = 0;
    let mut newest: Option<Command> = None;
    for _ in 0..1000 {
        let (c, n) = plant.take_newest().expect("receive");
        total += n;
        if let Some(c) = c {
            if newest.is_none_or(|b| ehas_hil::ipc::supersedes(&c.header, &b.header)) {
                newest = Some(c);
            }
        }
        if total >= 2 {
            return (newest, total);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    panic!("only {total} of the two samples arrived");
}

#[test]
fn the_newest_command_by_send_time_wins_whichever_publisher_sent_it() {
    let prefix = format!("test/drain-order-{}", std::process::id());
    let cfg = config(&prefix);
    let mut plant = IoxPlant::create(&cfg, false).expect("plant ports");
    let first = IoxController::connect(&cfg, "drain-first", Duration::from_secs(10)).expect("c1");
    let second = IoxController::connect(&cfg, "drain-second", Duration::from_secs(10)).expect("c2");
    // let the subscriber see both publishers before the samples that matter
    first.send(&cmd(1, 1, 0.0)).expect("send");
    second.send(&cmd(1, 2, 0.0)).expect("send");
    take_both(&mut plant);
    let base = ehas_hil::rt::clock::monotonic_ns();
    // both orders of connection and age, each in one drain
    for (older, newer, name) in [
        (&first, &second, "newer from the second publisher"),
        (&second, &first, "newer from the first publisher"),
    ] {
        older.send(&cmd(10, base + 1_000, 1.0)).expect("send");
        newer.send(&cmd(20, base + 2_000, 2.0)).expect("send");
        let (mut got, mut n) = plant.take_newest().expect("receive");
        if n < 2 {
            // the second sample was not visible yet in the same call
            let (rest, m) = take_both_rest(&mut plant, 2 - n);
            n += m;
            got = newest_of(got, rest);
        }
        assert_eq!(n, 2, "{name}");
        let got = got.expect("a command");
        assert_eq!(
            (got.header.sequence, got.entries[0].current_ma),
            (20, 2.0),
            "{name}: the later send time wins, not the publisher visited last"
        );
    }
}

#[test]
fn the_plant_takes_no_more_than_its_limit_per_tick_and_the_rest_waits() {
    let prefix = format!("test/drain-limit-{}", std::process::id());
    let cfg = config(&prefix);
    let mut plant = IoxPlant::create(&cfg, false).expect("plant ports");
    assert_eq!(plant.max_commands_per_tick(), MAX_COMMANDS_PER_TICK);
    let ctls: Vec<IoxController> = (0..3)
        .map(|k| {
            IoxController::connect(&cfg, &format!("limit-{k}"), Duration::from_secs(10))
                .expect("connect")
        })
        .collect();
    // let the subscriber see all three publishers
    for (k, c) in ctls.iter().enumerate() {
        c.send(&cmd(1, k as u64, 0.0)).expect("send");
    }
    let mut seen = 0;
    for _ in 0..1000 {
        seen += plant.take_newest().expect("receive").1;
        if seen >= 3 {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(seen, 3);
    // three samples queued (one per publisher) against a limit of two a tick
    plant.set_max_commands_per_tick(2);
    let base = ehas_hil::rt::clock::monotonic_ns();
    for (k, c) in ctls.iter().enumerate() {
        c.send(&cmd(10 + k as u64, base + k as u64, 1.0))
            .expect("send");
    }
    let (_, first) = plant.take_newest().expect("receive");
    assert_eq!(first, 2, "one tick takes at most its limit");
    let (rest, second) = plant.take_newest().expect("receive");
    assert_eq!(
        second, 1,
        "the sample left behind is taken at the next tick"
    );
    assert!(rest.is_some());
    assert_eq!(plant.take_newest().expect("receive").1, 0);
}

fn newest_of(a: Option<Command>, b: Option<Command>) -> Option<Command> {
    match (a, b) {
        (Some(a), Some(b)) => Some(if ehas_hil::ipc::supersedes(&b.header, &a.header) {
            b
        } else {
            a
        }),
        (a, b) => a.or(b),
    }
}

fn take_both_rest(plant: &mut IoxPlant, want: u32) -> (Option<Command>, u32) {
    let mut got = None;
    let mut n = 0;
    for _ in 0..1000 {
        let (c, m) = plant.take_newest().expect("receive");
        n += m;
        got = newest_of(got, c);
        if n >= want {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    (got, n)
}

#[test]
fn a_controller_flooding_the_command_service_cannot_stall_the_tick() {
    let prefix = format!("test/drain-flood-{}", std::process::id());
    let cfg = config(&prefix);
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
    let cfg_rt = cfg.clone();
    let plant = std::thread::spawn(move || {
        let mut io = IoxPlant::create(&cfg_rt, false).expect("plant ports");
        ready_tx.send(()).expect("ready");
        // the loop starts once every flooder is connected and sending
        go_rx.recv().expect("go");
        let mut engine = Engine::new(&cfg_rt, PlantMode::Simplified);
        let (mut ch, mut ends) = loop_rig::channels(10_000);
        let rec_rx = &mut ends;
        let settings = loop_rig::settings(1_000_000, 1000);
        let counters = SharedCounters::default();
        let stop = AtomicBool::new(false);
        let mut lp = RtLoop::new(settings, Box::new(HistSet::new(1_000_000_000)));
        lp.run(&mut engine, &mut io, &mut ch, &counters, &stop);
        let mut recs = Vec::new();
        while let Some(r) = rec_rx.pop() {
            recs.push(r);
        }
        (recs, engine.counters().commands_applied)
    });
    ready_rx.recv().expect("plant up");
    // two controllers send as fast as they can, for as long as the loop runs
    let done = Arc::new(AtomicBool::new(false));
    let (sending_tx, sending_rx) = std::sync::mpsc::channel::<()>();
    let flooders: Vec<_> = (0..2)
        .map(|k| {
            let cfg = cfg.clone();
            let done = Arc::clone(&done);
            let sending = sending_tx.clone();
            std::thread::spawn(move || {
                let ctl =
                    IoxController::connect(&cfg, &format!("flood-{k}"), Duration::from_secs(10))
                        .expect("connect");
                let mut seq = 0u64;
                let _ = ctl.send(&cmd(0, ehas_hil::rt::clock::monotonic_ns(), 1.0));
                sending.send(()).expect("sending");
                while !done.load(Ordering::Relaxed) {
                    seq += 1;
                    let _ = ctl.send(&cmd(seq, ehas_hil::rt::clock::monotonic_ns(), 1.0));
                }
                seq
            })
        })
        .collect();
    drop(sending_tx); // a flooder that fails ends the wait below instead of hanging it
    for _ in 0..2 {
        sending_rx.recv().expect("a flooder is sending");
    }
    go_tx.send(()).expect("start the loop");
    let (recs, applied) = plant.join().expect("plant thread");
    done.store(true, Ordering::Relaxed);
    let sent: u64 = flooders
        .into_iter()
        .map(|f| f.join().expect("flooder"))
        .sum();
    assert_eq!(recs.len(), 1000, "the loop ran every tick");
    let most = recs.iter().map(|r| r.commands_drained).max().unwrap_or(0);
    assert!(
        most <= MAX_COMMANDS_PER_TICK,
        "a tick drained {most} samples (bound {MAX_COMMANDS_PER_TICK})"
    );
    assert!(
        applied > 100,
        "the flood was received: {applied} applied of {sent} sent"
    );
    assert!(
        sent > applied,
        "the controllers sent faster than the plant ticks ({sent} sent, {applied} applied)"
    );
}
