//! ABI 3 in the engine and on iceoryx2: the command entry's lever input reaches the plant's
//! inputs and a non-finite one is rejected for its actuator only; an ABI 2 sample (version 2)
//! is rejected whole and counted; the feedback entry carries the model's valve openings and
//! rod position (no sensor fault on the rod position); an ABI 2 client (the `_v2` frames)
//! cannot open the plant's services, nor can the plant open services an ABI 2 client made.

mod common;

use std::path::Path;

use common::TestRig;
use ehas_hil::config::HilConfig;
use ehas_hil::faults::FaultSchedule;
use ehas_hil::ipc::services::{create_node, ServiceNames};
use ehas_hil::rt::engine::{Engine, PlantMode, Received, Rejection};
use ehas_hil::wire::{self, CommandFrame, CommandHeader, FeedbackHeader, MAX_ACTUATORS};
use iceoryx2::prelude::*;

const RIG: &str = "hil-config/rigs/three-actuators.toml";

fn rig() -> HilConfig {
    HilConfig::load(Path::new(RIG), &[]).expect("the three-actuator rig loads")
}

fn sample(n: usize, seq: u64) -> CommandFrame {
    let mut c = CommandFrame::default();
    c.header.count = n as u32;
    c.header.sequence = seq;
    c.header.send_time_ns = seq;
    for (i, e) in c.entries[..n].iter_mut().enumerate() {
        e.current_ma = 2.0 + i as f64;
    }
    c
}

#[test]
fn the_lever_input_reaches_the_plant_and_a_non_finite_one_is_rejected() {
    let mut e = Engine::new(&rig(), PlantMode::Simplified);
    let mut s = sample(3, 1);
    s.entries[0].lever_input_m = 0.004;
    s.entries[2].lever_input_m = -0.002;
    let out = e.tick(Some(&s), false).clone();
    assert_eq!(out.received, Received::Applied);
    let lever: Vec<f64> = out
        .actuators
        .iter()
        .map(|a| a.inputs.lever_input_m)
        .collect();
    assert_eq!(lever, [0.004, 0.0, -0.002]);

    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut s = sample(3, 2);
        s.entries[1].lever_input_m = bad;
        let out = e.tick(Some(&s), false).clone();
        assert_eq!(
            out.actuators[1].received,
            Received::Rejected(Rejection::NotFinite),
            "{bad}"
        );
        assert_eq!(out.actuators[0].received, Received::Applied);
        assert_eq!(out.actuators[2].received, Received::Applied);
        assert_ne!(
            out.feedback.entries[1].status & wire::FB_COMMAND_REJECTED,
            0
        );
        assert_eq!(
            out.actuators[1].inputs.lever_input_m, 0.0,
            "the last valid entry's"
        );
    }
    assert_eq!(e.actuator_counters(1).commands_rejected, 3);
}

#[test]
fn an_abi_2_sample_is_rejected_whole_and_counted() {
    let mut e = Engine::new(&rig(), PlantMode::Simplified);
    let before = e.counters().commands_rejected;
    for version in [wire::v2::ABI_VERSION, wire::v1::ABI_VERSION, 4] {
        let mut s = sample(3, 7);
        s.header.version = version;
        let out = e.tick(Some(&s), false).clone();
        assert_eq!(
            out.received,
            Received::Rejected(Rejection::Version),
            "{version}"
        );
        assert!(out
            .actuators
            .iter()
            .all(|a| a.received == Received::Rejected(Rejection::Version)));
        assert!(out
            .feedback
            .active()
            .iter()
            .all(|f| f.status & wire::FB_COMMAND_REJECTED != 0));
        assert_eq!(out.feedback.header.command_sequence, 0, "not applied");
    }
    assert_eq!(e.counters().commands_rejected - before, 3 * 3);
    let ok = e.tick(Some(&sample(3, 8)), false).clone();
    assert_eq!(ok.received, Received::Applied);
}

#[test]
fn the_feedback_carries_the_models_openings_and_rod_position() {
    let cfg = rig();
    // an LVDT bias on every actuator: the published position moves, the rod position does not
    let faults = FaultSchedule::from_toml_str(
        "<test>",
        "[[fault]]\nkind = \"bias\"\ntarget = \"lvdt\"\nactuator = \"vsv\"\nat_tick = 0\nmagnitude = 0.001\n",
        cfg.tick_s(),
    )
    .expect("schedule");
    let mut e = Engine::with_faults(&cfg, PlantMode::Simplified, &faults);
    let mut seen_opening = false;
    for k in 0..200 {
        let out = e.tick(Some(&sample(3, k + 1)), false).clone();
        for (i, a) in out.actuators.iter().enumerate() {
            let f = &out.feedback.entries[i];
            let t = &a.truth;
            assert_eq!(f.valve_opening_1.to_bits(), t.valve_opening_1.to_bits());
            assert_eq!(f.valve_opening_2.to_bits(), t.valve_opening_2.to_bits());
            assert_eq!(f.rod_position_m.to_bits(), t.rod_position_m.to_bits());
            assert_eq!(f.reserved2, 0);
            if i == 1 {
                assert_eq!(
                    f.position_m,
                    t.position_m + 0.001,
                    "tick {k}: the LVDT bias"
                );
            } else {
                assert_eq!(f.position_m, t.position_m);
            }
            seen_opening |= f.valve_opening_1 != 0.0;
        }
    }
    assert!(seen_opening, "a commanded proportional valve opens");
}

/// ABI 2's frames, as an ABI 2 client declares them (`_v2` names, 64- and 96-byte entries).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::CommandFrame_v2")]
struct CommandFrameV2 {
    header: CommandHeader,
    entries: [wire::v2::CommandEntry; MAX_ACTUATORS],
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("ehas_hil::FeedbackFrame_v2")]
struct FeedbackFrameV2 {
    header: FeedbackHeader,
    entries: [wire::v2::FeedbackEntry; MAX_ACTUATORS],
}

/// What opening `name` with payload `T` gives (`Err(text)`: the error's debug text).
fn open_as<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<(), String> {
    node.service_builder(&ServiceName::new(name).expect("name"))
        .publish_subscribe::<T>()
        .open()
        .map(|_| ())
        .map_err(|e| format!("{e:?}"))
}

#[test]
fn an_abi_2_client_cannot_open_the_plants_services() {
    let rig = TestRig::new("abi3-v2-client");
    let cfg = rig.config(&[]);
    let plant = ehas_hil::ipc::iox::IoxPlant::create(&cfg, false).expect("plant services");
    let node = create_node(&cfg, "abi2-client").expect("node");
    let n = ServiceNames::new(&rig.prefix);
    assert_eq!(
        open_as::<CommandFrameV2>(&node, &n.command),
        Err("IncompatibleTypes".to_string())
    );
    assert_eq!(
        open_as::<FeedbackFrameV2>(&node, &n.feedback),
        Err("IncompatibleTypes".to_string())
    );
    // the ABI 3 frames open
    assert_eq!(open_as::<wire::CommandFrame>(&node, &n.command), Ok(()));
    assert_eq!(open_as::<wire::FeedbackFrame>(&node, &n.feedback), Ok(()));
    drop(plant);
}

#[test]
fn the_plant_refuses_a_command_service_an_abi_2_client_made() {
    let rig = TestRig::new("abi3-v2-first");
    let cfg = rig.config(&[]);
    let node = create_node(&cfg, "abi2-client-first").expect("node");
    let n = ServiceNames::new(&rig.prefix);
    let _svc = node
        .service_builder(&ServiceName::new(&n.command).expect("name"))
        .publish_subscribe::<CommandFrameV2>()
        .create()
        .expect("an ABI 2 client creates the command service");
    let err = match ehas_hil::ipc::iox::IoxPlant::create(&cfg, false) {
        Ok(_) => panic!("the plant opened an ABI 2 command service"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains(&n.command)
            && err.contains("IncompatibleTypes")
            && err.contains("another payload type than this build's ABI 3"),
        "{err}"
    );
}

/// The client library against a plant of ABI 2 (its services made with the `_v2` frames):
/// connecting fails, saying the service carries another ABI's payload.
#[test]
fn the_client_library_names_the_abi_of_an_abi_2_plant() {
    let rig = TestRig::new("abi3-v2-plant");
    let cfg = rig.config(&[]);
    let node = create_node(&cfg, "abi2-plant").expect("node");
    let n = ServiceNames::new(&rig.prefix);
    let _fb = node
        .service_builder(&ServiceName::new(&n.feedback).expect("name"))
        .publish_subscribe::<FeedbackFrameV2>()
        .create()
        .expect("an ABI 2 plant's feedback service");
    let err = match ehas_hil::ipc::iox::IoxController::connect(
        &cfg,
        "abi3-ctl",
        std::time::Duration::ZERO,
    ) {
        Ok(_) => panic!("an ABI 3 client connected to an ABI 2 plant"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains(&n.feedback) && err.contains("another payload type than this build's ABI 3"),
        "{err}"
    );
}
