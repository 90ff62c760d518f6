//! A client's ends of the plant's iceoryx2 services ([`super::services`]): the library the
//! example controller (`tools/controller.rs`), the FDL client (`tools/fdl.rs`), `soak` and
//! `demo`, and the integration tests use.
//!
//! * [`IoxController`]: command publisher, feedback subscriber and the feedback-ready
//!   listener to block on (a controller's loop), and the plant's description, read once at
//!   connection, so a client resolves an actuator's name to its entry index once
//!   ([`IoxController::index_of`]) and then reads and writes `entries[index]`;
//! * [`LatestSubscriber`] (and [`ShadowSubscriber`]): the newest sample of a plant service;
//! * [`StatusWatcher`]: the plant's status from another process;
//! * [`AckPublisher`]: a client's acknowledgement of each tick, for lockstep playback.
//!
//! A client changes a running plant's fault schedule with
//! [`super::fault_control::send_fault_control`].

use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::services::{
    ack_services, create_node, description_service, open_err, publisher_of, service_name,
    setup_err, subscriber_of, ServiceNames,
};
use super::{IpcError, Port, PortError};
use crate::config::HilConfig;
use crate::wire::{
    CommandFrame as Command, FeedbackFrame as Feedback, PlantDescription, ShadowFrame as Shadow,
    Status,
};

/// A client's acknowledgement publisher (`<prefix>/ack` and its `-ready` event).
pub struct AckPublisher {
    publisher: Publisher<ipc::Service, crate::wire::Ack, ()>,
    notifier: Notifier<ipc::Service>,
    _node: Node<ipc::Service>,
}

impl AckPublisher {
    /// Creates (or opens) the ack service.
    pub fn create(cfg: &HilConfig, node_name: &str) -> Result<Self, IpcError> {
        let node = create_node(cfg, node_name)?;
        let (svc, ev, name) = ack_services(cfg, &node)?;
        let publisher = publisher_of(&svc, &name)?;
        let notifier = ev
            .notifier_builder()
            .create()
            .map_err(|e| setup_err(format!("notifier {name}-ready"), e))?;
        Ok(AckPublisher {
            publisher,
            notifier,
            _node: node,
        })
    }

    /// Acknowledges `tick`.
    pub fn ack(&self, tick: u64) -> Result<(), IpcError> {
        let a = crate::wire::Ack {
            version: crate::wire::ABI_VERSION,
            reserved: 0,
            tick,
        };
        self.publisher
            .send_copy(a)
            .map_err(|e| PortError::send(Port::Ack, e))?;
        self.notifier
            .notify()
            .map_err(|e| PortError::notify(Port::AckReady, e))?;
        Ok(())
    }
}

/// A controller's connection to a running plant: command publisher, feedback subscriber and
/// the feedback-ready listener to block on.
pub struct IoxController {
    cmd: Publisher<ipc::Service, Command, ()>,
    desc_sub: Subscriber<ipc::Service, PlantDescription, ()>,
    description: std::cell::Cell<Option<PlantDescription>>,
    wait: Duration,
    fb: LatestSubscriber<Feedback>,
    listener: Listener<ipc::Service>,
    names: ServiceNames,
    node: Node<ipc::Service>,
}

/// Reads the newest sample of a plant service (shadow comparison, status).
pub struct LatestSubscriber<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    sub: Subscriber<ipc::Service, T, ()>,
    port: Port,
}

/// Reads the shadow comparison.
pub type ShadowSubscriber = LatestSubscriber<Shadow>;

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> LatestSubscriber<T> {
    /// Opens `name` (which must exist, the service of `port`) for reading.
    pub fn open(node: &Node<ipc::Service>, name: &str, port: Port) -> Result<Self, IpcError> {
        let svc = node
            .service_builder(&service_name(name)?)
            .publish_subscribe::<T>()
            .open()
            .map_err(|e| setup_err(format!("service {name}"), e))?;
        let sub = subscriber_of(&svc, name, None)?;
        Ok(LatestSubscriber { sub, port })
    }

    /// Drains and returns the newest sample.
    pub fn newest(&self) -> Result<Option<T>, IpcError> {
        let mut newest = None;
        loop {
            match self.sub.receive() {
                Ok(Some(s)) => newest = Some(*s.payload()),
                Ok(None) => break,
                Err(e) => return Err(PortError::receive(self.port, e).into()),
            }
        }
        Ok(newest)
    }
}

/// Watches the plant's status service from another process (soak progress, monitoring).
pub struct StatusWatcher {
    sub: LatestSubscriber<Status>,
    _node: Node<ipc::Service>,
}

impl StatusWatcher {
    /// Opens the status service, retrying until `wait` has passed.
    pub fn connect(cfg: &HilConfig, node_name: &str, wait: Duration) -> Result<Self, IpcError> {
        let node = create_node(cfg, node_name)?;
        let name = ServiceNames::new(&cfg.server.ipc.service_prefix).status;
        let start = Instant::now();
        loop {
            match LatestSubscriber::<Status>::open(&node, &name, Port::Status) {
                Ok(sub) => return Ok(StatusWatcher { sub, _node: node }),
                Err(e) if start.elapsed() >= wait => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(50)),
            }
        }
    }

    /// The newest status, if one arrived since the last call.
    pub fn newest(&self) -> Result<Option<Status>, IpcError> {
        self.sub.newest()
    }
}

impl IoxController {
    /// Opens the plant's services, retrying until `wait` has passed (the plant may still be
    /// starting).
    pub fn connect(
        cfg: &HilConfig,
        node_name: &str,
        wait: Duration,
    ) -> Result<IoxController, IpcError> {
        let node = create_node(cfg, node_name)?;
        let names = ServiceNames::new(&cfg.server.ipc.service_prefix);
        let start = Instant::now();
        loop {
            match Self::open(&node, &names).and_then(|ports| {
                let svc = description_service(&node, &names)?;
                let d = subscriber_of(&svc, &names.description, Some(1))?;
                Ok((ports, d))
            }) {
                Ok(((cmd, fb, listener), desc_sub)) => {
                    return Ok(IoxController {
                        cmd,
                        desc_sub,
                        description: std::cell::Cell::new(None),
                        wait,
                        fb: LatestSubscriber {
                            sub: fb,
                            port: Port::Feedback,
                        },
                        listener,
                        names,
                        node,
                    })
                }
                Err(e) if start.elapsed() >= wait => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }

    #[allow(clippy::type_complexity)]
    fn open(
        node: &Node<ipc::Service>,
        names: &ServiceNames,
    ) -> Result<
        (
            Publisher<ipc::Service, Command, ()>,
            Subscriber<ipc::Service, Feedback, ()>,
            Listener<ipc::Service>,
        ),
        IpcError,
    > {
        // Open (never create) the plant's feedback service, so a controller can never give a
        // second plant room to publish.
        let fb_svc = node
            .service_builder(&service_name(&names.feedback)?)
            .publish_subscribe::<Feedback>()
            .open()
            .map_err(|e| {
                open_err(
                    format!("service {} (is the plant running?)", names.feedback),
                    e,
                )
            })?;
        let ev = node
            .service_builder(&service_name(&names.feedback_ready)?)
            .event()
            .open()
            .map_err(|e| setup_err(format!("event {}", names.feedback_ready), e))?;
        let cmd_svc = node
            .service_builder(&service_name(&names.command)?)
            .publish_subscribe::<Command>()
            .open()
            .map_err(|e| open_err(format!("service {}", names.command), e))?;
        let cmd = publisher_of(&cmd_svc, &names.command)?;
        let fb = subscriber_of(&fb_svc, &names.feedback, None)?;
        let listener = ev
            .listener_builder()
            .create()
            .map_err(|e| setup_err(format!("listener {}", names.feedback_ready), e))?;
        Ok((cmd, fb, listener))
    }

    /// The plant's description, as published at its start-up: read once (waiting up to the
    /// connection's wait for it), then kept.
    pub fn description(&self) -> Result<PlantDescription, IpcError> {
        if let Some(d) = self.description.get() {
            return Ok(d);
        }
        let start = Instant::now();
        loop {
            match self.desc_sub.receive() {
                Ok(Some(s)) => {
                    let d = *s.payload();
                    self.description.set(Some(d));
                    return Ok(d);
                }
                Ok(None) if start.elapsed() >= self.wait => {
                    return Err(IpcError::Receive(format!(
                        "{}: no plant description within {:?} (is the plant running?)",
                        self.names.description, self.wait
                    )))
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(5)),
                Err(e) => return Err(PortError::receive(Port::Description, e).into()),
            }
        }
    }

    /// Actuators in the plant (from its description).
    pub fn actuator_count(&self) -> Result<usize, IpcError> {
        Ok(self.description()?.count as usize)
    }

    /// The entry index of the actuator called `name` (resolve once, then use the index).
    pub fn index_of(&self, name: &str) -> Result<Option<usize>, IpcError> {
        Ok(self.description()?.index_of(name))
    }

    /// An empty command sample for this plant: version set, every actuator covered (`count`
    /// is the plant's, from its description), every entry zero. Fill the entries, stamp
    /// `sequence` and `send_time_ns`, send.
    pub fn command_frame(&self) -> Result<Command, IpcError> {
        let mut c = Command::default();
        c.header.count = self.description()?.count;
        Ok(c)
    }

    /// Sends a command sample.
    pub fn send(&self, c: &Command) -> Result<(), IpcError> {
        self.cmd
            .send_copy(*c)
            .map_err(|e| PortError::send(Port::Command, e))?;
        Ok(())
    }

    /// Blocks until the plant signals new feedback or `timeout` passes, then returns the newest
    /// feedback received (if any).
    pub fn wait_feedback(&self, timeout: Duration) -> Result<Option<Feedback>, IpcError> {
        if let Some(f) = self.newest_feedback()? {
            return Ok(Some(f));
        }
        match self.listener.timed_wait(|_| {}, timeout) {
            // a signal (SIGTERM to stop the controller) ends the wait early, and is no error
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(PortError::wait(Port::FeedbackReady, e).into()),
        }
        self.newest_feedback()
    }

    /// Drains the feedback subscriber and returns the newest sample.
    pub fn newest_feedback(&self) -> Result<Option<Feedback>, IpcError> {
        self.fb.newest()
    }

    /// Opens the shadow service (shadow mode) for reading.
    pub fn shadow_subscriber(&self) -> Result<ShadowSubscriber, IpcError> {
        LatestSubscriber::open(&self.node, &self.names.shadow, Port::Shadow)
    }

    /// Cleans up after dead nodes (a plant that was killed), so the plant's restart is seen.
    pub fn cleanup_dead_nodes(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }
}
