//! The fault-control exchange, both ends: a client sends a
//! [`FaultControl`] request (a new fault schedule, or clear) on `<prefix>/fault-control`; the
//! plant's non-real-time side takes it ([`IoxFaultControl::take`], validated by
//! [`parse_fault_control`]), hands the schedule to the real-time thread, and answers with a
//! [`FaultAck`] on `<prefix>/fault-ack`, then notifies `<prefix>/fault-ack-ready`
//! ([`IoxFaultControl::ack`]): applied, with the first tick run with the new schedule, or
//! rejected, or busy. [`send_fault_control`] is the client's end (`ehas-hil faults`): it
//! sends one request and blocks on the ready event until the answer to it arrives. Both ends
//! open the fault-ack services with the one set of attributes given here.

use std::time::{Duration, Instant};

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::services::{
    create_node, publisher_of, ready_event_of, service_name, setup_err, subscriber_of, ServiceNames,
};
use super::{IpcError, Port, PortError};
use crate::config::HilConfig;
use crate::faults::FaultSchedule;
use crate::wire::{FaultAck, FaultControl};

/// The plant's fault-control ports (non-real-time side): schedule changes sent by
/// `ehas-hil faults` (or any client) over `<prefix>/fault-control`, and the answers to them
/// over `<prefix>/fault-ack` (+ the `-ready` event).
pub struct IoxFaultControl {
    sub: Subscriber<ipc::Service, FaultControl, ()>,
    ack: Publisher<ipc::Service, FaultAck, ()>,
    ack_ready: Notifier<ipc::Service>,
    tick_s: f64,
    names: Vec<String>,
    _node: Node<ipc::Service>,
}

type FaultAckPortFactory =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, FaultAck, ()>;

/// The fault-ack service and its `-ready` event, created or opened with the one set of
/// attributes both sides use.
fn fault_ack_services(
    cfg: &HilConfig,
    node: &Node<ipc::Service>,
) -> Result<
    (
        FaultAckPortFactory,
        iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
        String,
    ),
    IpcError,
> {
    let name = ServiceNames::new(&cfg.server.ipc.service_prefix).fault_ack;
    let svc = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<FaultAck>()
        .max_publishers(2)
        .max_subscribers(16)
        .subscriber_max_buffer_size(16)
        .history_size(0)
        .open_or_create()
        .map_err(|e| setup_err(format!("service {name}"), e))?;
    let ev = ready_event_of(node, &name)?;
    Ok((svc, ev, name))
}

impl IoxFaultControl {
    /// Creates its own node and the subscriber.
    pub fn create(cfg: &HilConfig) -> Result<Self, IpcError> {
        let node = create_node(cfg, "ehas-hil-fault-control")?;
        let name = ServiceNames::new(&cfg.server.ipc.service_prefix).fault_control;
        let svc = node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<FaultControl>()
            .max_publishers(4)
            .subscriber_max_buffer_size(4)
            .open_or_create()
            .map_err(|e| setup_err(format!("service {name}"), e))?;
        let sub = subscriber_of(&svc, &name, None)?;
        let (ack_svc, ack_ev, ack_name) = fault_ack_services(cfg, &node)?;
        let ack = publisher_of(&ack_svc, &ack_name)?;
        let ack_ready = ack_ev
            .notifier_builder()
            .create()
            .map_err(|e| setup_err(format!("notifier {ack_name}-ready"), e))?;
        Ok(IoxFaultControl {
            sub,
            ack,
            ack_ready,
            tick_s: cfg.tick_s(),
            names: cfg.actuator_names(),
            _node: node,
        })
    }

    /// The next request (oldest first), if one arrived: its `request_id`, and the schedule
    /// parsed and validated.
    pub fn take(&self) -> Option<(u32, Result<FaultSchedule, String>)> {
        let sample = match self.sub.receive() {
            Ok(Some(s)) => *s.payload(),
            Ok(None) => return None,
            Err(e) => return Some((0, Err(format!("receive: {e:?}")))),
        };
        Some((
            sample.request_id,
            parse_fault_control(&sample, self.tick_s, &self.names),
        ))
    }

    /// Answers request `request_id` (`FAULT_ACK_*`; `tick`: see [`FaultAck::tick`]) and wakes
    /// the clients waiting on `<prefix>/fault-ack-ready`.
    pub fn ack(&self, result: u32, request_id: u32, tick: u64) -> Result<(), IpcError> {
        let a = FaultAck {
            version: crate::wire::ABI_VERSION,
            result,
            request_id,
            reserved: 0,
            tick,
        };
        self.ack
            .send_copy(a)
            .map_err(|e| IpcError::Publish(format!("fault-ack: {e:?}")))?;
        self.ack_ready
            .notify()
            .map_err(|e| IpcError::Publish(format!("fault-ack-ready: {e:?}")))?;
        Ok(())
    }
}

/// Validates a [`FaultControl`] request into a schedule for a plant of the actuators `names`
/// (every event must target one of them, by name when there are several).
pub fn parse_fault_control(
    c: &FaultControl,
    tick_s: f64,
    names: &[String],
) -> Result<FaultSchedule, String> {
    if c.version != crate::wire::ABI_VERSION {
        return Err(format!(
            "version {} (expected {})",
            c.version,
            crate::wire::ABI_VERSION
        ));
    }
    match c.op {
        crate::wire::FAULT_OP_CLEAR => Ok(FaultSchedule::empty()),
        crate::wire::FAULT_OP_REPLACE => {
            let text = c.text().ok_or("schedule text is not UTF-8 or too long")?;
            let s = FaultSchedule::from_toml_str("fault-control", text, tick_s)
                .map_err(|e| e.to_string())?;
            s.check_targets("fault-control", names)
                .map_err(|e| e.to_string())?;
            Ok(s)
        }
        op => Err(format!("unknown op {op}")),
    }
}

/// Sends a fault-control request to a running plant and waits (up to `wait`) for the
/// plant's [`FaultAck`] to it: `result` [`FAULT_ACK_APPLIED`](crate::wire::FAULT_ACK_APPLIED)
/// with the first tick run with the new schedule, or rejected / busy.
///
/// It blocks on the `<prefix>/fault-ack-ready` event, so it returns as soon as the plant's
/// non-real-time side answers (a few milliseconds after the tick boundary the change applied
/// at), not on the once-a-second status sample. The request carries a fresh `request_id`
/// (whatever `c.request_id` holds is replaced), so answers to other clients are ignored.
///
/// The publisher stays alive until the answer: a sample whose publisher is gone before the
/// plant's subscriber connected to it is never delivered.
pub fn send_fault_control(
    cfg: &HilConfig,
    c: &FaultControl,
    wait: Duration,
) -> Result<FaultAck, IpcError> {
    let node = create_node(cfg, "ehas-hil-faults")?;
    // subscribe to the answers before asking, so the answer cannot be missed
    let (ack_svc, ack_ev, ack_name) = fault_ack_services(cfg, &node)?;
    let acks = subscriber_of(&ack_svc, &ack_name, Some(16))?;
    let ready = ack_ev
        .listener_builder()
        .create()
        .map_err(|e| setup_err(format!("listener {ack_name}-ready"), e))?;
    let name = ServiceNames::new(&cfg.server.ipc.service_prefix).fault_control;
    let svc = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<FaultControl>()
        .open()
        .map_err(|e| setup_err(format!("service {name} (is the plant running?)"), e))?;
    let publisher = publisher_of(&svc, &name)?;
    let mut req = *c;
    req.request_id = fresh_request_id();
    let n = publisher
        .send_copy(req)
        .map_err(|e| PortError::send(Port::FaultControl, e))?;
    if n == 0 {
        return Err(IpcError::Publish(
            "fault-control: the plant is not subscribed".into(),
        ));
    }
    let start = Instant::now();
    loop {
        loop {
            match acks.receive() {
                Ok(Some(s)) if s.payload().request_id == req.request_id => {
                    return Ok(*s.payload());
                }
                Ok(Some(_)) => {} // another client's answer
                Ok(None) => break,
                Err(e) => return Err(IpcError::Receive(format!("fault-ack: {e:?}"))),
            }
        }
        let left = wait.saturating_sub(start.elapsed());
        if left.is_zero() {
            return Err(IpcError::Receive(format!(
                "the plant did not answer the change within {:.1} s",
                wait.as_secs_f64()
            )));
        }
        match ready.timed_wait(|_| {}, left) {
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(IpcError::Receive(format!("fault-ack-ready: {e:?}"))),
        }
    }
}

/// A non-zero request id unlikely to be another client's: the process id and the time.
fn fresh_request_id() -> u32 {
    let t = crate::rt::clock::monotonic_ns();
    let x = crate::faults::splitmix64(t ^ ((std::process::id() as u64) << 32));
    (x as u32).max(1)
}
