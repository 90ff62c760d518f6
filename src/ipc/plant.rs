//! The plant's ends of its iceoryx2 services ([`super::services`]): [`IoxPlant`], the ports
//! of the real-time loop and of replay's playback (command subscriber, feedback publisher and
//! its ready notifier, shadow publisher); [`IoxStatusPublisher`], the status from the
//! non-real-time side; [`AckSubscriber`], the acknowledgements lockstep playback waits for;
//! and [`PlantLock`], one plant per service prefix. The plant's end of the fault-control
//! exchange is [`super::fault_control::IoxFaultControl`].

use std::fs::File;
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::services::{
    ack_services, create_node, description_service, iceoryx2_config, open_or_create_err,
    publisher_of, service_name, setup_err, subscriber_of, ServiceNames, FEEDBACK_BUFFER,
};
use super::{
    drain_newest, CommandSource, FeedbackSink, IpcError, Port, PortError, COMMAND_BUFFER,
    COMMAND_MAX_PUBLISHERS, MAX_COMMANDS_PER_TICK,
};
use crate::config::HilConfig;
use crate::wire::{
    CommandFrame as Command, FeedbackFrame as Feedback, PlantDescription, ShadowFrame as Shadow,
    Status,
};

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
