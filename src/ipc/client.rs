//! A client's ends of the plant's iceoryx2 services ([`super::services`]): the library the
//! example controller (`tools/controller.rs`), the FDL client (`tools/fdl.rs`), `soak` and
//! `demo`, and the integration tests use.
//!
//! * [`IoxController`]: command publisher, feedback subscriber and, when it waits on the
//!   event ([`FeedbackWait::Event`], the default), the feedback-ready listener to block on (a
//!   controller's loop); with [`FeedbackWait::Poll`] no listener at all, the subscriber
//!   polled instead. And the plant's description, read once at connection, so a client
//!   resolves an actuator's name to its entry index once ([`IoxController::index_of`]) and
//!   then reads and writes `entries[index]`;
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

/// How a controller waits for the plant's next feedback sample.
///
/// The plant notifies `<prefix>/feedback-ready` after every feedback. iceoryx2 makes that a
/// `sendto` system call on the plant's real-time thread for each listener that took the
/// previous notification (2.7 us in a hot loop, several times that cold), and none when the
/// event has no listener. A controller that polls creates no listener, so the plant's notify
/// costs it nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FeedbackWait {
    /// Block on the `feedback-ready` event (a listener port): woken once per tick, at the
    /// cost of the plant's `sendto`.
    #[default]
    Event,
    /// No listener port: poll the feedback subscriber, pausing `interval` between polls
    /// (a sleep; the OS's timer slack, 50 us for a normal thread, comes on top). A zero
    /// interval spins, which takes a whole CPU.
    Poll {
        /// The pause between two polls that found nothing new.
        interval: Duration,
    },
}

impl FeedbackWait {
    /// Its mode's name, as the example controller's `--wait` takes it (`event`, `poll`).
    pub fn name(self) -> &'static str {
        match self {
            FeedbackWait::Event => "event",
            FeedbackWait::Poll { .. } => "poll",
        }
    }
}

/// The modes of [`FeedbackWait`] by name, as the example controller's `--wait` and `soak
/// --controller-wait` take them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum WaitMode {
    /// Block on the feedback-ready event ([`FeedbackWait::Event`]).
    #[default]
    Event,
    /// Poll the feedback subscriber, no listener ([`FeedbackWait::Poll`]).
    Poll,
}

impl WaitMode {
    /// The wait of this mode; `poll_interval` is the pause between polls (unused for
    /// [`WaitMode::Event`]).
    pub fn with_interval(self, poll_interval: Duration) -> FeedbackWait {
        match self {
            WaitMode::Event => FeedbackWait::Event,
            WaitMode::Poll => FeedbackWait::Poll {
                interval: poll_interval,
            },
        }
    }
}

/// A controller's connection to a running plant: command publisher, feedback subscriber and
/// (waiting on the event) the feedback-ready listener to block on.
pub struct IoxController {
    cmd: Publisher<ipc::Service, Command, ()>,
    desc_sub: Subscriber<ipc::Service, PlantDescription, ()>,
    description: std::cell::Cell<Option<PlantDescription>>,
    wait: Duration,
    fb: LatestSubscriber<Feedback>,
    /// `None` when the controller polls ([`FeedbackWait::Poll`]).
    listener: Option<Listener<ipc::Service>>,
    /// The pause between polls ([`FeedbackWait::Poll`]; unused with a listener).
    poll_interval: Duration,
    /// Polls that found no new sample, since the connection.
    empty_polls: std::cell::Cell<u64>,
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
    /// starting); waits for feedback on the event ([`FeedbackWait::Event`]).
    pub fn connect(
        cfg: &HilConfig,
        node_name: &str,
        wait: Duration,
    ) -> Result<IoxController, IpcError> {
        Self::connect_waiting(cfg, node_name, wait, FeedbackWait::Event)
    }

    /// As [`IoxController::connect`], waiting for feedback as `how` says: with
    /// [`FeedbackWait::Poll`] the `feedback-ready` event is not opened and no listener is
    /// created.
    pub fn connect_waiting(
        cfg: &HilConfig,
        node_name: &str,
        wait: Duration,
        how: FeedbackWait,
    ) -> Result<IoxController, IpcError> {
        let node = create_node(cfg, node_name)?;
        let names = ServiceNames::new(&cfg.server.ipc.service_prefix);
        let listen = how == FeedbackWait::Event;
        let poll_interval = match how {
            FeedbackWait::Event => Duration::ZERO,
            FeedbackWait::Poll { interval } => interval,
        };
        let start = Instant::now();
        loop {
            match Self::open(&node, &names, listen).and_then(|ports| {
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
                        poll_interval,
                        empty_polls: std::cell::Cell::new(0),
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
        listen: bool,
    ) -> Result<
        (
            Publisher<ipc::Service, Command, ()>,
            Subscriber<ipc::Service, Feedback, ()>,
            Option<Listener<ipc::Service>>,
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
        let cmd_svc = node
            .service_builder(&service_name(&names.command)?)
            .publish_subscribe::<Command>()
            .open()
            .map_err(|e| open_err(format!("service {}", names.command), e))?;
        let cmd = publisher_of(&cmd_svc, &names.command)?;
        let fb = subscriber_of(&fb_svc, &names.feedback, None)?;
        let listener = if listen {
            Some(Self::listener(node, names)?)
        } else {
            None
        };
        Ok((cmd, fb, listener))
    }

    /// A listener on the plant's `feedback-ready` event.
    fn listener(
        node: &Node<ipc::Service>,
        names: &ServiceNames,
    ) -> Result<Listener<ipc::Service>, IpcError> {
        node.service_builder(&service_name(&names.feedback_ready)?)
            .event()
            .open()
            .map_err(|e| setup_err(format!("event {}", names.feedback_ready), e))?
            .listener_builder()
            .create()
            .map_err(|e| setup_err(format!("listener {}", names.feedback_ready), e))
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

    /// How this connection waits for feedback.
    pub fn feedback_wait(&self) -> FeedbackWait {
        match self.listener {
            Some(_) => FeedbackWait::Event,
            None => FeedbackWait::Poll {
                interval: self.poll_interval,
            },
        }
    }

    /// Waits until new feedback is there or `timeout` passes, then returns the newest feedback
    /// received (if any): blocked on the event, or polling ([`FeedbackWait`]). A signal
    /// (SIGTERM to stop the controller) ends the wait early, and is no error.
    pub fn wait_feedback(&self, timeout: Duration) -> Result<Option<Feedback>, IpcError> {
        if let Some(f) = self.newest_feedback()? {
            return Ok(Some(f));
        }
        let Some(listener) = &self.listener else {
            return self.poll_feedback(timeout);
        };
        match listener.timed_wait(|_| {}, timeout) {
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(PortError::wait(Port::FeedbackReady, e).into()),
        }
        self.newest_feedback()
    }

    /// Polls the feedback subscriber until a sample comes, `timeout` passes or a signal
    /// interrupts a pause.
    fn poll_feedback(&self, timeout: Duration) -> Result<Option<Feedback>, IpcError> {
        let start = Instant::now();
        loop {
            if let Some(f) = self.newest_feedback()? {
                return Ok(Some(f));
            }
            self.empty_polls.set(self.empty_polls.get() + 1);
            if start.elapsed() >= timeout || !pause(self.poll_interval) {
                return Ok(None);
            }
        }
    }

    /// How many polls found no new sample since the connection (0 waiting on the event): the
    /// polling's cost, one subscriber receive and one pause each.
    pub fn empty_polls(&self) -> u64 {
        self.empty_polls.get()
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

/// Pauses `interval` on CLOCK_MONOTONIC (zero: one spin-loop hint); false when a signal cut
/// the pause short (unlike `std::thread::sleep`, which sleeps on after a signal).
fn pause(interval: Duration) -> bool {
    if interval.is_zero() {
        std::hint::spin_loop();
        return true;
    }
    let ts = libc::timespec {
        tv_sec: interval.as_secs() as libc::time_t,
        tv_nsec: interval.subsec_nanos() as libc::c_long,
    };
    // SAFETY: clock_nanosleep(2) with a valid relative timespec and no remainder pointer.
    let rc = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, 0, &ts, std::ptr::null_mut()) };
    rc != libc::EINTR
}

/// A read-only view of a running plant (the live scope, `ehas-hil scope`): subscribers to the
/// feedback (with a buffer of [`FEEDBACK_BUFFER`](super::services::FEEDBACK_BUFFER) samples,
/// so a poll every few tens of milliseconds sees every tick), status, description and, when
/// the plant has one, shadow services. It opens no publisher: the plant's command and
/// fault-control services see nothing of it (a fault change from a monitor goes through
/// [`super::fault_control::send_fault_control`], which makes its own short-lived ports).
///
/// Each service counts it as one subscriber and its node as one node (`docs/abi.md`,
/// "Limits": 16 subscribers and 32 nodes a service).
pub struct PlantMonitor {
    fb: Subscriber<ipc::Service, Feedback, ()>,
    fb_svc: super::services::PubSubFactory<Feedback>,
    status: LatestSubscriber<Status>,
    desc: Subscriber<ipc::Service, PlantDescription, ()>,
    shadow: Option<ShadowSubscriber>,
    names: ServiceNames,
    node: Node<ipc::Service>,
}

impl PlantMonitor {
    /// Opens the plant's services once (no retry: a plant that is not running is an error
    /// the caller retries on).
    pub fn open(cfg: &HilConfig, node_name: &str) -> Result<PlantMonitor, IpcError> {
        let node = create_node(cfg, node_name)?;
        let names = ServiceNames::new(&cfg.server.ipc.service_prefix);
        let fb_svc = node
            .service_builder(&service_name(&names.feedback)?)
            .publish_subscribe::<Feedback>()
            .open()
            .map_err(|e| {
                setup_err(
                    format!("service {} (is the plant running?)", names.feedback),
                    e,
                )
            })?;
        let fb = subscriber_of(
            &fb_svc,
            &names.feedback,
            Some(super::services::FEEDBACK_BUFFER),
        )?;
        let status = LatestSubscriber::open(&node, &names.status, Port::Status)?;
        let desc_svc = description_service(&node, &names)?;
        let desc = subscriber_of(&desc_svc, &names.description, Some(1))?;
        Ok(PlantMonitor {
            fb,
            fb_svc,
            status,
            desc,
            shadow: None,
            names,
            node,
        })
    }

    /// Whether the plant's feedback publisher is there (false once the plant has gone).
    pub fn plant_present(&self) -> bool {
        self.fb_svc.dynamic_config().number_of_publishers() > 0
    }

    /// Hands every feedback sample received since the last call to `f`, oldest first.
    pub fn drain_feedback(&self, mut f: impl FnMut(&Feedback)) -> Result<usize, IpcError> {
        let mut n = 0;
        loop {
            match self.fb.receive() {
                Ok(Some(s)) => {
                    f(s.payload());
                    n += 1;
                }
                Ok(None) => return Ok(n),
                Err(e) => return Err(PortError::receive(Port::Feedback, e).into()),
            }
        }
    }

    /// The newest status, if one arrived since the last call.
    pub fn newest_status(&self) -> Result<Option<Status>, IpcError> {
        self.status.newest()
    }

    /// The plant's description, if one arrived since the last call (at connection, and again
    /// when a restarted plant publishes its own).
    pub fn newest_description(&self) -> Result<Option<PlantDescription>, IpcError> {
        let mut newest = None;
        loop {
            match self.desc.receive() {
                Ok(Some(s)) => newest = Some(*s.payload()),
                Ok(None) => return Ok(newest),
                Err(e) => return Err(PortError::receive(Port::Description, e).into()),
            }
        }
    }

    /// The newest shadow sample; opens the shadow service on first use (it exists only while
    /// an actuator runs in shadow mode: `Ok(None)` until then).
    pub fn newest_shadow(&mut self) -> Result<Option<Shadow>, IpcError> {
        if self.shadow.is_none() {
            match LatestSubscriber::open(&self.node, &self.names.shadow, Port::Shadow) {
                Ok(s) => self.shadow = Some(s),
                Err(_) => return Ok(None),
            }
        }
        match &self.shadow {
            Some(s) => s.newest(),
            None => Ok(None),
        }
    }
}
