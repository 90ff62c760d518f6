//! The scope's link to the plant: one ordinary (not real-time) thread that owns the iceoryx2
//! node and ports ([`PlantMonitor`]: they are not `Send`), polls them every
//! [`POLL_PERIOD`], keeps the [`Snapshot`] that `/metrics` reads and broadcasts the page's
//! messages (JSON text) to every WebSocket.
//!
//! It connects when the plant is there, says so when it is not (not started yet, or gone),
//! and connects again when a plant (re)appears: a plant is taken as gone when its feedback
//! publisher has left, or when no feedback arrived for [`STALE_AFTER`]; a tick counter that
//! goes backwards is a restarted plant even if no gap was seen.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tokio::sync::broadcast;

use crate::config::HilConfig;
use crate::ipc::client::PlantMonitor;
use crate::wire::{FeedbackFrame, PlantDescription, ShadowFrame, Status, MAX_ACTUATORS};

/// How often the link polls the plant's services.
pub const POLL_PERIOD: Duration = Duration::from_millis(20);
/// No feedback for this long: the plant is taken as gone.
pub const STALE_AFTER: Duration = Duration::from_millis(1500);
/// How often a batch of decimated samples goes to the pages.
const BATCH_PERIOD: Duration = Duration::from_millis(100);
/// Pause between connection attempts while no plant is there.
const RETRY_PERIOD: Duration = Duration::from_millis(250);

/// What the link knows now; `/metrics` and a newly connected page read it.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// Connected to a plant that publishes feedback.
    pub connected: bool,
    /// Why not, or whom (a line for the page).
    pub detail: String,
    /// Connections made since the scope started (the first one included).
    pub connections: u64,
    /// The plant's description (at the latest connection).
    pub description: Option<PlantDescription>,
    /// The newest status sample.
    pub status: Option<Status>,
    /// Status samples received since the scope started.
    pub status_samples: u64,
    /// The newest feedback sample.
    pub feedback: Option<FeedbackFrame>,
    /// Feedback samples received since the scope started.
    pub feedback_samples: u64,
}

impl Snapshot {
    /// The actuators' names, in the plant's order (empty without a description).
    pub fn actuator_names(&self) -> Vec<String> {
        match &self.description {
            Some(d) => d.actuators[..(d.count as usize).min(MAX_ACTUATORS)]
                .iter()
                .map(|a| a.name_str().unwrap_or("?").to_string())
                .collect(),
            None => Vec::new(),
        }
    }
}

/// The link's shared state: the snapshot, the page channel, the stop flag.
pub struct Link {
    snapshot: Mutex<Snapshot>,
    /// Every page's messages (JSON text).
    pub pages: broadcast::Sender<Arc<str>>,
    stop: AtomicBool,
    decimate: u64,
}

impl Link {
    /// A link that keeps every `decimate`-th tick for the pages.
    pub fn new(decimate: u64) -> Arc<Link> {
        let (pages, _) = broadcast::channel(256);
        Arc::new(Link {
            snapshot: Mutex::new(Snapshot::default()),
            pages,
            stop: AtomicBool::new(false),
            decimate: decimate.max(1),
        })
    }

    /// The snapshot (a poisoned lock is still read: it holds plain values).
    pub fn snapshot(&self) -> MutexGuard<'_, Snapshot> {
        self.snapshot.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Asks the thread to end.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    fn send(&self, v: &Value) {
        // no page connected is no error
        let _ = self.pages.send(Arc::from(v.to_string()));
    }

    /// The messages a page gets when it connects: the link state, the description, the
    /// newest status.
    pub fn greeting(&self) -> Vec<Arc<str>> {
        let s = self.snapshot().clone();
        let mut out = vec![link_message(&s)];
        if let Some(d) = &s.description {
            out.push(description_message(d));
        }
        if let Some(st) = &s.status {
            out.push(status_message(st));
        }
        out.into_iter().map(|v| Arc::from(v.to_string())).collect()
    }

    fn set_link(&self, connected: bool, detail: String) {
        let msg = {
            let mut s = self.snapshot();
            if s.connected != connected || s.detail != detail {
                tracing::info!("{detail}");
            }
            if connected && !s.connected {
                s.connections += 1;
            }
            s.connected = connected;
            s.detail = detail;
            link_message(&s)
        };
        self.send(&msg);
    }
}

/// Runs the link until [`Link::stop`]: connect, follow, reconnect.
pub fn run(link: &Link, cfg: &HilConfig, node_name: &str) {
    let prefix = cfg.server.ipc.service_prefix.clone();
    link.set_link(false, format!("waiting for the plant on {prefix}"));
    while !link.stopped() {
        let _ = crate::ipc::services::cleanup_dead_nodes(cfg);
        match PlantMonitor::open(cfg, node_name) {
            Ok(mut m) if m.plant_present() => {
                let why = follow(link, &mut m, &prefix);
                {
                    // a gone plant's counters are not exported as if live (the page keeps
                    // its last view, under the banner that says the plant is gone)
                    let mut s = link.snapshot();
                    s.status = None;
                    s.feedback = None;
                }
                link.set_link(false, why);
            }
            Ok(_) => link.set_link(false, format!("plant not running on {prefix}")),
            Err(e) => link.set_link(false, format!("plant not running on {prefix} ({e})")),
        }
        std::thread::sleep(RETRY_PERIOD);
    }
}

/// Decimated samples waiting for the next batch to the pages.
#[derive(Default)]
struct Batch {
    t_s: Vec<f64>,
    tick: Vec<u64>,
    /// Per actuator: position, velocity, head, rod, applied current, lagged current.
    series: Vec<[Vec<f64>; 6]>,
    shadow_t_s: Vec<f64>,
    /// Per actuator: simplified position, reference position, difference.
    shadow: Vec<[Vec<f64>; 3]>,
}

impl Batch {
    fn push(&mut self, f: &FeedbackFrame) {
        let e = f.active();
        if self.series.len() != e.len() {
            self.series = vec![Default::default(); e.len()];
        }
        self.t_s.push(f.header.sim_time_ns as f64 * 1e-9);
        self.tick.push(f.header.tick);
        for (s, e) in self.series.iter_mut().zip(e) {
            let v = [
                e.position_m,
                e.velocity_m_s,
                e.p_head_pa,
                e.p_rod_pa,
                e.current_applied_ma,
                e.lagged_current_ma,
            ];
            for (col, x) in s.iter_mut().zip(v) {
                col.push(x);
            }
        }
    }

    fn push_shadow(&mut self, sh: &ShadowFrame, tick_s: f64) {
        let n = (sh.count as usize).min(MAX_ACTUATORS);
        if self.shadow.len() != n {
            self.shadow = vec![Default::default(); n];
        }
        self.shadow_t_s.push((sh.tick + 1) as f64 * tick_s);
        for (i, s) in self.shadow.iter_mut().enumerate() {
            let e = &sh.entries[i];
            s[0].push(e.simplified_position_m);
            s[1].push(e.reference_position_m);
            s[2].push(e.position_diff_m);
        }
    }

    fn take_message(&mut self, last: &FeedbackFrame, shadow_mask: u64) -> Value {
        let b = std::mem::take(self);
        let acts: Vec<Value> = b
            .series
            .into_iter()
            .zip(last.active())
            .map(|(s, e)| {
                let [pos, vel, ph, pr, cur, lag] = s;
                json!({"position_m": pos, "velocity_m_s": vel, "p_head_pa": ph,
                       "p_rod_pa": pr, "current_applied_ma": cur, "lagged_current_ma": lag,
                       "fault_mask": e.fault_mask.to_string(), "status": e.status,
                       "commands_rejected": e.commands_rejected})
            })
            .collect();
        let shadow: Vec<Value> = b
            .shadow
            .into_iter()
            .enumerate()
            .filter(|(i, _)| shadow_mask & (1u64 << i) != 0)
            .map(|(i, [sim, reference, diff])| {
                json!({"index": i, "simplified_position_m": sim,
                       "reference_position_m": reference, "position_diff_m": diff})
            })
            .collect();
        json!({"type": "feedback", "t_s": b.t_s, "tick": b.tick, "actuators": acts,
               "header_status": last.header.status,
               "deadline_misses": last.header.deadline_misses,
               "shadow_t_s": b.shadow_t_s, "shadow": shadow})
    }
}

/// Follows one plant until it is gone; returns why.
fn follow(link: &Link, m: &mut PlantMonitor, prefix: &str) -> String {
    let mut last_fb = Instant::now();
    let mut last_batch = Instant::now();
    let mut last_tick: Option<u64> = None;
    let mut batch = Batch::default();
    let mut newest: Option<FeedbackFrame> = None;
    let mut got_any = false;
    let mut shadow_mask = 0u64;
    let mut tick_s = 1e-3;
    while !link.stopped() {
        if let Ok(Some(d)) = m.newest_description() {
            tick_s = d.tick_ns as f64 * 1e-9;
            link.snapshot().description = Some(d);
            link.send(&description_message(&d));
        }
        let mut restarted = false;
        let drained = m.drain_feedback(|f| {
            if last_tick.is_some_and(|t| f.header.tick < t) {
                restarted = true;
            }
            last_tick = Some(f.header.tick);
            if f.header.tick % link.decimate == 0 {
                batch.push(f);
            }
            newest = Some(*f);
        });
        match drained {
            Err(e) => return format!("lost the plant on {prefix}: {e}"),
            Ok(0) => {}
            Ok(n) => {
                last_fb = Instant::now();
                let mut s = link.snapshot();
                s.feedback = newest;
                s.feedback_samples += n as u64;
            }
        }
        if restarted {
            return format!("the plant on {prefix} restarted (its tick went back)");
        }
        if newest.is_some() && !got_any {
            got_any = true;
            link.set_link(true, format!("connected to {prefix}"));
        }
        if let Ok(Some(sh)) = m.newest_shadow() {
            shadow_mask = sh.shadow_mask;
            batch.push_shadow(&sh, tick_s);
        }
        if let Ok(Some(st)) = m.newest_status() {
            {
                let mut s = link.snapshot();
                s.status = Some(st);
                s.status_samples += 1;
            }
            link.send(&status_message(&st));
        }
        if let (Some(f), true) = (&newest, last_batch.elapsed() >= BATCH_PERIOD) {
            last_batch = Instant::now();
            if !batch.t_s.is_empty() || !batch.shadow_t_s.is_empty() {
                link.send(&batch.take_message(f, shadow_mask));
            }
        }
        if !m.plant_present() {
            return format!("the plant on {prefix} has stopped");
        }
        if last_fb.elapsed() >= STALE_AFTER {
            return format!(
                "no feedback from {prefix} for {:.1} s",
                last_fb.elapsed().as_secs_f64()
            );
        }
        std::thread::sleep(POLL_PERIOD);
    }
    "the scope is stopping".into()
}

fn link_message(s: &Snapshot) -> Value {
    json!({"type": "link", "connected": s.connected, "detail": s.detail,
           "connections": s.connections})
}

/// The mode code's name.
fn mode_name(mode: u32) -> &'static str {
    match mode {
        crate::wire::MODE_SIMPLIFIED => "simplified",
        crate::wire::MODE_REFERENCE => "reference",
        crate::wire::MODE_SHADOW => "shadow",
        _ => "unknown",
    }
}

fn description_message(d: &PlantDescription) -> Value {
    let acts: Vec<Value> = d.actuators[..(d.count as usize).min(MAX_ACTUATORS)]
        .iter()
        .map(|a| {
            json!({"name": a.name_str().unwrap_or("?"), "mode": mode_name(a.mode),
                   "valve_kind": a.valve_kind, "hydraulics_kind": a.hydraulics_kind,
                   "mechanics_kind": a.mechanics_kind})
        })
        .collect();
    let bits: Vec<&str> = (0..64).map(crate::faults::fault_kind_name).collect();
    json!({"type": "description", "tick_ns": d.tick_ns, "actuators": acts,
           "fault_bit_names": bits})
}

/// The status sample as the page gets it (field names as in the ABI).
pub fn status_message(s: &Status) -> Value {
    json!({"type": "status", "state": s.state, "ticks": s.ticks,
        "misses_late_wakeup": s.misses_late_wakeup,
        "misses_compute_overrun": s.misses_compute_overrun,
        "misses_late_response": s.misses_late_response,
        "commands_received": s.commands_received, "commands_rejected": s.commands_rejected,
        "watchdog_trips": s.watchdog_trips, "records_dropped": s.records_dropped,
        "fault_changes_applied": s.fault_changes_applied,
        "fault_changes_rejected": s.fault_changes_rejected,
        "wakeup_p99_ns": s.wakeup_p99_ns, "wakeup_max_ns": s.wakeup_max_ns,
        "compute_p99_ns": s.compute_p99_ns, "compute_max_ns": s.compute_max_ns,
        "response_p99_ns": s.response_p99_ns, "response_max_ns": s.response_max_ns})
}
