//! The plant's frame access over real iceoryx2 (one process, the plant's ports and a
//! controller's): with [`FrameAccess::InUse`] (the default) a subscriber gets exactly the bytes
//! of every feedback frame published, sample after sample as iceoryx2 reuses its chunks, while
//! the plant writes only the header and the entries in use; a command is read as its header
//! and entries in use, the entries past `count` (not commanded) zero. The whole-frame paths
//! deliver everything as sent.

use std::time::Duration;

use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::{IoxController, IoxPlant};
use ehas_hil::ipc::plant::FrameAccess;
use ehas_hil::ipc::{CommandSource, FeedbackSink};
use ehas_hil::wire::{CommandFrame, FeedbackFrame, MAX_ACTUATORS};

fn cfg(prefix: &str) -> HilConfig {
    let sets = [format!("ipc.service_prefix=\"{prefix}\"")];
    HilConfig::load(std::path::Path::new("hil-config/gt-fuel.toml"), &sets).expect("config")
}

/// A feedback frame of `count` entries whose every byte in use depends on `k`.
fn feedback(k: u64, count: usize) -> FeedbackFrame {
    let mut f = FeedbackFrame::default();
    f.header.count = count as u32;
    f.header.tick = k;
    f.header.status = (k as u32).wrapping_mul(2_654_435_761);
    for (i, e) in f.entries[..count].iter_mut().enumerate() {
        e.position_m = k as f64 * 1e-3 + i as f64;
        e.status = (k as u32) ^ (i as u32 + 1);
        e.commands_rejected = k * 10 + i as u64;
        e.reserved2 = !k;
    }
    f
}

fn receive_all(ctl: &IoxController) -> FeedbackFrame {
    ctl.newest_feedback()
        .expect("receive")
        .expect("a feedback sample")
}

#[test]
fn in_use_access_delivers_every_frame_exactly() {
    let prefix = format!("test/frame-access-fb-{}", std::process::id());
    let cfg = cfg(&prefix);
    let mut plant = IoxPlant::create(&cfg, false).expect("plant ports");
    let ctl =
        IoxController::connect(&cfg, "frame-access-ctl", Duration::from_secs(10)).expect("connect");
    // more samples than the publisher has chunks, so chunks are reused; the count grows and
    // shrinks (a shrinking count's old entries must not survive in a reused chunk)
    let counts = [1usize, 3, 1, 64, 2, 0, 5];
    let accesses = [FrameAccess::InUse, FrameAccess::Whole, FrameAccess::Copy];
    // and each with the sample loaned ahead (`prepare`, the loop's spin) on every other tick
    for (access, prepare) in accesses.into_iter().flat_map(|a| [(a, false), (a, true)]) {
        plant.set_frame_access(access);
        for k in 0..300u64 {
            let f = feedback(k, counts[k as usize % counts.len()]);
            if prepare && k % 2 == 0 {
                plant.prepare();
            }
            plant.publish(&f).expect("publish");
            let got = receive_all(&ctl);
            let bad = (0..MAX_ACTUATORS).find(|&i| got.entries[i] != f.entries[i]);
            assert!(
                got.header == f.header && bad.is_none(),
                "{access:?}: sample {k} not as published (header equal: {}, first entry that \
                 differs: {bad:?})",
                got.header == f.header
            );
        }
    }
}

#[test]
fn in_use_after_a_whole_frame_shows_no_stale_entries() {
    let prefix = format!("test/frame-access-mix-{}", std::process::id());
    let cfg = cfg(&prefix);
    let mut plant = IoxPlant::create(&cfg, false).expect("plant ports");
    let ctl =
        IoxController::connect(&cfg, "frame-access-ctl", Duration::from_secs(10)).expect("connect");
    for k in 0..10u64 {
        let f = feedback(k, 1);
        plant.publish(&f).expect("publish");
        assert!(receive_all(&ctl) == f, "in use: sample {k}");
    }
    // then a whole frame with entries past its count (not the plant's, but a bridge forwards
    // anything), then in-use frames again: the stale entries must not show through
    plant.set_frame_access(FrameAccess::Whole);
    let mut odd = feedback(7, 64);
    odd.header.count = 1;
    plant.publish(&odd).expect("publish");
    assert!(
        receive_all(&ctl) == odd,
        "whole: as sent, entries past count included"
    );
    plant.set_frame_access(FrameAccess::InUse);
    for k in 0..100u64 {
        let f = feedback(k, 1);
        plant.publish(&f).expect("publish");
        assert!(receive_all(&ctl) == f, "in use after whole: sample {k}");
    }
}

#[test]
fn in_use_access_reads_the_command_entries_in_use() {
    let prefix = format!("test/frame-access-cmd-{}", std::process::id());
    let cfg = cfg(&prefix);
    let mut plant = IoxPlant::create(&cfg, false).expect("plant ports");
    let ctl =
        IoxController::connect(&cfg, "frame-access-ctl", Duration::from_secs(10)).expect("connect");
    let mut c = CommandFrame::default();
    c.header.count = 2;
    c.header.sequence = 7;
    for (i, e) in c.entries.iter_mut().enumerate() {
        e.current_ma = i as f64 + 0.5; // past `count` too
    }
    for access in [FrameAccess::InUse, FrameAccess::Whole, FrameAccess::Copy] {
        plant.set_frame_access(access);
        ctl.send(&c).expect("send");
        let (got, n) = plant.take_newest().expect("take");
        let got = got.expect("the command");
        assert_eq!(n, 1);
        assert_eq!(got.header, c.header, "{access:?}");
        assert_eq!(
            got.entries[..2],
            c.entries[..2],
            "{access:?}: entries in use"
        );
        if access == FrameAccess::InUse {
            assert!(
                got.entries[2..].iter().all(|e| e.current_ma == 0.0),
                "not commanded: zero"
            );
        } else {
            assert_eq!(got, c, "{access:?}: the whole frame");
        }
    }
    // a count beyond the frame reads the whole frame (the plant rejects the sample)
    plant.set_frame_access(FrameAccess::InUse);
    c.header.count = MAX_ACTUATORS as u32 + 5;
    ctl.send(&c).expect("send");
    let (got, _) = plant.take_newest().expect("take");
    assert_eq!(got.expect("the command"), c);
}
