//! The plant's iceoryx2 services and what both of their sides need to open them: the service
//! names under the configured prefix, the rig's iceoryx2 configuration and node, and the port
//! builders. The plant's ends are in [`super::plant`], a client's in [`super::client`], and
//! both ends of the fault-control exchange in [`super::fault_control`].
//!
//! Services under the configured prefix:
//! * `<prefix>/command`: [`CommandFrame`](crate::wire::CommandFrame) (ABI 2: one sample for
//!   the whole plant, an entry per actuator), latest value wins (subscriber
//!   buffer 1, safe overflow, up to 8 publishers; the plant takes at most
//!   [`MAX_COMMANDS_PER_TICK`](super::MAX_COMMANDS_PER_TICK) samples a tick and keeps the
//!   newest by send time and sequence);
//! * `<prefix>/feedback`: [`FeedbackFrame`](crate::wire::FeedbackFrame), one publisher (the
//!   plant), every tick;
//! * `<prefix>/description`: [`PlantDescription`](crate::wire::PlantDescription), the
//!   actuators' names, kinds and modes, published once at start-up with history 1 (a client
//!   that connects later still gets it);
//! * `<prefix>/feedback-ready`: event notified after each feedback;
//! * `<prefix>/status`: [`Status`](crate::wire::Status), about once a second, from the
//!   non-real-time side;
//! * `<prefix>/shadow`: [`ShadowFrame`](crate::wire::ShadowFrame), when any actuator runs in
//!   shadow mode;
//! * `<prefix>/ack` (+ `-ready` event): a client's [`Ack`](crate::wire::Ack) of each tick it
//!   handled, for lockstep playback;
//! * `<prefix>/fault-control`: [`FaultControl`](crate::wire::FaultControl) requests in, and
//!   `<prefix>/fault-ack` (+ `-ready` event): the plant's [`FaultAck`](crate::wire::FaultAck)
//!   to each, from the non-real-time side.
//!
//! Ports of `ipc::Service` are not `Send`: each thread creates its own node and ports.

use iceoryx2::config::Config;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::IpcError;
use crate::config::HilConfig;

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
    /// The plant's description (history 1).
    pub description: String,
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
            description: format!("{prefix}/description"),
            fault_ack: format!("{prefix}/fault-ack"),
        }
    }
}

pub(super) fn setup_err(what: impl Into<String>, e: impl std::fmt::Debug) -> IpcError {
    IpcError::Setup {
        what: what.into(),
        detail: format!("{e:?}"),
    }
}

/// A failed open of a publish-subscribe service `what` (e.g. `service <prefix>/feedback`) as an
/// [`IpcError::Setup`]; when iceoryx2 says `IncompatibleTypes` (the service's payload has
/// another type name, size or alignment: a peer built for another ABI version, such as an ABI 2
/// client or plant) the message says so.
pub(super) fn open_err(
    what: String,
    e: iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError,
) -> IpcError {
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as E;
    if matches!(e, E::IncompatibleTypes) {
        return setup_err(abi_mismatch(what), e);
    }
    setup_err(what, e)
}

/// [`open_err`] for `open_or_create` (the plant's side: a peer of another ABI created it).
pub(super) fn open_or_create_err(
    what: String,
    e: iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError,
) -> IpcError {
    use iceoryx2::service::builder::publish_subscribe::{
        PublishSubscribeOpenError as O, PublishSubscribeOpenOrCreateError as E,
    };
    if matches!(e, E::PublishSubscribeOpenError(O::IncompatibleTypes)) {
        return setup_err(abi_mismatch(what), e);
    }
    setup_err(what, e)
}

fn abi_mismatch(what: String) -> String {
    format!(
        "{what} carries another payload type than this build's ABI {} (another type name, size or alignment: a peer built for another ABI version, docs/abi.md \"ABI version\")",
        crate::wire::ABI_VERSION
    )
}

pub(super) fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| setup_err(format!("service name {name:?}"), e))
}

pub(super) type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

/// A publisher on `svc` (named `name` in errors).
pub(super) fn publisher_of<T: std::fmt::Debug + ZeroCopySend + 'static>(
    svc: &PubSubFactory<T>,
    name: &str,
) -> Result<Publisher<ipc::Service, T, ()>, IpcError> {
    svc.publisher_builder()
        .create()
        .map_err(|e| setup_err(format!("publisher {name}"), e))
}

/// A subscriber on `svc`, with a buffer of `buffer` samples if given.
pub(super) fn subscriber_of<T: std::fmt::Debug + ZeroCopySend + 'static>(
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
            if !path.is_file() {
                // say which key names it and where it is looked for, not iceoryx2's
                // `ConfigFileDoesNotExist`
                return Err(IpcError::Setup {
                    what: format!(
                        "{}: ipc.iceoryx2_config = {:?}",
                        cfg.source, cfg.server.ipc.iceoryx2_config
                    ),
                    detail: format!(
                        "no such file {text} (a relative path is relative to the configuration file; \
                         every process of the rig loads the same file, e.g. hil-config/iceoryx2.toml)"
                    ),
                });
            }
            let fp = FilePath::new(text.as_bytes())
                .map_err(|e| setup_err(format!("iceoryx2 config path {text}"), e))?;
            let iox = Config::from_file(&fp)
                .map_err(|e| setup_err(format!("iceoryx2 config {text}"), e))?;
            // iceoryx2 falls back on its global configuration where it has no node at hand
            // (removing a dead node whose details cannot be read): make that the rig's file
            // too, or it looks for a default file, warns "No config file was loaded" and
            // uses another root path (a no-op once set)
            let _ = Config::setup_global_config_from_file(&fp);
            Ok(iox)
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

/// The description service, created or opened with the one set of attributes both sides
/// use (one publisher, history 1, so a late subscriber gets the sample published at start-up).
pub(super) fn description_service(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
) -> Result<PubSubFactory<crate::wire::PlantDescription>, IpcError> {
    node.service_builder(&service_name(&names.description)?)
        .publish_subscribe::<crate::wire::PlantDescription>()
        .max_publishers(1)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .open_or_create()
        .map_err(|e| setup_err(format!("service {}", names.description), e))
}

pub(super) type AckPortFactory = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    crate::wire::Ack,
    (),
>;

/// The ack service and its `-ready` event, created or opened with the one set of attributes
/// both sides use (4 publishers, a subscriber buffer of [`FEEDBACK_BUFFER`]).
pub(super) fn ack_services(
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
    let ev = ready_event_of(node, &name)?;
    Ok((svc, ev, name))
}

/// The `<name>-ready` event that goes with a service both sides open or create (the ack and
/// fault-ack services).
pub(super) fn ready_event_of(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, IpcError> {
    let ev_name = format!("{name}-ready");
    node.service_builder(&service_name(&ev_name)?)
        .event()
        .open_or_create()
        .map_err(|e| setup_err(format!("event {ev_name}"), e))
}
