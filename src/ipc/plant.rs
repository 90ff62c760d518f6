//! The plant's ends of its iceoryx2 services ([`super::services`]): [`IoxPlant`], the ports
//! of the real-time loop and of replay's playback (command subscriber, feedback publisher and
//! its ready notifier, shadow publisher); [`IoxStatusPublisher`], the status from the
//! non-real-time side; [`AckSubscriber`], the acknowledgements lockstep playback waits for;
//! and [`PlantLock`], one plant per service prefix. The plant's end of the fault-control
//! exchange is [`super::fault_control::IoxFaultControl`].

use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

pub use super::plant_lock::PlantLock;
use super::services::{
    ack_services, create_node, description_service, iceoryx2_config, open_or_create_err,
    publisher_of, service_name, setup_err, subscriber_of, ServiceNames, FEEDBACK_BUFFER,
};
use super::{
    supersedes, CommandSource, FeedbackSink, IpcError, Port, PortError, COMMAND_BUFFER,
    COMMAND_MAX_PUBLISHERS, MAX_COMMANDS_PER_TICK,
};
use crate::config::HilConfig;
use crate::wire::{
    CommandFrame as Command, FeedbackEntry, FeedbackFrame as Feedback, PlantDescription,
    ShadowFrame as Shadow, Status, MAX_ACTUATORS,
};

/// How much of each frame [`IoxPlant`] touches in shared memory, and how it publishes
/// (docs/performance.md "The plant path"). A frame is a header and 64 entries (a command 5 KB,
/// a feedback 8 KB), of which a plant uses as many as it has actuators; every byte of shared
/// memory the plant writes is a cache line the controller's core reads back, and each line the
/// controller wrote is one the plant's core must fetch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameAccess {
    /// The header and the entries in use only (the default): a command is read as its header
    /// and its first `count` entries (the entries past `count` are not commanded by the
    /// sample, docs/abi.md, so the rest of the copy is zero); a feedback sample is loaned and
    /// its header and entries written in place, up to the most entries any sample of this
    /// port had (its `count`), the rest left as iceoryx2 created it: zero. So subscribers see
    /// the same bytes as from [`FrameAccess::Copy`] for any frame whose entries past `count`
    /// are zero, as the plant's always are.
    #[default]
    InUse,
    /// The whole frame, written into a loaned sample (one copy), and read whole: the same
    /// bytes as [`FrameAccess::Copy`] for any frame (the Zenoh bridge, which forwards frames
    /// byte for byte).
    Whole,
    /// The whole frame by `send_copy` (a copy on the stack, then into shared memory), read
    /// whole: the path before issue 13, kept for `cargo bench --bench tick_path` to compare.
    Copy,
}

impl FrameAccess {
    /// Lower-case name (bench labels).
    pub fn as_str(self) -> &'static str {
        match self {
            FrameAccess::InUse => "in_use",
            FrameAccess::Whole => "whole",
            FrameAccess::Copy => "copy",
        }
    }
}

/// A loaned, not yet written feedback sample.
type FeedbackLoan =
    iceoryx2::sample_mut_uninit::SampleMutUninit<ipc::Service, std::mem::MaybeUninit<Feedback>, ()>;

/// The plant's ports: command subscriber, feedback publisher, ready notifier, shadow publisher.
pub struct IoxPlant {
    // field order = drop order: the loaned sample, then the ports, then the node
    /// The feedback sample [`FeedbackSink::prepare`] loaned for the next publish.
    loaned: Option<FeedbackLoan>,
    sub: Subscriber<ipc::Service, Command, ()>,
    feedback: Publisher<ipc::Service, Feedback, ()>,
    ready: Notifier<ipc::Service>,
    shadow: Option<Publisher<ipc::Service, Shadow, ()>>,
    max_commands_per_tick: u32,
    access: FrameAccess,
    /// Most feedback entries any published sample had (see [`FrameAccess::InUse`]).
    feedback_entries: usize,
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
            // the drain holds the newest sample while it receives the next (take_newest)
            .subscriber_max_borrowed_samples(2)
            .open_or_create()
            .map_err(|e| open_or_create_err(format!("service {}", names.command), e))?;
        let sub = subscriber_of(&cmd_svc, &names.command, Some(COMMAND_BUFFER))?;
        let fb_svc = node
            .service_builder(&service_name(&names.feedback)?)
            .publish_subscribe::<Feedback>()
            .max_publishers(1)
            .subscriber_max_buffer_size(FEEDBACK_BUFFER)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| open_or_create_err(format!("service {}", names.feedback), e))?;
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
            loaned: None,
            sub,
            feedback,
            ready,
            shadow,
            max_commands_per_tick: MAX_COMMANDS_PER_TICK,
            access: FrameAccess::default(),
            feedback_entries: 0,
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

    /// Chooses how much of each frame is read and written (default [`FrameAccess::InUse`]).
    pub fn set_frame_access(&mut self, access: FrameAccess) {
        self.access = access;
    }
}

impl CommandSource for IoxPlant {
    /// At most [`IoxPlant::max_commands_per_tick`] samples (by default
    /// [`MAX_COMMANDS_PER_TICK`]), the newest by send time and sequence: the
    /// subscriber visits its publishers in connection order, and a publisher that keeps
    /// sending would otherwise keep this loop going.
    fn take_newest(&mut self) -> Result<(Option<Command>, u32), IpcError> {
        // the newest is kept as its sample (in shared memory) until the drain ends, and only
        // it is copied out, once: a command frame is 5 KB
        let mut newest = None;
        let mut n = 0;
        while n < self.max_commands_per_tick {
            match self.sub.receive() {
                Ok(Some(s)) => {
                    n += 1;
                    let newer = newest.as_ref().is_none_or(|b: &Sample<_, Command, _>| {
                        supersedes(&s.payload().header, &b.payload().header)
                    });
                    if newer {
                        newest = Some(s);
                    }
                }
                Ok(None) => break,
                Err(e) => return Err(PortError::receive(Port::Command, e).into()),
            }
        }
        let copy = |s: Sample<_, Command, _>| match self.access {
            FrameAccess::InUse => command_in_use(s.payload()),
            FrameAccess::Whole | FrameAccess::Copy => *s.payload(),
        };
        Ok((newest.map(copy), n))
    }
}

/// A copy of `c`'s header and of its first `count` entries (clamped to the frame), the other
/// entries zero: what the plant reads of a command ([`FrameAccess::InUse`]).
#[inline]
fn command_in_use(c: &Command) -> Command {
    let n = (c.header.count as usize).min(MAX_ACTUATORS);
    let mut out = Command {
        header: c.header,
        ..Command::default()
    };
    out.entries[..n].copy_from_slice(&c.entries[..n]);
    out
}

impl IoxPlant {
    /// Loans a feedback sample, writes `f`'s header and its first `n` entries into it, sends.
    fn send_in_place(&mut self, f: &Feedback, n: usize) -> Result<(), PortError> {
        let n = n.min(MAX_ACTUATORS);
        let mut sample = match self.loaned.take() {
            Some(s) => s,
            None => self
                .feedback
                .loan_uninit()
                .map_err(|e| PortError::send(Port::Feedback, e.into()))?,
        };
        let p = sample.payload_mut().as_mut_ptr();
        // SAFETY: `p` points to the loaned payload, valid for writes of a whole frame; the
        // header and `n` <= MAX_ACTUATORS entries are written through raw field pointers.
        unsafe {
            std::ptr::addr_of_mut!((*p).header).write(f.header);
            let entries = std::ptr::addr_of_mut!((*p).entries).cast::<FeedbackEntry>();
            std::ptr::copy_nonoverlapping(f.entries.as_ptr(), entries, n);
        }
        // SAFETY: every byte of the payload is initialised: the header and the first `n`
        // entries were just written; the entries past `n` lie in the publisher's own data
        // segment, which iceoryx2 zeroes when it creates it (its shared memory is created with
        // `zero_memory`), and no sample of this port ever wrote past `n` (`n` only grows), so
        // they are still zero (a whole-frame publish sets `n` to all entries from then on).
        let sample = unsafe { sample.assume_init() };
        sample
            .send()
            .map_err(|e| PortError::send(Port::Feedback, e))?;
        Ok(())
    }
}

impl FeedbackSink for IoxPlant {
    /// Publishes `feedback` as [`IoxPlant::set_frame_access`] says, then notifies the listeners
    /// of `<prefix>/feedback-ready` (one notification per tick for the whole plant; iceoryx2
    /// makes the system call only for a listener that took the previous one).
    fn publish(&mut self, feedback: &Feedback) -> Result<(), IpcError> {
        match self.access {
            FrameAccess::InUse => {
                let count = (feedback.header.count as usize).min(MAX_ACTUATORS);
                debug_assert!(
                    feedback.entries[count..]
                        .iter()
                        .all(|e| *e == FeedbackEntry::default()),
                    "feedback entries past count must be zero for FrameAccess::InUse"
                );
                self.feedback_entries = self.feedback_entries.max(count);
                self.send_in_place(feedback, self.feedback_entries)?;
            }
            FrameAccess::Whole => {
                // every entry written: an in-use publish after it must overwrite them all
                self.feedback_entries = MAX_ACTUATORS;
                self.send_in_place(feedback, MAX_ACTUATORS)?;
            }
            FrameAccess::Copy => {
                self.feedback_entries = MAX_ACTUATORS;
                self.feedback
                    .send_copy(*feedback)
                    .map_err(|e| PortError::send(Port::Feedback, e))?;
            }
        }
        self.ready
            .notify()
            .map_err(|e| PortError::notify(Port::FeedbackReady, e))?;
        Ok(())
    }

    /// Loans the next feedback sample (unless one is loaned) and touches its first cache
    /// lines and the command subscriber's queue; a failed loan is left to the publish, which
    /// loans again and reports it. [`FrameAccess::Copy`] loans nothing.
    fn prepare(&mut self) {
        let _ = self.sub.has_samples();
        if self.access == FrameAccess::Copy || self.loaned.is_some() {
            return;
        }
        if let Ok(mut s) = self.feedback.loan_uninit() {
            let p = s.payload_mut().as_mut_ptr();
            // SAFETY: `p` points to the loaned payload, valid for writes of a whole frame;
            // the header is written (with the zero header) and is written again by the
            // publish before the sample is sent.
            unsafe { std::ptr::addr_of_mut!((*p).header).write(Default::default()) };
            self.loaned = Some(s);
        }
    }

    fn publish_shadow(&mut self, shadow: &Shadow) -> Result<(), IpcError> {
        if let Some(p) = &self.shadow {
            p.send_copy(*shadow)
                .map_err(|e| PortError::send(Port::Shadow, e))?;
        }
        Ok(())
    }
}

/// Publishes [`Status`] and the plant's [`PlantDescription`] from the non-real-time side.
pub struct IoxStatusPublisher {
    publisher: Publisher<ipc::Service, Status, ()>,
    description: Publisher<ipc::Service, PlantDescription, ()>,
    _node: Node<ipc::Service>,
}

impl IoxStatusPublisher {
    /// Creates its own node, the status publisher and the description publisher, and
    /// publishes `description` once (history 1: a client that subscribes later gets it when
    /// [`IoxStatusPublisher::serve_late_subscribers`] runs).
    pub fn create(cfg: &HilConfig, description: &PlantDescription) -> Result<Self, IpcError> {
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
        let names = ServiceNames::new(&cfg.server.ipc.service_prefix);
        let desc_svc = description_service(&node, &names)?;
        let desc = desc_svc.publisher_builder().create().map_err(|e| match e {
            iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers => {
                IpcError::PlantAlreadyRunning {
                    prefix: cfg.server.ipc.service_prefix.clone(),
                    detail: format!("{} already has its one publisher", names.description),
                }
            }
            other => setup_err(format!("publisher {}", names.description), other),
        })?;
        desc.send_copy(*description)
            .map_err(|e| PortError::send(Port::Description, e))?;
        Ok(IoxStatusPublisher {
            publisher,
            description: desc,
            _node: node,
        })
    }

    /// Hands the description's history to subscribers that connected since the last call
    /// (iceoryx2 delivers history when a publisher updates its connections).
    pub fn serve_late_subscribers(&self) {
        use iceoryx2::port::update_connections::UpdateConnections;
        let _ = self.description.update_connections();
    }

    /// Publishes one status sample.
    pub fn publish(&self, s: &Status) -> Result<(), IpcError> {
        self.publisher
            .send_copy(*s)
            .map_err(|e| PortError::send(Port::Status, e))?;
        Ok(())
    }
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
