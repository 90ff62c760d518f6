//! The iceoryx2 implementation under the one path it had before it was split: every item of
//! [`super::services`], [`super::plant`], [`super::client`] and [`super::fault_control`]
//! re-exported, so that code written against `ipc::iox::…` keeps compiling. New code names
//! the module an item lives in.

pub use super::client::{
    AckPublisher, IoxController, LatestSubscriber, ShadowSubscriber, StatusWatcher,
};
pub use super::fault_control::{parse_fault_control, send_fault_control, IoxFaultControl};
pub use super::plant::{AckSubscriber, IoxPlant, IoxStatusPublisher, PlantLock};
pub use super::services::{
    cleanup_dead_nodes, create_node, iceoryx2_config, ServiceNames, FEEDBACK_BUFFER,
};
