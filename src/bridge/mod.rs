//! `ehas-hil bridge --zenoh`: the plant's services over Zenoh, so a controller on another
//! host drives the plant (docs/bridge.md). Two sides, each its own process, neither touching
//! the plant's real-time thread (the plant side is one more client of its services):
//!
//! * **plant side** (beside the plant): the feedback and status it reads from iceoryx2 go
//!   out on the Zenoh keys `<zenoh prefix>/feedback` and `/status`, the description answers
//!   queries on `/description`, and command samples arriving on `/command` are published on
//!   the plant's command service;
//! * **remote side** (`--remote`, on the controller's host): it recreates the services a
//!   controller opens (command, feedback, feedback-ready, description, status) from the Zenoh
//!   keys, so an unchanged controller runs there.
//!
//! Payloads cross the network unchanged, as the bytes of the ABI's `#[repr(C)]` frames; a
//! payload of the wrong size is rejected and counted by the bridge, anything else a plant
//! rejects (version, count, a non-finite value) is rejected and counted by the plant like a
//! local one. The remote side forwards a command only when it supersedes the last one it
//! forwarded (the plant's own rule, on the controller's clock); Zenoh carries them over one
//! reliable, ordered link; the plant side forwards them in their order of arrival, so they are
//! never reordered.
//!
//! **Clocks.** `send_time_ns` is the controller host's CLOCK_MONOTONIC, which means nothing on
//! the plant's host. The plant side therefore stamps each command with its own clock as it
//! forwards it (so the plant's command latency and catch-up rule see the arrival on the
//! plant's host), remembers the pairs, and writes the controller's original time back into the
//! feedback's `command_send_time_ns` on the way out (so the controller's round trip is on its
//! own clock, as locally). Every other byte crosses unchanged.

pub mod measure;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use zenoh::Wait;

use crate::config::HilConfig;
use crate::ipc::client::{IoxController, StatusWatcher};
use crate::ipc::plant::{IoxPlant, IoxStatusPublisher};
use crate::ipc::{CommandSource, FeedbackSink, IpcError};
use crate::rt::clock::monotonic_ns;
use crate::wire::{CommandFrame, FeedbackFrame, PlantDescription, Status};

/// Errors of the bridge. Every message is one line.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Zenoh failed (opening the session, declaring, sending).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// An iceoryx2 port failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The ABI table disagrees with a payload type (a change the bridge does not take).
    #[error("{0}")]
    Layout(String),
    /// The round-trip measurement failed (no answer, a thread panicked, a UDP socket).
    #[error("measure: {0}")]
    Measure(String),
    /// No plant description arrived.
    #[error("no plant description on {key} within {wait:?} (is the plant-side bridge running and connected?)")]
    NoDescription {
        /// The key queried.
        key: String,
        /// How long it waited.
        wait: Duration,
    },
}

fn zerr(e: impl std::fmt::Display) -> BridgeError {
    BridgeError::Zenoh(e.to_string())
}

/// A frame of the ABI that crosses the network as its bytes.
pub trait WireFrame: Copy + Default + 'static {
    /// Its Rust name in `src/wire/layout.rs`.
    const NAME: &'static str;
}
impl WireFrame for CommandFrame {
    const NAME: &'static str = "CommandFrame";
}
impl WireFrame for FeedbackFrame {
    const NAME: &'static str = "FeedbackFrame";
}
impl WireFrame for Status {
    const NAME: &'static str = "Status";
}
impl WireFrame for PlantDescription {
    const NAME: &'static str = "PlantDescription";
}

/// Checks that every payload of the ABI table is padding-free and that `T` is the size the
/// table says: then the bytes of a `T` are all initialized and every byte pattern is a `T`
/// (its scalars are integers and f64).
pub fn check_frame<T: WireFrame>() -> Result<(), BridgeError> {
    let all = crate::wire::layout::layouts();
    for p in &all {
        p.check_contiguous().map_err(BridgeError::Layout)?;
    }
    match all.iter().find(|p| p.name == T::NAME) {
        Some(p) if p.size == std::mem::size_of::<T>() => Ok(()),
        Some(p) => Err(BridgeError::Layout(format!(
            "{}: the table says {} bytes, the type is {}",
            T::NAME,
            p.size,
            std::mem::size_of::<T>()
        ))),
        None => Err(BridgeError::Layout(format!(
            "{} is not in src/wire/layout.rs",
            T::NAME
        ))),
    }
}

/// The bytes of a frame (after [`check_frame`] for its type).
pub fn frame_bytes<T: WireFrame>(v: &T) -> &[u8] {
    // SAFETY: check_frame::<T>() (called by every side before any frame moves) established
    // that T and all its parts are padding-free, so every byte of `v` is initialized; u8 has
    // alignment 1 and the slice borrows `v`.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

/// A frame from bytes received: `None` when the length is not the frame's.
pub fn frame_from_bytes<T: WireFrame>(b: &[u8]) -> Option<T> {
    if b.len() != std::mem::size_of::<T>() {
        return None;
    }
    let mut v = T::default();
    // SAFETY: the lengths are equal; T is plain old data without padding (check_frame), whose
    // scalars (integers, f64) accept every bit pattern; `v` is a valid, exclusively borrowed T.
    unsafe {
        std::ptr::copy_nonoverlapping(b.as_ptr(), (&mut v as *mut T).cast::<u8>(), b.len());
    }
    Some(v)
}

/// The Zenoh keys of one plant: `<prefix>/command`, `/feedback`, `/status`, `/description`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    /// Commands, controller to plant.
    pub command: String,
    /// Feedback, plant to controller.
    pub feedback: String,
    /// Status, plant to anyone.
    pub status: String,
    /// The description, a queryable of the plant side.
    pub description: String,
}

impl Keys {
    /// The keys under `prefix` (checked as Zenoh key expressions without wildcards).
    pub fn new(prefix: &str) -> Result<Keys, BridgeError> {
        let k = |s: &str| -> Result<String, BridgeError> {
            let key = format!("{}/{s}", prefix.trim_end_matches('/'));
            if key.contains(['*', '$']) {
                return Err(zerr(format!(
                    "key {key:?}: a wildcard names many keys, a bridge publishes on one"
                )));
            }
            zenoh::key_expr::KeyExpr::try_from(key.clone())
                .map_err(|e| zerr(format!("key {key:?}: {e}")))?;
            Ok(key)
        };
        Ok(Keys {
            command: k("command")?,
            feedback: k("feedback")?,
            status: k("status")?,
            description: k("description")?,
        })
    }
}

/// How a bridge connects and how long it runs.
#[derive(Debug, Clone, Default)]
pub struct BridgeOptions {
    /// Zenoh endpoints to connect to (`tcp/HOST:PORT`).
    pub connect: Vec<String>,
    /// Zenoh endpoints to listen on.
    pub listen: Vec<String>,
    /// The key prefix (default: the configuration's service prefix).
    pub key_prefix: String,
    /// Poll period of the iceoryx2 side.
    pub poll: Duration,
    /// Stop after this long (`None`: until `stop`).
    pub duration: Option<Duration>,
    /// How long the remote side waits for the plant's description.
    pub description_wait: Duration,
}

/// What a bridge forwarded and rejected.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct BridgeCounters {
    /// Feedback samples forwarded (plant side: iceoryx2 to Zenoh; remote: Zenoh to iceoryx2).
    pub feedback: u64,
    /// Command samples forwarded.
    pub commands: u64,
    /// Command samples not forwarded because an equal or newer one was (latest value wins;
    /// the remote side only, where the controller's clock is).
    pub commands_superseded: u64,
    /// Payloads from the network rejected: wrong size for their key.
    pub rejected_bad_size: u64,
    /// Status samples forwarded.
    pub status: u64,
    /// Whether the feedback ticks forwarded went backwards (a restarted plant).
    pub plant_restarts: u64,
}

/// The Zenoh configuration of a bridge: a peer on the given endpoints, no multicast scouting
/// (the endpoints say where the other side is), a lost link retried within a second.
pub fn zenoh_config(o: &BridgeOptions) -> Result<zenoh::Config, BridgeError> {
    let mut c = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    c.insert_json5("mode", "\"peer\"").map_err(zerr)?;
    c.insert_json5("scouting/multicast/enabled", "false")
        .map_err(zerr)?;
    c.insert_json5("connect/endpoints", &json(&o.connect))
        .map_err(zerr)?;
    c.insert_json5("listen/endpoints", &json(&o.listen))
        .map_err(zerr)?;
    // a lost link (the other side restarted) is retried every 100 ms to 1 s, not 1 to 4 s
    c.insert_json5(
        "connect/retry",
        "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}",
    )
    .map_err(zerr)?;
    Ok(c)
}

fn open_session(o: &BridgeOptions) -> Result<zenoh::Session, BridgeError> {
    zenoh::open(zenoh_config(o)?).wait().map_err(zerr)
}

fn newer(a: &CommandFrame, than: Option<&CommandFrame>) -> bool {
    than.is_none_or(|b| crate::ipc::supersedes(&a.header, &b.header))
}

fn done(stop: &AtomicBool, start: Instant, o: &BridgeOptions) -> bool {
    stop.load(Ordering::Relaxed) || o.duration.is_some_and(|d| start.elapsed() >= d)
}

/// The plant side's memory of the send times it replaced: (its own stamp, the controller's),
/// the last [`Restamps::LEN`] commands forwarded.
#[derive(Debug, Clone)]
pub struct Restamps {
    pairs: [(u64, u64); Restamps::LEN],
    next: usize,
}

impl Default for Restamps {
    fn default() -> Self {
        Restamps {
            pairs: [(0, 0); Restamps::LEN],
            next: 0,
        }
    }
}

impl Restamps {
    /// How many pairs are kept (the plant echoes the newest command it applied, a few at most
    /// behind the newest forwarded).
    pub const LEN: usize = 256;

    /// Remembers that the command sent at `original` went on with the stamp `local`.
    pub fn push(&mut self, local: u64, original: u64) {
        self.pairs[self.next] = (local, original);
        self.next = (self.next + 1) % Self::LEN;
    }

    /// The controller's send time of the command stamped `local`: `0` (unknown, as for a
    /// controller that does not stamp) when it is not among the last ones, e.g. a command
    /// forwarded by a bridge before a restart.
    pub fn original(&self, local: u64) -> u64 {
        if local == 0 {
            return 0;
        }
        self.pairs
            .iter()
            .find(|(l, _)| *l == local)
            .map_or(0, |(_, o)| *o)
    }
}

/// The plant side: forwards until `stop` (or the duration), then returns the counters.
pub fn run_plant_side(
    cfg: &HilConfig,
    o: &BridgeOptions,
    stop: &AtomicBool,
) -> Result<BridgeCounters, BridgeError> {
    check_frame::<CommandFrame>()?;
    check_frame::<FeedbackFrame>()?;
    check_frame::<Status>()?;
    check_frame::<PlantDescription>()?;
    let keys = Keys::new(&o.key_prefix)?;
    // a bridge killed before this one left its ports: free them before taking new ones
    let _ = crate::ipc::services::cleanup_dead_nodes(cfg);
    let ctl = IoxController::connect(cfg, "ehas-hil-bridge", Duration::from_secs(10))?;
    let description = ctl.description()?;
    let status = StatusWatcher::connect(cfg, "ehas-hil-bridge-status", Duration::from_secs(5))?;
    let session = open_session(o)?;
    let fb_pub = session
        .declare_publisher(keys.feedback.clone())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(zerr)?;
    let status_pub = session
        .declare_publisher(keys.status.clone())
        .wait()
        .map_err(zerr)?;
    let desc_bytes = frame_bytes(&description).to_vec();
    let _queryable = session
        .declare_queryable(keys.description.clone())
        .callback(move |q| {
            let _ = q.reply(q.key_expr().clone(), desc_bytes.clone()).wait();
        })
        .wait()
        .map_err(zerr)?;
    let cmd_sub = session
        .declare_subscriber(keys.command.clone())
        .wait()
        .map_err(zerr)?;
    let mut n = BridgeCounters::default();
    let mut last_tick = None;
    let mut stamps = Restamps::default();
    let mut last_stamp = 0;
    let start = Instant::now();
    while !done(stop, start, o) {
        let mut busy = false;
        if let Some(mut f) = ctl.newest_feedback()? {
            if last_tick.is_some_and(|t| f.header.tick < t) {
                n.plant_restarts += 1;
            }
            last_tick = Some(f.header.tick);
            f.header.command_send_time_ns = stamps.original(f.header.command_send_time_ns);
            fb_pub.put(frame_bytes(&f).to_vec()).wait().map_err(zerr)?;
            n.feedback += 1;
            busy = true;
        }
        while let Some(s) = cmd_sub.try_recv().map_err(zerr)? {
            busy = true;
            match frame_from_bytes::<CommandFrame>(&s.payload().to_bytes()) {
                None => n.rejected_bad_size += 1,
                Some(mut c) => {
                    // strictly increasing, so the plant's "latest send time wins" is the
                    // order of arrival even for two commands within one clock reading
                    let local = monotonic_ns().max(last_stamp + 1);
                    last_stamp = local;
                    stamps.push(local, c.header.send_time_ns);
                    c.header.send_time_ns = local;
                    ctl.send(&c)?;
                    n.commands += 1;
                }
            }
        }
        if let Some(s) = status.newest()? {
            status_pub
                .put(frame_bytes(&s).to_vec())
                .wait()
                .map_err(zerr)?;
            n.status += 1;
        }
        if !busy {
            std::thread::sleep(o.poll);
        }
    }
    Ok(n)
}

/// The plant's description from the plant side's queryable, retried until `wait`.
fn fetch_description(
    session: &zenoh::Session,
    keys: &Keys,
    wait: Duration,
) -> Result<PlantDescription, BridgeError> {
    let start = Instant::now();
    loop {
        let replies = session
            .get(keys.description.clone())
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(zerr)?;
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                if let Some(d) = frame_from_bytes::<PlantDescription>(&s.payload().to_bytes()) {
                    return Ok(d);
                }
            }
        }
        if start.elapsed() >= wait {
            return Err(BridgeError::NoDescription {
                key: keys.description.clone(),
                wait,
            });
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The remote side: recreates the plant's services under the configuration's service prefix
/// from the Zenoh keys, forwards until `stop` (or the duration), then returns the counters.
pub fn run_remote_side(
    cfg: &HilConfig,
    o: &BridgeOptions,
    stop: &AtomicBool,
) -> Result<BridgeCounters, BridgeError> {
    check_frame::<CommandFrame>()?;
    check_frame::<FeedbackFrame>()?;
    check_frame::<Status>()?;
    check_frame::<PlantDescription>()?;
    let keys = Keys::new(&o.key_prefix)?;
    let session = open_session(o)?;
    let fb_sub = session
        .declare_subscriber(keys.feedback.clone())
        .wait()
        .map_err(zerr)?;
    let status_sub = session
        .declare_subscriber(keys.status.clone())
        .wait()
        .map_err(zerr)?;
    let cmd_pub = session
        .declare_publisher(keys.command.clone())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(zerr)?;
    let description = fetch_description(&session, &keys, o.description_wait)?;
    let mut plant = IoxPlant::create(cfg, false)?;
    // frames cross the network byte for byte, entries past `count` included
    plant.set_frame_access(crate::ipc::plant::FrameAccess::Whole);
    let status = IoxStatusPublisher::create(cfg, &description)?;
    let mut n = BridgeCounters::default();
    let mut last_cmd: Option<CommandFrame> = None;
    let start = Instant::now();
    while !done(stop, start, o) {
        let mut busy = false;
        while let Some(s) = fb_sub.try_recv().map_err(zerr)? {
            busy = true;
            match frame_from_bytes::<FeedbackFrame>(&s.payload().to_bytes()) {
                Some(f) => {
                    plant.publish(&f)?;
                    n.feedback += 1;
                }
                None => n.rejected_bad_size += 1,
            }
        }
        let (cmd, _) = plant.take_newest()?;
        if let Some(c) = cmd {
            busy = true;
            if newer(&c, last_cmd.as_ref()) {
                cmd_pub.put(frame_bytes(&c).to_vec()).wait().map_err(zerr)?;
                last_cmd = Some(c);
                n.commands += 1;
            } else {
                n.commands_superseded += 1;
            }
        }
        while let Some(s) = status_sub.try_recv().map_err(zerr)? {
            match frame_from_bytes::<Status>(&s.payload().to_bytes()) {
                Some(st) => {
                    status.publish(&st)?;
                    n.status += 1;
                }
                None => n.rejected_bad_size += 1,
            }
        }
        status.serve_late_subscribers();
        if !busy {
            std::thread::sleep(o.poll);
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_cross_as_their_bytes() {
        check_frame::<CommandFrame>().expect("layout");
        let mut c = CommandFrame::default();
        c.header.sequence = 42;
        c.entries[3].current_ma = -1.25;
        c.entries[3].pwm_direction = -1;
        c.entries[3].lever_input_m = 0.002;
        c.entries[3].pwm_phase = 0.25;
        let b = frame_bytes(&c).to_vec();
        assert_eq!(b.len(), std::mem::size_of::<CommandFrame>());
        let back = frame_from_bytes::<CommandFrame>(&b).expect("same size");
        assert_eq!(back, c);
        assert!(frame_from_bytes::<CommandFrame>(&b[1..]).is_none());
        assert!(frame_from_bytes::<FeedbackFrame>(&b).is_none());
        check_frame::<FeedbackFrame>().expect("layout");
        let mut f = FeedbackFrame::default();
        f.header.tick = 7;
        f.entries[1].rod_position_m = 0.031;
        f.entries[1].valve_opening_2 = -0.5;
        let back = frame_from_bytes::<FeedbackFrame>(frame_bytes(&f)).expect("same size");
        assert_eq!(back, f);
    }

    #[test]
    fn restamps_give_back_the_controllers_send_time() {
        let mut r = Restamps::default();
        r.push(1_000, 77);
        r.push(1_001, 78);
        assert_eq!(r.original(1_000), 77);
        assert_eq!(r.original(1_001), 78);
        assert_eq!(r.original(999), 0, "not forwarded by this bridge: unknown");
        assert_eq!(r.original(0), 0, "an unstamped command stays unstamped");
        for i in 0..Restamps::LEN as u64 {
            r.push(2_000 + i, i);
        }
        assert_eq!(r.original(1_000), 0, "forgotten after LEN newer ones");
        assert_eq!(r.original(2_000 + 5), 5);
    }

    #[test]
    fn keys_are_under_the_prefix() {
        let k = Keys::new("ehas/gt-fuel").expect("keys");
        assert_eq!(k.feedback, "ehas/gt-fuel/feedback");
        assert_eq!(k.command, "ehas/gt-fuel/command");
        assert!(Keys::new("bad/$*x").is_err(), "a wildcard");
        assert!(Keys::new("ehas/*").is_err(), "a wildcard");
        assert!(Keys::new("bad//x").is_err(), "an empty chunk");
        assert!(Keys::new("bad/x?y").is_err(), "a reserved character");
    }
}
