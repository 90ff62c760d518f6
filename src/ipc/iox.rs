//! iceoryx2 0.10 implementation of the plant's IPC, and the controller-side client used by the
//! example controller, the soak test and the integration tests.
//!
//! Services under the configured prefix:
//! * `<prefix>/command`: [`Command`], latest value wins (subscriber buffer 1, safe overflow,
//!   up to 8 publishers; the plant takes at most [`MAX_COMMANDS_PER_TICK`] samples a tick and
//!   keeps the newest by send time and sequence);
//! * `<prefix>/feedback`: [`Feedback`], one publisher (the plant), every tick;
//! * `<prefix>/feedback-ready`: event notified after each feedback;
//! * `<prefix>/status`: [`Status`], about once a second, from the non-real-time side;
//! * `<prefix>/shadow`: [`Shadow`], shadow mode only;
//! * `<prefix>/fault-control`: [`FaultControl`] requests in, and `<prefix>/fault-ack` (+
//!   `-ready` event): the plant's [`FaultAck`] to each, from the non-real-time side.
//!
//! Ports of `ipc::Service` are not `Send`: each thread creates its own node and ports.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::{
    drain_newest, CommandSource, FeedbackSink, IpcError, Port, PortError, COMMAND_BUFFER,
    COMMAND_MAX_PUBLISHERS, MAX_COMMANDS_PER_TICK,
};
use crate::config::HilConfig;
use crate::faults::FaultSchedule;
use crate::wire::{Command, FaultAck, FaultControl, Feedback, Shadow, Status};

/// Most feedback samples a subscriber may buffer: a monitor (a fault detector) that must see
/// every tick subscribes with this buffer and survives 64 ms of its own scheduling delay.
pub const FEEDBACK_BUFFER: usize = 64;

/// The full service names for a prefix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    /// Commands to the plant.
    pub command: String,
    /// Feedback from the plant.
    pub feedback: String,
    /// Event notified after each feedback.
    pub feedback_ready: String,
    /// Plant status.
    pub status: String,
    /// Shadow comparison.
    pub shadow: String,
    /// Client acknowledgements (lockstep playback).
    pub ack: String,
    /// Fault schedule changes for a running plant.
    pub fault_control: String,
    /// The plant's answers to them (and `<fault_ack>-ready`, the event after each).
    pub fault_ack: String,
}

impl ServiceNames {
    /// Names under `prefix`.
    pub fn new(prefix: &str) -> Self {
        ServiceNames {
            command: format!("{prefix}/command"),
            feedback: format!("{prefix}/feedback"),
            feedback_ready: format!("{prefix}/feedback-ready"),
            status: format!("{prefix}/status"),
            shadow: format!("{prefix}/shadow"),
            ack: format!("{prefix}/ack"),
            fault_control: format!("{prefix}/fault-control"),
            fault_ack: format!("{prefix}/fault-ack"),
        }
    }
}

fn setup_err(what: impl Into<String>, e: impl std::fmt::Debug) -> IpcError {
    IpcError::Setup {
        what: what.into(),
        detail: format!("{e:?}"),
    }
}

fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| setup_err(format!("service name {name:?}"), e))
}

type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

/// A publisher on `svc` (named `name` in errors).
fn publisher_of<T: std::fmt::Debug + ZeroCopySend + 'static>(
    svc: &PubSubFactory<T>,
    name: &str,
) -> Result<Publisher<ipc::Service, T, ()>, IpcError> {
    svc.publisher_builder()
        .create()
        .map_err(|e| setup_err(format!("publisher {name}"), e))
}

/// A subscriber on `svc`, with a buffer of `buffer` samples if given.
fn subscriber_of<T: std::fmt::Debug + ZeroCopySend + 'static>(
    svc: &PubSubFactory<T>,
    name: &str,
    buffer: Option<usize>,
) -> Result<Subscriber<ipc::Service, T, ()>, IpcError> {
    let b = svc.subscriber_builder();
    let b = match buffer {
        Some(n) => b.buffer_size(n),
        None => b,
    };
    b.create()
        .map_err(|e| setup_err(format!("subscriber {name}"), e))
}

/// Loads the iceoryx2 configuration named by the parameter file (or iceoryx2's defaults).
///
/// It also installs the plant's iceoryx2 logger ([`super::log::install`]) first, so that
/// iceoryx2 never writes to stderr from the real-time thread.
pub fn iceoryx2_config(cfg: &HilConfig) -> Result<Config, IpcError> {
    super::log::install();
    match cfg.iceoryx2_config_path() {
        None => Ok(Config::default()),
        Some(path) => {
            let text = path.display().to_string();
            let fp = FilePath::new(text.as_bytes())
                .map_err(|e| setup_err(format!("iceoryx2 config path {text}"), e))?;
            Config::from_file(&fp).map_err(|e| setup_err(format!("iceoryx2 config {text}"), e))
        }
    }
}

/// Creates a node with the rig's iceoryx2 configuration and signal handling left to us.
pub fn create_node(cfg: &HilConfig, name: &str) -> Result<Node<ipc::Service>, IpcError> {
    let iox = iceoryx2_config(cfg)?;
    let node_name = NodeName::new(name).map_err(|e| setup_err(format!("node name {name:?}"), e))?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .config(&iox)
        .create::<ipc::Service>()
        .map_err(|e| setup_err("iceoryx2 node", e))
}

/// Removes the resources of dead nodes (processes killed without cleaning up). Returns how
/// many dead nodes were cleaned.
pub fn cleanup_dead_nodes(cfg: &HilConfig) -> Result<u64, IpcError> {
    let iox = iceoryx2_config(cfg)?;
    let mut cleaned = 0;
    Node::<ipc::Service>::list(&iox, |state| {
        if let NodeState::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                cleaned += 1;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| setup_err("listing iceoryx2 nodes", e))?;
    Ok(cleaned)
}

/// An exclusive lock that only one plant per service prefix can hold. The kernel releases it
/// when the process dies, however it dies, so a killed plant never blocks its successor.
#[derive(Debug)]
pub struct PlantLock {
    _file: File,
    /// The lock file.
    pub path: std::path::PathBuf,
}

impl PlantLock {
    /// Takes the lock for `prefix` under `dir`.
    pub fn acquire(dir: &std::path::Path, prefix: &str) -> Result<PlantLock, IpcError> {
        let safe: String = prefix
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        std::fs::create_dir_all(dir)
            .map_err(|e| setup_err(format!("creating {}", dir.display()), e))?;
        let path = dir.join(format!("ehas_plant_{safe}.lock"));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| setup_err(format!("opening {}", path.display()), e))?;
        // SAFETY: flock on a valid open descriptor.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            return Err(IpcError::PlantAlreadyRunning {
                prefix: prefix.to_string(),
                detail: format!("{} is locked by another process", path.display()),
            });
        }
        Ok(PlantLock { _file: file, path })
    }
}

/// The plant's ports: command subscriber, feedback publisher, ready notifier, shadow publisher.
pub struct IoxPlant {
    // field order = drop order: ports before the node
    sub: Subscriber<ipc::Service, Command, ()>,
    feedback: Publisher<ipc::Service, Feedback, ()>,
    ready: Notifier<ipc::Service>,
    shadow: Option<Publisher<ipc::Service, Shadow, ()>>,
    max_commands_per_tick: u32,
    _node: Node<ipc::Service>,
    _lock: PlantLock,
}

impl IoxPlant {
    /// Creates the plant's node and ports (call on the thread that will use them). Fails
    /// clearly when another plant serves the same prefix.
    pub fn create(cfg: &HilConfig, shadow: bool) -> Result<IoxPlant, IpcError> {
        let prefix = &cfg.server.ipc.service_prefix;
        let iox = iceoryx2_config(cfg)?;
        let lock_dir = std::path::PathBuf::from(iox.global.root_path().to_string());
        let lock = PlantLock::acquire(&lock_dir, prefix)?;
        let node = create_node(cfg, "ehas-hil-plant")?;
        let names = ServiceNames::new(prefix);
        let cmd_svc = node
            .service_builder(&service_name(&names.command)?)
            .publish_subscribe::<Command>()
            .subscriber_max_buffer_size(COMMAND_BUFFER)
            .history_size(0)
            .enable_safe_overflow(true)
            .max_publishers(COMMAND_MAX_PUBLISHERS)
            .open_or_create()
            .map_err(|e| setup_err(format!("service {}", names.command), e))?;
        let sub = subscriber_of(&cmd_svc, &names.command, Some(COMMAND_BUFFER))?;
        let fb_svc = node
            .service_builder(&service_name(&names.feedback)?)
            .publish_subscribe::<Feedback>()
            .max_publishers(1)
            .subscriber_max_buffer_size(FEEDBACK_BUFFER)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| setup_err(format!("service {}", names.feedback), e))?;
        let feedback = fb_svc.publisher_builder().create().map_err(|e| match e {
            iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers => {
                IpcError::PlantAlreadyRunning {
                    prefix: prefix.clone(),
                    detail: format!("{} already has its one publisher", names.feedback),
                }
            }
            other => setup_err(format!("publisher {}", names.feedback), other),
        })?;
        let ev = node
            .service_builder(&service_name(&names.feedback_ready)?)
            .event()
            .open_or_create()
            .map_err(|e| setup_err(format!("event {}", names.feedback_ready), e))?;
        let ready = ev
            .notifier_builder()
            .create()
            .map_err(|e| setup_err(format!("notifier {}", names.feedback_ready), e))?;
        let shadow = if shadow {
            let svc = node
                .service_builder(&service_name(&names.shadow)?)
                .publish_subscribe::<Shadow>()
                .max_publishers(1)
                .open_or_create()
                .map_err(|e| setup_err(format!("service {}", names.shadow), e))?;
            Some(publisher_of(&svc, &names.shadow)?)
        } else {
            None
        };
        Ok(IoxPlant {
            sub,
            feedback,
            ready,
            shadow,
            max_commands_per_tick: MAX_COMMANDS_PER_TICK,
            _node: node,
            _lock: lock,
        })
    }

    /// Most command samples [`CommandSource::take_newest`] takes per call (per tick).
    pub fn max_commands_per_tick(&self) -> u32 {
        self.max_commands_per_tick
    }

    /// Sets that limit (at least 1; default [`MAX_COMMANDS_PER_TICK`], which covers every
    /// publisher's buffer: a smaller one only delays samples by a tick).
    pub fn set_max_commands_per_tick(&mut self, n: u32) {
        self.max_commands_per_tick = n.max(1);
    }
}

impl CommandSource for IoxPlant {
    /// At most [`IoxPlant::max_commands_per_tick`] samples (by default
    /// [`MAX_COMMANDS_PER_TICK`]), the newest by send time and sequence: the
    /// subscriber visits its publishers in connection order, and a publisher that keeps
    /// sending would otherwise keep this loop going.
    fn take_newest(&mut self) -> Result<(Option<Command>, u32), IpcError> {
        let sub = &self.sub;
        drain_newest(self.max_commands_per_tick, || match sub.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(PortError::receive(Port::Command, e)),
        })
        .map_err(IpcError::Port)
    }
}

impl FeedbackSink for IoxPlant {
    fn publish(&mut self, feedback: &Feedback) -> Result<(), IpcError> {
        self.feedback
            .send_copy(*feedback)
            .map_err(|e| PortError::send(Port::Feedback, e))?;
        self.ready
            .notify()
            .map_err(|e| PortError::notify(Port::FeedbackReady, e))?;
        Ok(())
    }

    fn publish_shadow(&mut self, shadow: &Shadow) -> Result<(), IpcError> {
        if let Some(p) = &self.shadow {
            p.send_copy(*shadow)
                .map_err(|e| PortError::send(Port::Shadow, e))?;
        }
        Ok(())
    }
}

/// Publishes [`Status`] from the non-real-time side.
pub struct IoxStatusPublisher {
    publisher: Publisher<ipc::Service, Status, ()>,
    _node: Node<ipc::Service>,
}

impl IoxStatusPublisher {
    /// Creates its own node and the status publisher.
    pub fn create(cfg: &HilConfig) -> Result<Self, IpcError> {
        let node = create_node(cfg, "ehas-hil-status")?;
        let name = ServiceNames::new(&cfg.server.ipc.service_prefix).status;
        let svc = node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<Status>()
            .max_publishers(1)
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .open_or_create()
            .map_err(|e| setup_err(format!("service {name}"), e))?;
        let publisher = publisher_of(&svc, &name)?;
        Ok(IoxStatusPublisher {
            publisher,
            _node: node,
        })
    }

    /// Publishes one status sample.
    pub fn publish(&self, s: &Status) -> Result<(), IpcError> {
        self.publisher
            .send_copy(*s)
            .map_err(|e| PortError::send(Port::Status, e))?;
        Ok(())
    }
}

/// The plant's fault-control ports (non-real-time side): schedule changes sent by
/// `ehas-hil faults` (or any client) over `<prefix>/fault-control`, and the answers to them
/// over `<prefix>/fault-ack` (+ the `-ready` event).
pub struct IoxFaultControl {
    sub: Subscriber<ipc::Service, FaultControl, ()>,
    ack: Publisher<ipc::Service, FaultAck, ()>,
    ack_ready: Notifier<ipc::Service>,
    tick_s: f64,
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
    let ev_name = format!("{name}-ready");
    let ev = node
        .service_builder(&service_name(&ev_name)?)
        .event()
        .open_or_create()
        .map_err(|e| setup_err(format!("event {ev_name}"), e))?;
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
            tick_s: cfg.params.tick_s,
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
        Some((sample.request_id, parse_fault_control(&sample, self.tick_s)))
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

/// Validates a [`FaultControl`] request into a schedule.
pub fn parse_fault_control(c: &FaultControl, tick_s: f64) -> Result<FaultSchedule, String> {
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
            FaultSchedule::from_toml_str("fault-control", text, tick_s).map_err(|e| e.to_string())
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

type AckPortFactory = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    crate::wire::Ack,
    (),
>;

/// The ack service and its `-ready` event, created or opened with the one set of attributes
/// both sides use (4 publishers, a subscriber buffer of [`FEEDBACK_BUFFER`]).
fn ack_services(
    cfg: &HilConfig,
    node: &Node<ipc::Service>,
) -> Result<
    (
        AckPortFactory,
        iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
        String,
    ),
    IpcError,
> {
    let name = ServiceNames::new(&cfg.server.ipc.service_prefix).ack;
    let svc = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<crate::wire::Ack>()
        .max_publishers(4)
        .subscriber_max_buffer_size(FEEDBACK_BUFFER)
        .open_or_create()
        .map_err(|e| setup_err(format!("service {name}"), e))?;
    let ev_name = format!("{name}-ready");
    let ev = node
        .service_builder(&service_name(&ev_name)?)
        .event()
        .open_or_create()
        .map_err(|e| setup_err(format!("event {ev_name}"), e))?;
    Ok((svc, ev, name))
}

/// Acknowledgements from a client under test (`<prefix>/ack`), for lockstep playback.
pub struct AckSubscriber {
    sub: Subscriber<ipc::Service, crate::wire::Ack, ()>,
    listener: Listener<ipc::Service>,
    svc: iceoryx2::service::port_factory::publish_subscribe::PortFactory<
        ipc::Service,
        crate::wire::Ack,
        (),
    >,
    _node: Node<ipc::Service>,
}

impl AckSubscriber {
    /// Creates (or opens) the ack service and its event, and subscribes.
    pub fn create(cfg: &HilConfig) -> Result<Self, IpcError> {
        let node = create_node(cfg, "ehas-hil-playback-ack")?;
        let (svc, ev, name) = ack_services(cfg, &node)?;
        let sub = subscriber_of(&svc, &name, Some(FEEDBACK_BUFFER))?;
        let listener = ev
            .listener_builder()
            .create()
            .map_err(|e| setup_err(format!("listener {name}-ready"), e))?;
        Ok(AckSubscriber {
            sub,
            listener,
            svc,
            _node: node,
        })
    }

    /// Waits until a client has an ack publisher (it subscribes to the feedback first, so its
    /// subscriber exists too); `false` on timeout.
    pub fn wait_for_client(&self, timeout: Duration) -> bool {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if self.svc.dynamic_config().number_of_publishers() > 0 {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// Waits until an acknowledgement of `tick` (or later) arrives; `false` on timeout.
    pub fn wait_for(&self, tick: u64, timeout: Duration) -> Result<bool, IpcError> {
        let start = Instant::now();
        loop {
            loop {
                match self.sub.receive() {
                    Ok(Some(s)) if s.payload().tick >= tick => return Ok(true),
                    Ok(Some(_)) => {}
                    Ok(None) => break,
                    Err(e) => return Err(PortError::receive(Port::Ack, e).into()),
                }
            }
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return Ok(false);
            }
            self.listener
                .timed_wait(|_| {}, left.min(Duration::from_millis(20)))
                .map_err(|e| PortError::wait(Port::AckReady, e))?;
        }
    }
}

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
            match Self::open(&node, &names) {
                Ok((cmd, fb, listener)) => {
                    return Ok(IoxController {
                        cmd,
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
                setup_err(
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
            .map_err(|e| setup_err(format!("service {}", names.command), e))?;
        let cmd = publisher_of(&cmd_svc, &names.command)?;
        let fb = subscriber_of(&fb_svc, &names.feedback, None)?;
        let listener = ev
            .listener_builder()
            .create()
            .map_err(|e| setup_err(format!("listener {}", names.feedback_ready), e))?;
        Ok((cmd, fb, listener))
    }

    /// Sends a command.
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
