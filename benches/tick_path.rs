//! The plant path of one tick (receive + step + publish + notify) over real iceoryx2 services
//! in one process, beside the same tick over the in-memory IPC; and the parts of the
//! iceoryx2 publish, to see where its microseconds go (docs/performance.md "The plant path").
//!
//! `tick` group: a controller side (its own node: command publisher, feedback subscriber,
//! feedback-ready listener) sends a command, the plant side ([`IoxPlant`], the ports the
//! real-time loop uses) receives it, steps gt-fuel's simplified model, publishes the feedback
//! and notifies, and the controller takes the notification and the feedback. The plant
//! reads and publishes by each [`FrameAccess`] in turn (`copy`: the path before issue 13),
//! so old and new are measured in one run.
//!
//! `parts` group: the pieces on their own, on a private service of the feedback type with one
//! subscriber and one listener: `send_copy`, loan + write in place + send, a notify that
//! finds the listener waiting (the syscall) or already notified, receive on an empty
//! subscriber, the loop's per-tick clock reads.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion};
use ehas_hil::config::HilConfig;
use ehas_hil::ipc::iox::{create_node, IoxPlant, ServiceNames};
use ehas_hil::ipc::memory;
use ehas_hil::ipc::plant::FrameAccess;
use ehas_hil::ipc::{CommandSource, FeedbackSink};
use ehas_hil::rt::clock::{monotonic_ns, thread_cpu_ns, thread_usage};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::wire::{CommandFrame, FeedbackFrame};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

fn cfg(prefix: &str) -> HilConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
    let sets = [format!("ipc.service_prefix=\"{prefix}\"")];
    match HilConfig::load(&path, &sets) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    }
}

fn name(s: &str) -> ServiceName {
    match ServiceName::new(s) {
        Ok(n) => n,
        Err(e) => panic!("{s}: {e:?}"),
    }
}

/// The controller's ends, opened on the plant's services from a node of their own.
struct Controller {
    cmd: Publisher<ipc::Service, CommandFrame, ()>,
    fb: Subscriber<ipc::Service, FeedbackFrame, ()>,
    ready: Listener<ipc::Service>,
    frame: CommandFrame,
    _node: Node<ipc::Service>,
}

impl Controller {
    fn open(cfg: &HilConfig) -> Controller {
        let node = create_node(cfg, "bench-controller").expect("controller node");
        let names = ServiceNames::new(&cfg.server.ipc.service_prefix);
        let cmd_svc = node
            .service_builder(&name(&names.command))
            .publish_subscribe::<CommandFrame>()
            .open()
            .expect("command service");
        let fb_svc = node
            .service_builder(&name(&names.feedback))
            .publish_subscribe::<FeedbackFrame>()
            .open()
            .expect("feedback service");
        let ev = node
            .service_builder(&name(&names.feedback_ready))
            .event()
            .open()
            .expect("feedback-ready event");
        let mut frame = CommandFrame::default();
        frame.header.count = 1;
        frame.entries[0].current_ma = 2.0;
        Controller {
            cmd: cmd_svc.publisher_builder().create().expect("publisher"),
            fb: fb_svc.subscriber_builder().create().expect("subscriber"),
            ready: ev.listener_builder().create().expect("listener"),
            frame,
            _node: node,
        }
    }

    fn send(&mut self) {
        self.frame.header.sequence += 1;
        self.frame.header.send_time_ns = monotonic_ns();
        self.cmd.send_copy(self.frame).expect("send command");
    }

    /// Takes the notification and the newest feedback; its tick.
    fn take(&self) -> u64 {
        self.ready.try_wait(|_| {}).expect("try_wait");
        let mut tick = 0;
        while let Some(s) = self.fb.receive().expect("receive") {
            tick = s.payload().header.tick;
        }
        tick
    }
}

/// One tick on the plant side: receive, step, stamp, publish (and notify).
#[inline]
fn plant_tick<Io: CommandSource + FeedbackSink>(io: &mut Io, engine: &mut Engine) {
    let (cmd, _) = io.take_newest().expect("take");
    engine.tick(cmd.as_ref(), false);
    engine.stamp_publish_time(monotonic_ns());
    io.publish(&engine.outcome().feedback).expect("publish");
}

fn tick(c: &mut Criterion) {
    let prefix = format!("bench/tick-path-{}", std::process::id());
    let cfg = cfg(&prefix);
    let mut g = c.benchmark_group("tick");

    let mut engine = Engine::new(&cfg, PlantMode::Simplified);
    let (mut src, mut sink, mut mem) = memory::channel(4);
    let mut frame = CommandFrame::default();
    frame.header.count = 1;
    frame.entries[0].current_ma = 2.0;
    g.bench_function("in_memory", |b| {
        b.iter(|| {
            frame.header.sequence += 1;
            frame.header.send_time_ns = monotonic_ns();
            let _ = mem.commands.push(frame);
            let mut io = Both(&mut src, &mut sink);
            plant_tick(&mut io, &mut engine);
            let mut last = 0;
            while let Some(f) = mem.feedback.pop() {
                last = f.header.tick;
            }
            black_box(last)
        })
    });

    for path in [FrameAccess::Copy, FrameAccess::Whole, FrameAccess::InUse] {
        // a plant and a controller of their own per variant: a whole-frame publish makes
        // every later in-use one on the same port write all entries
        let cfg = self::cfg(&format!("{prefix}-{}", path.as_str()));
        let mut plant = IoxPlant::create(&cfg, false).expect("plant ports");
        plant.set_frame_access(path);
        let mut ctl = Controller::open(&cfg);
        let mut engine = Engine::new(&cfg, PlantMode::Simplified);
        g.bench_function(format!("iceoryx2_{}", path.as_str()), |b| {
            b.iter(|| {
                ctl.send();
                plant_tick(&mut plant, &mut engine);
                black_box(ctl.take())
            })
        });
        // the plant's side alone (the controller's send and take outside the timing)
        g.bench_function(format!("iceoryx2_{}_plant_side", path.as_str()), |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    ctl.send();
                    let t = std::time::Instant::now();
                    plant_tick(&mut plant, &mut engine);
                    total += t.elapsed();
                    black_box(ctl.take());
                }
                total
            })
        });
    }
    g.finish();
}

/// A command source and a feedback sink as one `Io`.
struct Both<'a>(
    &'a mut memory::MemoryCommandSource,
    &'a mut memory::MemoryFeedbackSink,
);

impl CommandSource for Both<'_> {
    fn take_newest(&mut self) -> Result<(Option<CommandFrame>, u32), ehas_hil::ipc::IpcError> {
        self.0.take_newest()
    }
}

impl FeedbackSink for Both<'_> {
    fn publish(&mut self, f: &FeedbackFrame) -> Result<(), ehas_hil::ipc::IpcError> {
        self.1.publish(f)
    }
    fn publish_shadow(
        &mut self,
        s: &ehas_hil::wire::ShadowFrame,
    ) -> Result<(), ehas_hil::ipc::IpcError> {
        self.1.publish_shadow(s)
    }
}

/// The ports of the `parts` group: a private service of the feedback type with one
/// publisher and one subscriber, and an event with one notifier (the listener is apart, as
/// one bench drops it).
struct Parts {
    publisher: Publisher<ipc::Service, FeedbackFrame, ()>,
    sub: Subscriber<ipc::Service, FeedbackFrame, ()>,
    notifier: Notifier<ipc::Service>,
    _event: event::PortFactory<ipc::Service>,
    _service: publish_subscribe::PortFactory<ipc::Service, FeedbackFrame, ()>,
    _node: Node<ipc::Service>,
}

impl Parts {
    /// Opens the service and the event under `prefix`, and the event's listener.
    fn open(prefix: &str) -> (Parts, Listener<ipc::Service>) {
        let node = create_node(&cfg(prefix), "bench-parts").expect("node");
        let svc = node
            .service_builder(&name(&format!("{prefix}/feedback")))
            .publish_subscribe::<FeedbackFrame>()
            .max_publishers(1)
            .subscriber_max_buffer_size(64)
            .enable_safe_overflow(true)
            .create()
            .expect("service");
        let publisher = svc.publisher_builder().create().expect("publisher");
        let sub = svc
            .subscriber_builder()
            .buffer_size(64)
            .create()
            .expect("subscriber");
        let ev = node
            .service_builder(&name(&format!("{prefix}/ready")))
            .event()
            .create()
            .expect("event");
        let notifier = ev.notifier_builder().create().expect("notifier");
        let listener = ev.listener_builder().create().expect("listener");
        let parts = Parts {
            publisher,
            sub,
            notifier,
            _event: ev,
            _service: svc,
            _node: node,
        };
        (parts, listener)
    }

    /// Takes every sample waiting, so that each publish finds the subscriber's buffer empty.
    fn drain(&self) {
        while let Ok(Some(_)) = self.sub.receive() {}
    }

    /// The time of `iters` calls of `publish`, each on the frame with the next tick, the
    /// subscriber drained after each outside the timing.
    fn time_publishes(
        &self,
        iters: u64,
        frame: &mut FeedbackFrame,
        mut publish: impl FnMut(&Publisher<ipc::Service, FeedbackFrame, ()>, &FeedbackFrame),
    ) -> Duration {
        let mut total = Duration::ZERO;
        for i in 0..iters {
            frame.header.tick = i;
            let t = Instant::now();
            publish(&self.publisher, frame);
            total += t.elapsed();
            self.drain();
        }
        total
    }
}

type Group<'a> = BenchmarkGroup<'a, WallTime>;

fn parts(c: &mut Criterion) {
    let prefix = format!("bench/tick-parts-{}", std::process::id());
    let (ports, listener) = Parts::open(&prefix);
    let mut g = c.benchmark_group("parts");
    publishes(&mut g, &ports);
    g.bench_function("receive_empty", |b| {
        b.iter(|| black_box(ports.sub.receive().expect("receive").is_some()))
    });
    notifies(&mut g, &ports.notifier, listener);
    g.bench_function("getrusage_thread", |b| b.iter(thread_usage));
    g.bench_function("thread_cpu_clock", |b| b.iter(thread_cpu_ns));
    g.bench_function("monotonic_clock", |b| b.iter(monotonic_ns));
    g.finish();
}

/// The three ways to publish a feedback frame with one entry in use: `send_copy`, loan +
/// write + send, and loan + write the header and the one entry in place + send.
fn publishes(g: &mut Group, ports: &Parts) {
    let mut frame = FeedbackFrame::default();
    frame.header.count = 1;
    g.bench_function("send_copy", |b| {
        b.iter_custom(|iters| {
            ports.time_publishes(iters, &mut frame, |p, f| {
                p.send_copy(black_box(*f)).expect("send");
            })
        })
    });
    g.bench_function("loan_write_send", |b| {
        b.iter_custom(|iters| {
            ports.time_publishes(iters, &mut frame, |p, f| {
                let s = p.loan_uninit().expect("loan");
                s.write_payload(black_box(*f)).send().expect("send");
            })
        })
    });
    // the header and the one entry in use written, the rest of the chunk left as it is
    g.bench_function("loan_write_prefix_send", |b| {
        b.iter_custom(|iters| {
            ports.time_publishes(iters, &mut frame, |p, f| {
                let mut s = p.loan_uninit().expect("loan");
                let ptr = s.payload_mut().as_mut_ptr();
                // SAFETY: in-bounds field writes through a raw pointer to the loaned payload
                unsafe {
                    std::ptr::addr_of_mut!((*ptr).header).write(black_box(f.header));
                    std::ptr::addr_of_mut!((*ptr).entries[0]).write(f.entries[0]);
                }
                // SAFETY: a bench of the cost only; the subscriber never reads the payload
                unsafe { s.assume_init() }.send().expect("send");
            })
        })
    });
}

/// A notify that finds the listener waiting (the syscall) or already notified, the
/// listener's wait on nothing, then a notify with the listener gone.
fn notifies(g: &mut Group, notifier: &Notifier<ipc::Service>, listener: Listener<ipc::Service>) {
    g.bench_function("notify_listener_waiting", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t = Instant::now();
                notifier.notify().expect("notify");
                total += t.elapsed();
                listener.try_wait(|_| {}).expect("try_wait");
            }
            total
        })
    });
    g.bench_function("notify_listener_already_notified", |b| {
        notifier.notify().expect("notify");
        b.iter(|| notifier.notify().expect("notify"))
    });
    g.bench_function("listener_try_wait_all", |b| {
        b.iter(|| listener.try_wait(|_| {}).expect("try_wait"))
    });
    drop(listener);
    g.bench_function("notify_no_listener", |b| {
        b.iter(|| notifier.notify().expect("notify"))
    });
}

criterion_group!(benches, tick, parts);
criterion_main!(benches);
