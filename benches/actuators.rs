//! Plant benchmarks: one tick of a plant of N gt-fuel actuators, sensors and faults included.
//!
//! * `actuators_simplified/N`, N = 1, 8, 64: one [`Engine::tick`] of N simplified actuators
//!   with a [`CommandFrame`] whose N entries are all valid (5 mA, no load), each actuator with
//!   its own fault schedule active from tick 0: LVDT noise (a sensor fault, 20 um) and an
//!   internal leak of 5e-12 m^3/(s Pa) (a plant fault; with `simulation.simplified_leakage`
//!   the simplified model then solves its leaky pressures, its costlier path). N = 64 is the
//!   wire's `MAX_ACTUATORS`.
//! * `actuators_simplified/1000`: a plant of 1000 does not fit the wire, so this is 1000
//!   [`Actuator::tick`] calls in a row (the per-actuator work the engine does: validation,
//!   watchdog, model, validity check, fault injector, feedback entry), each with its own valid
//!   entry and the same faults, **without** the engine's frame handling (sample check, outcome
//!   and header).
//! * `actuators_healthy/N`, N = 1, 64 (`Engine::tick`) and 1000 (`Actuator::tick`): the same
//!   without faults, for comparison (the direct figures below also break 1000 down by fault).
//! * `actuators_reference/N`, N = 1, 8, 64: one `Engine::tick` of N stiff reference-mode
//!   actuators (100 RK4 substeps of 10 us each per 1 ms tick), same commands and faults.
//!
//! * `many_simplified/*/1000` (issue 13, point 4), in the same run: 1000 scalar
//!   `SimplifiedModel::step` calls against one `SimplifiedBank` step of 1000 lanes (inputs and
//!   faults set per lane, with and without assembling every lane's `PlantOutputs`), and 1000
//!   `Actuator::tick` calls against the same actuators in three stages around one bank step
//!   (the engine's per-actuator work with the bank), no faults; `models_bank` runs the bank's
//!   AVX build where the CPU has AVX, `models_bank_sse2` its baseline build. Before timing, the bank is run
//!   beside the scalar models and must give the same bits in this optimised build.
//! * `engine_banked/{unbanked,banked}/64`: one `Engine::tick` of 64 simplified actuators with
//!   both faults, every actuator stepped alone against the engine's bank.
//!
//! Criterion's throughput is in actuators, so its "elem/s" is actuator-ticks per second.
//! Every iteration is one tick of the whole plant in steady extension: the plant starts at
//! 5 mm and is replaced by a fresh copy every 300 ticks (outside the timing) so no piston
//! reaches its 50 mm stop (a dead-headed actuator is cheaper). Before timing, one such segment
//! is run and checked (every entry applied, both faults active, pistons moving, no stop, no
//! invalid model) so the benchmark measures what it says.
//!
//! After the criterion figures it prints, measured directly (the median over segments of 300
//! ticks): ns per tick and per actuator for each N, whether 1000 simplified actuators fit the
//! goal (<= 50 us a tick, <= 50 ns each), and how many reference actuators fit in the 50 %
//! step budget of the 1 ms tick ([`STEP_BUDGET_FRACTION`]).
//!
//! Run: `cargo bench --bench actuators` (figures in docs/realtime.md "Plant benchmarks").

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use ehas_hil::config::{ActuatorConfig, HilConfig};
use ehas_hil::faults::{
    FaultEvent, FaultKind, FaultSchedule, PlantFault, SensorFault, SensorTarget,
};
use ehas_hil::model::bank::SimplifiedBank;
use ehas_hil::model::{
    InitialState, Plant, PlantFaults, PlantInputs, PlantOutputs, SimplifiedModel,
};
use ehas_hil::rt::actuator::{Actuator, EntryInput};
use ehas_hil::rt::engine::{Engine, PlantMode, Received, STEP_BUDGET_FRACTION};
use ehas_hil::wire::{self, CommandEntry, CommandFrame, FeedbackEntry, MAX_ACTUATORS};

/// Ticks between resets: from 5 mm at about 0.1 m/s the piston stays clear of the 50 mm stop.
const SEGMENT: u64 = 300;
/// The actuators' start position, m.
const START_M: f64 = 0.005;
/// The commanded current, mA (extends).
const CURRENT_MA: f64 = 5.0;
/// The plant fault: internal leakage, m^3/(s Pa) (hil-config/faults/internal-leak.toml's).
const LEAK_M3_S_PA: f64 = 5e-12;
/// The sensor fault: LVDT noise, standard deviation, m.
const LVDT_NOISE_M: f64 = 2e-5;

fn gt_fuel() -> HilConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hil-config/gt-fuel.toml");
    match HilConfig::load(&path, &[]) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    }
}

/// The two fault kinds every actuator carries, from tick 0 to the end of the run.
fn fault_events() -> [FaultEvent; 2] {
    [sensor_fault(), plant_fault()]
}

/// The sensor fault: LVDT noise.
fn sensor_fault() -> FaultEvent {
    FaultEvent::new(
        FaultKind::Sensor(SensorTarget::Lvdt, SensorFault::Noise),
        0,
        LVDT_NOISE_M,
    )
}

/// The plant fault: internal leakage.
fn plant_fault() -> FaultEvent {
    FaultEvent::new(
        FaultKind::Plant(PlantFault::InternalLeakage),
        0,
        LEAK_M3_S_PA,
    )
}

/// The bits of `events` in a feedback entry's `fault_mask`.
fn fault_bits(events: &[FaultEvent]) -> u64 {
    events.iter().fold(0, |m, e| m | e.kind.bit())
}

/// A plant of `n` (<= 64) copies of gt-fuel's actuator starting at 5 mm, and a schedule
/// giving each of them both faults (by name).
fn plant(n: usize) -> (HilConfig, FaultSchedule) {
    let mut cfg = match gt_fuel().replicated(n) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    };
    for a in &mut cfg.actuators {
        a.initial_position_m = START_M;
    }
    let mut s = FaultSchedule::empty();
    for a in &cfg.actuators {
        for ev in fault_events() {
            if let Err(e) = s.push_for(ev, Some(&a.name)) {
                panic!("{e}");
            }
        }
    }
    (cfg, s)
}

/// One valid entry: 5 mA, no load, no override.
fn entry() -> CommandEntry {
    CommandEntry {
        current_ma: CURRENT_MA,
        ..CommandEntry::default()
    }
}

/// A sample commanding the first `n` actuators.
fn frame(n: usize) -> CommandFrame {
    let mut c = CommandFrame::default();
    c.header.count = n as u32;
    for e in &mut c.entries[..n] {
        *e = entry();
    }
    c
}

/// Something stepped one plant tick at a time and restarted from a fresh copy.
trait Bench: Clone {
    /// One tick of the whole plant.
    fn tick(&mut self);
}

/// An engine and the sample it is given every tick.
#[derive(Clone)]
struct EngineBench {
    faults: bool,
    engine: Engine,
    command: Box<CommandFrame>,
}

impl EngineBench {
    /// `n` actuators in `mode`, each with both faults (`faults`) or none.
    fn new(n: usize, mode: PlantMode, faults: bool) -> Self {
        let (cfg, s) = plant(n);
        let s = if faults { s } else { FaultSchedule::empty() };
        EngineBench {
            faults,
            engine: Engine::with_faults(&cfg, mode, &s),
            command: Box::new(frame(n)),
        }
    }

    /// The same engine with every actuator stepped alone (no bank).
    fn unbanked(&self) -> Self {
        EngineBench {
            engine: self.engine.clone().unbanked(),
            ..self.clone()
        }
    }

    /// Runs one segment and checks it: every entry applied, both faults active on every
    /// actuator (none without faults), every piston extending, none at a stop, no model
    /// invalid.
    fn check(&self) {
        let mut b = self.clone();
        let n = b.engine.actuator_count();
        let mut last = vec![START_M; n];
        for k in 0..SEGMENT {
            let out = b.engine.tick(Some(&b.command), false);
            assert_eq!(out.received, Received::Applied, "tick {k}");
            for (i, (a, fb)) in out.actuators.iter().zip(out.feedback.active()).enumerate() {
                assert_eq!(a.received, Received::Applied, "tick {k} actuator {i}");
                let mask = if b.faults {
                    fault_bits(&fault_events())
                } else {
                    0
                };
                assert_eq!(fb.fault_mask, mask, "tick {k} actuator {i}");
                let bad = wire::FB_AT_EXTEND_STOP
                    | wire::FB_AT_RETRACT_STOP
                    | wire::FB_MODEL_INVALID
                    | wire::FB_COMMAND_REJECTED
                    | wire::FB_STALE_COMMAND;
                assert_eq!(
                    fb.status & bad,
                    0,
                    "tick {k} actuator {i}: {:#x}",
                    fb.status
                );
                assert_eq!(fb.status & wire::FB_FAULT_ACTIVE != 0, b.faults);
                if k > 20 {
                    assert!(
                        a.truth.position_m > last[i],
                        "tick {k} actuator {i} not moving"
                    );
                }
                last[i] = a.truth.position_m;
            }
        }
        assert!(last.iter().all(|&x| x > START_M + 0.005), "{last:?}");
    }
}

impl Bench for EngineBench {
    #[inline]
    fn tick(&mut self) {
        black_box(self.engine.tick(Some(black_box(&self.command)), false));
    }
}

/// `n` actuators stepped one after the other, as the engine does, without the frame.
#[derive(Clone)]
struct ActuatorBench {
    actuators: Vec<Actuator>,
    faults: Vec<FaultEvent>,
    entries: Vec<CommandEntry>,
    feedback: Vec<FeedbackEntry>,
    tick: u64,
}

impl ActuatorBench {
    /// `n` actuators, each with the fault `events` (its own noise seed).
    fn new(n: usize, events: &[FaultEvent]) -> Self {
        let cfg = gt_fuel();
        let a = ActuatorConfig {
            initial_position_m: START_M,
            ..cfg.first().clone()
        };
        let actuators = (0..n)
            .map(|i| {
                // the seed per actuator as FaultSchedule::for_actuator gives it
                let s = match FaultSchedule::new(i as u64, events.to_vec()) {
                    Ok(s) => s,
                    Err(e) => panic!("{e}"),
                };
                Actuator::new(&a, &cfg.server, PlantMode::Simplified, &s)
            })
            .collect();
        ActuatorBench {
            actuators,
            faults: events.to_vec(),
            entries: vec![entry(); n],
            feedback: vec![FeedbackEntry::default(); n],
            tick: 0,
        }
    }

    /// As [`EngineBench::check`].
    fn check(&self) {
        let mut b = self.clone();
        let mut last = vec![START_M; b.actuators.len()];
        for k in 0..SEGMENT {
            for (i, ((a, e), fb)) in b
                .actuators
                .iter_mut()
                .zip(&b.entries)
                .zip(&mut b.feedback)
                .enumerate()
            {
                let step = a.tick(k, EntryInput::Entry(e), fb, None);
                assert_eq!(
                    step.received,
                    Some(Received::Applied),
                    "tick {k} actuator {i}"
                );
                assert_eq!(
                    fb.fault_mask,
                    fault_bits(&b.faults),
                    "tick {k} actuator {i}"
                );
                let bad =
                    wire::FB_AT_EXTEND_STOP | wire::FB_AT_RETRACT_STOP | wire::FB_MODEL_INVALID;
                assert_eq!(
                    fb.status & bad,
                    0,
                    "tick {k} actuator {i}: {:#x}",
                    fb.status
                );
                if k > 20 {
                    assert!(
                        step.truth.position_m > last[i],
                        "tick {k} actuator {i} not moving"
                    );
                }
                last[i] = step.truth.position_m;
            }
        }
        assert!(last.iter().all(|&x| x > START_M + 0.005), "{last:?}");
    }
}

impl Bench for ActuatorBench {
    #[inline]
    fn tick(&mut self) {
        let t = self.tick;
        for ((a, e), fb) in self
            .actuators
            .iter_mut()
            .zip(&self.entries)
            .zip(&mut self.feedback)
        {
            black_box(a.tick(t, EntryInput::Entry(black_box(e)), fb, None));
        }
        self.tick += 1;
    }
}

/// Times `iters` plant ticks of copies of `fresh`, a new copy every [`SEGMENT`] ticks (the
/// copy is made and dropped outside the timing).
fn timed<B: Bench>(fresh: &B, iters: u64) -> Duration {
    let mut total = Duration::ZERO;
    let mut done = 0;
    while done < iters {
        let k = SEGMENT.min(iters - done);
        let mut b = fresh.clone();
        let t0 = Instant::now();
        for _ in 0..k {
            b.tick();
        }
        total += t0.elapsed();
        done += k;
        drop(b);
    }
    total
}

/// The median over `segments` segments of [`SEGMENT`] ticks of ns per plant tick.
fn median_tick_ns<B: Bench>(fresh: &B, segments: usize) -> f64 {
    let mut v: Vec<f64> = (0..segments)
        .map(|_| timed(fresh, SEGMENT).as_nanos() as f64 / SEGMENT as f64)
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `n` gt-fuel models at 5 mm with the inputs of [`entry`] and, with `leak`, the internal
/// leak of [`plant_fault`] (the leakage-corrected solve), for the model-only benchmarks.
fn model_set(n: usize, leak: bool) -> (Vec<ehas_hil::model::Params>, PlantInputs, PlantFaults) {
    let cfg = gt_fuel();
    let p = cfg.first().params.clone();
    let inputs = PlantInputs {
        current_ma: CURRENT_MA,
        ..PlantInputs::at_rest(&p)
    };
    let faults = PlantFaults {
        extra_leak_internal_m3_s_pa: if leak { LEAK_M3_S_PA } else { 0.0 },
        ..PlantFaults::default()
    };
    (vec![p; n], inputs, faults)
}

/// `n` scalar simplified models stepped one after the other (models only: no engine work).
#[derive(Clone)]
struct ScalarModels {
    models: Vec<SimplifiedModel>,
    inputs: PlantInputs,
    faults: PlantFaults,
    dt: f64,
}

impl ScalarModels {
    fn new(n: usize, leak: bool) -> Self {
        let (params, inputs, faults) = model_set(n, leak);
        let models = params
            .iter()
            .map(|p| {
                let mut m = SimplifiedModel::new(p);
                m.reset(&InitialState::at(START_M), &PlantInputs::at_rest(p));
                m
            })
            .collect();
        ScalarModels {
            models,
            inputs,
            faults,
            dt: params[0].tick_s,
        }
    }
}

impl Bench for ScalarModels {
    #[inline]
    fn tick(&mut self) {
        for m in &mut self.models {
            m.set_faults(black_box(&self.faults));
            black_box(m.step(black_box(&self.inputs), self.dt));
        }
    }
}

/// What a tick of [`BankModels`] does (the inputs and faults are set once at construction
/// too, so a tick that sets neither steps with them).
#[derive(Clone, Copy, PartialEq)]
enum BankWork {
    /// Every lane's inputs and faults set, then the step.
    Everything,
    /// Every lane's inputs set, then the step; the faults held (as the engine while an
    /// actuator's faults do not change).
    FaultsHeld,
    /// The step alone.
    StepOnly,
    /// Every lane's inputs set, no step.
    InputsOnly,
    /// Every lane's faults set, no step.
    FaultsOnly,
}

impl BankWork {
    fn sets_inputs(self) -> bool {
        matches!(self, Self::Everything | Self::FaultsHeld | Self::InputsOnly)
    }
    fn sets_faults(self) -> bool {
        matches!(self, Self::Everything | Self::FaultsOnly)
    }
    fn steps(self) -> bool {
        matches!(self, Self::Everything | Self::FaultsHeld | Self::StepOnly)
    }
}

/// The same models in one [`SimplifiedBank`]: every lane's inputs and faults set, the bank
/// stepped and (with `outputs`) every lane's outputs assembled, as the engine does.
#[derive(Clone)]
struct BankModels {
    bank: SimplifiedBank,
    inputs: PlantInputs,
    faults: PlantFaults,
    outputs: Option<Vec<PlantOutputs>>,
    /// What a tick does besides assembling the outputs.
    work: BankWork,
    dt: f64,
}

impl BankModels {
    fn new(n: usize, leak: bool, outputs: bool) -> Self {
        let (params, inputs, faults) = model_set(n, leak);
        let mut bank = match SimplifiedBank::new(&params) {
            Ok(b) => b,
            Err((i, e)) => panic!("lane {i}: {e}"),
        };
        for (i, p) in params.iter().enumerate() {
            bank.reset(i, &InitialState::at(START_M), &PlantInputs::at_rest(p));
            bank.set_inputs(i, &inputs);
            bank.set_faults(i, &faults);
        }
        BankModels {
            bank,
            inputs,
            faults,
            outputs: outputs.then(|| vec![PlantOutputs::default(); n]),
            work: BankWork::Everything,
            dt: params[0].tick_s,
        }
    }

    /// Runs a segment beside the scalar models and checks every lane's outputs bit for bit
    /// (in this optimised, vectorised build), and that the pistons move clear of the stops.
    fn check(&self, scalar: &ScalarModels) {
        let (mut b, mut s) = (self.clone(), scalar.clone());
        for k in 0..SEGMENT {
            b.tick();
            s.tick();
            for (i, m) in s.models.iter().enumerate() {
                let (got, want) = (b.bank.outputs(i), m.outputs());
                assert!(
                    format!("{got:?}") == format!("{want:?}")
                        && got.position_m.to_bits() == want.position_m.to_bits()
                        && got.p_head_pa.to_bits() == want.p_head_pa.to_bits(),
                    "tick {k} lane {i}: bank {got:?} scalar {want:?}"
                );
                assert!(!want.at_extend_stop && !want.at_retract_stop);
            }
        }
        assert!((0..b.bank.len()).all(|i| b.bank.outputs(i).position_m > START_M + 0.005));
    }
}

impl Bench for BankModels {
    #[inline]
    fn tick(&mut self) {
        let w = self.work;
        if w.sets_inputs() {
            for i in 0..self.bank.len() {
                self.bank.set_inputs(i, black_box(&self.inputs));
            }
        }
        if w.sets_faults() {
            for i in 0..self.bank.len() {
                self.bank.set_faults(i, black_box(&self.faults));
            }
        }
        if w.steps() {
            self.bank.step(self.dt);
        }
        match self.outputs.as_mut() {
            Some(out) => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = self.bank.outputs(i);
                }
                black_box(out);
            }
            None => {
                black_box(&self.bank);
            }
        }
    }
}

/// [`ActuatorBench`]'s actuators with their models in one bank: each actuator's command,
/// watchdog and faults ([`Actuator::begin_tick`]), the bank's step, each one's validity check
/// and feedback ([`Actuator::finish_tick`]): the engine's per-actuator work with the bank.
#[derive(Clone)]
struct BankedActuators {
    inner: ActuatorBench,
    bank: SimplifiedBank,
    /// Each lane's `Actuator::faults_version` when it last took its faults (as the engine).
    faults_taken: Vec<u64>,
    dt: f64,
}

impl BankedActuators {
    fn new(n: usize, events: &[FaultEvent]) -> Self {
        let inner = ActuatorBench::new(n, events);
        let p = gt_fuel().first().params.clone();
        let mut bank = match SimplifiedBank::new(&vec![p.clone(); n]) {
            Ok(b) => b,
            Err((i, e)) => panic!("lane {i}: {e}"),
        };
        for i in 0..n {
            bank.reset(i, &InitialState::at(START_M), &PlantInputs::at_rest(&p));
        }
        BankedActuators {
            inner,
            bank,
            faults_taken: vec![u64::MAX; n],
            dt: p.tick_s,
        }
    }

    /// Runs a segment beside [`ActuatorBench`] and checks every feedback entry is the same.
    fn check(&self) {
        let (mut b, mut s) = (self.clone(), self.inner.clone());
        for k in 0..SEGMENT {
            b.tick();
            s.tick();
            for (i, (x, y)) in b.inner.feedback.iter().zip(&s.feedback).enumerate() {
                assert_eq!(x, y, "tick {k} actuator {i}");
            }
        }
    }
}

impl Bench for BankedActuators {
    #[inline]
    fn tick(&mut self) {
        let b = &mut self.inner;
        let t = b.tick;
        for (i, (a, e)) in b.actuators.iter_mut().zip(&b.entries).enumerate() {
            a.begin_tick(t, EntryInput::Entry(black_box(e)));
            let (inputs, faults) = a.pending();
            self.bank.set_inputs(i, inputs);
            if self.faults_taken[i] != a.faults_version() {
                self.bank.set_faults(i, faults);
                self.faults_taken[i] = a.faults_version();
            }
        }
        self.bank.step(self.dt);
        for (i, (a, fb)) in b.actuators.iter_mut().zip(&mut b.feedback).enumerate() {
            a.accept_plant_outputs(t, self.bank.outputs(i));
            black_box(a.finish_tick(t, fb, None));
        }
        b.tick += 1;
    }
}

/// Issue 13, point 4: 1000 simplified actuators, scalar and in one bank, in the same run.
fn bench_many(c: &mut Criterion) {
    let m = Many::new();
    m.criterion_groups(c);
    m.print_direct();
}

/// The benches of [`bench_many`], each checked (bits, feedback) before timing.
struct Many {
    scalar: ScalarModels,
    bank: BankModels,
    bank_out: BankModels,
    bank_sse2: BankModels,
    bank_columns: BankModels,
    bank_held: BankModels,
    columns_held: BankModels,
    /// The bank's parts alone: inputs set, faults set, the step.
    parts: [(&'static str, BankModels); 3],
    scalar_leak: ScalarModels,
    bank_leak: BankModels,
    actuators: ActuatorBench,
    banked: BankedActuators,
    faulted: ActuatorBench,
    banked_faulted: BankedActuators,
    engine: EngineBench,
    engine_alone: EngineBench,
}

impl Many {
    fn new() -> Self {
        let scalar = ScalarModels::new(MANY, false);
        let bank = BankModels::new(MANY, false, false);
        assert!(bank.bank.uses_shared_constants() && bank.bank.constant_runs() == 1);
        let with = |b: &BankModels, work| BankModels { work, ..b.clone() };
        let mut bank_sse2 = bank.clone();
        bank_sse2.bank.set_avx(false);
        let mut bank_columns = bank.clone();
        bank_columns.bank.set_shared_constants(false);
        let engine = EngineBench::new(MAX_ACTUATORS, PlantMode::Simplified, true);
        let m = Many {
            bank_out: BankModels::new(MANY, false, true),
            bank_held: with(&bank, BankWork::FaultsHeld),
            columns_held: with(&bank_columns, BankWork::FaultsHeld),
            parts: [
                ("  inputs set, alone", with(&bank, BankWork::InputsOnly)),
                ("  faults set, alone", with(&bank, BankWork::FaultsOnly)),
                ("  step alone", with(&bank, BankWork::StepOnly)),
            ],
            scalar_leak: ScalarModels::new(MANY, true),
            bank_leak: BankModels::new(MANY, true, true),
            actuators: ActuatorBench::new(MANY, &[]),
            banked: BankedActuators::new(MANY, &[]),
            faulted: ActuatorBench::new(MANY, &fault_events()),
            banked_faulted: BankedActuators::new(MANY, &fault_events()),
            engine_alone: engine.unbanked(),
            engine,
            scalar,
            bank,
            bank_sse2,
            bank_columns,
        };
        m.check();
        m
    }

    /// Every bench's bits or feedback against its scalar or unbanked counterpart.
    fn check(&self) {
        for b in [
            &self.bank,
            &self.bank_sse2,
            &self.bank_columns,
            &self.bank_held,
            &self.columns_held,
            &self.parts[2].1,
            &self.bank_out,
        ] {
            b.check(&self.scalar);
        }
        self.bank_leak.check(&self.scalar_leak);
        self.banked.check();
        self.banked_faulted.check();
        self.engine.check();
        self.engine_alone.check();
        assert_eq!(self.engine.engine.banked_actuators(), MAX_ACTUATORS);
        assert_eq!(self.engine_alone.engine.banked_actuators(), 0);
    }

    /// The criterion groups `many_simplified` and `engine_banked`.
    fn criterion_groups(&self, c: &mut Criterion) {
        fn add<B: Bench>(g: &mut criterion::BenchmarkGroup<'_, WallTime>, id: BenchmarkId, b: &B) {
            g.bench_with_input(id, b, |bn, b| bn.iter_custom(|iters| timed(b, iters)));
        }
        let mut g = c.benchmark_group("many_simplified");
        g.throughput(Throughput::Elements(MANY as u64));
        let id = |name: &str| BenchmarkId::new(name, MANY);
        add(&mut g, id("models_scalar"), &self.scalar);
        add(&mut g, id("models_bank"), &self.bank);
        add(&mut g, id("models_bank_faults_held"), &self.bank_held);
        add(&mut g, id("models_bank_columns"), &self.bank_columns);
        add(&mut g, id("models_bank_sse2"), &self.bank_sse2);
        add(&mut g, id("models_bank_with_outputs"), &self.bank_out);
        add(&mut g, id("actuator_ticks_scalar"), &self.actuators);
        add(&mut g, id("actuator_ticks_bank"), &self.banked);
        g.finish();
        let mut g = c.benchmark_group("engine_banked");
        g.throughput(Throughput::Elements(MAX_ACTUATORS as u64));
        let id = |name: &str| BenchmarkId::new(name, MAX_ACTUATORS);
        add(&mut g, id("unbanked"), &self.engine_alone);
        add(&mut g, id("banked"), &self.engine);
        g.finish();
    }

    /// The bench's own medians over segments of [`SEGMENT`] ticks, one line each.
    fn print_direct(&self) {
        println!("{MANY} simplified actuators, 5 mA, median of segments of {SEGMENT} ticks (goal <= 20 us a tick):");
        fn row<B: Bench>(what: &str, b: &B) {
            let t = median_tick_ns(b, 40);
            let each = t / MANY as f64;
            println!("  {what:<48} {t:>9.0} ns per tick, {each:>5.1} ns per actuator");
        }
        row("models, scalar", &self.scalar);
        let avx = if self.bank.bank.uses_avx() {
            "AVX"
        } else {
            "SSE2"
        };
        row(&format!("models, bank ({avx})"), &self.bank);
        row(
            "models, bank, faults set once (as the engine)",
            &self.bank_held,
        );
        row("models, bank, constants per lane", &self.bank_columns);
        row(
            "models, bank, constants per lane, faults set once",
            &self.columns_held,
        );
        for (what, b) in &self.parts {
            row(what, b);
        }
        row("models, bank (SSE2)", &self.bank_sse2);
        row("models, bank + outputs", &self.bank_out);
        row("models, scalar, internal leak", &self.scalar_leak);
        row("models, bank + outputs, internal leak", &self.bank_leak);
        row("Actuator ticks, scalar", &self.actuators);
        row("Actuator ticks, bank", &self.banked);
        row("Actuator ticks, scalar, LVDT noise + leak", &self.faulted);
        row(
            "Actuator ticks, bank, LVDT noise + leak",
            &self.banked_faulted,
        );
        for (b, what) in [(&self.engine_alone, "unbanked"), (&self.engine, "banked")] {
            let t = median_tick_ns(b, 200);
            println!(
                "  Engine::tick, {MAX_ACTUATORS} actuators, LVDT noise + leak, {what:<8}: {:>9.0} ns per tick, {:>5.1} ns per actuator",
                t,
                t / MAX_ACTUATORS as f64
            );
        }
    }
}

const ENGINE_N: [usize; 3] = [1, 8, MAX_ACTUATORS];
const HEALTHY_N: [usize; 2] = [1, MAX_ACTUATORS];
const MANY: usize = 1000;

/// The plants [`bench`] times, each checked once before timing.
struct Plants {
    simplified: Vec<EngineBench>,
    healthy_engines: Vec<EngineBench>,
    reference: Vec<EngineBench>,
    many: ActuatorBench,
    healthy: ActuatorBench,
    sensor_only: ActuatorBench,
    plant_only: ActuatorBench,
}

impl Plants {
    fn new() -> Self {
        let engines = |ns: &[usize], mode, faults| -> Vec<EngineBench> {
            ns.iter()
                .map(|&n| EngineBench::new(n, mode, faults))
                .collect()
        };
        let p = Plants {
            simplified: engines(&ENGINE_N, PlantMode::Simplified, true),
            healthy_engines: engines(&HEALTHY_N, PlantMode::Simplified, false),
            reference: engines(&ENGINE_N, PlantMode::Reference, true),
            many: ActuatorBench::new(MANY, &fault_events()),
            healthy: ActuatorBench::new(MANY, &[]),
            sensor_only: ActuatorBench::new(MANY, &[sensor_fault()]),
            plant_only: ActuatorBench::new(MANY, &[plant_fault()]),
        };
        let engines = p.simplified.iter().chain(&p.reference);
        for b in engines.chain(&p.healthy_engines) {
            b.check();
        }
        for b in [&p.many, &p.healthy, &p.sensor_only, &p.plant_only] {
            b.check();
        }
        p
    }
}

/// One criterion group: an `Engine::tick` per N of `engines`, then (if given) the 1000
/// `Actuator::tick` calls of `many`.
fn engine_group(
    c: &mut Criterion,
    name: &str,
    engines: &[EngineBench],
    ns: &[usize],
    many: Option<&ActuatorBench>,
) {
    let mut g = c.benchmark_group(name);
    for (b, &n) in engines.iter().zip(ns) {
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), b, |bn, b| {
            bn.iter_custom(|iters| timed(b, iters))
        });
    }
    if let Some(many) = many {
        g.throughput(Throughput::Elements(MANY as u64));
        g.bench_with_input(BenchmarkId::from_parameter(MANY), many, |bn, b| {
            bn.iter_custom(|iters| timed(b, iters))
        });
    }
    g.finish();
}

fn bench(c: &mut Criterion) {
    let p = Plants::new();
    engine_group(
        c,
        "actuators_simplified",
        &p.simplified,
        &ENGINE_N,
        Some(&p.many),
    );
    engine_group(
        c,
        "actuators_healthy",
        &p.healthy_engines,
        &HEALTHY_N,
        Some(&p.healthy),
    );
    engine_group(c, "actuators_reference", &p.reference, &ENGINE_N, None);
    print_simplified(&p);
    print_reference(&p.reference);
}

/// The direct figures of the simplified plants, after criterion's.
fn print_simplified(p: &Plants) {
    println!(
        "simplified, LVDT noise + internal leak on every actuator, median of segments of {SEGMENT} ticks:"
    );
    for (b, &n) in p.simplified.iter().zip(&ENGINE_N) {
        let t = median_tick_ns(b, 200);
        println!(
            "  Engine::tick, {n:>4} actuators: {:>9.0} ns per tick, {:>5.1} ns per actuator",
            t,
            t / n as f64
        );
    }
    let t = median_tick_ns(&p.many, 40);
    let each = t / MANY as f64;
    println!(
        "  {MANY} x Actuator::tick (no frame):  {:>9.0} ns per tick, {:>5.1} ns per actuator; goal 1000 in <= 50 us (<= 50 ns each): {}",
        t,
        each,
        if t <= 50_000.0 { "met" } else { "NOT met" }
    );
    for (b, &n) in p.healthy_engines.iter().zip(&HEALTHY_N) {
        let t = median_tick_ns(b, 200);
        println!(
            "  Engine::tick, {n:>4} actuators, no faults: {:>9.0} ns per tick, {:>5.1} ns per actuator",
            t,
            t / n as f64
        );
    }
    for (b, what) in [
        (&p.healthy, "no faults"),
        (&p.sensor_only, "LVDT noise only"),
        (&p.plant_only, "internal leak only"),
    ] {
        let t = median_tick_ns(b, 40);
        println!(
            "  {MANY} x Actuator::tick, {what:<18}: {:>9.0} ns per tick, {:>5.1} ns per actuator",
            t,
            t / MANY as f64
        );
    }
}

/// The direct figures of the reference-mode plants: how many fit the step budget.
fn print_reference(reference: &[EngineBench]) {
    let cfg = gt_fuel();
    let p = &cfg.first().params;
    let tick_ns = p.tick_s * 1e9;
    let budget_ns = STEP_BUDGET_FRACTION * tick_ns;
    let substeps = (p.tick_s / p.reference_dt_s).round() as u64;
    println!(
        "reference mode ({substeps} RK4 substeps of {:e} s per tick), same faults:",
        p.reference_dt_s
    );
    for (b, &n) in reference.iter().zip(&ENGINE_N) {
        let segments = if n == MAX_ACTUATORS { 15 } else { 40 };
        let t = median_tick_ns(b, segments);
        let each = t / n as f64;
        println!(
            "  Engine::tick, {n:>4} actuators: {:>9.0} ns per tick, {:>7.0} ns per actuator; {:.0} fit in the {:.0} % step budget ({:.0} us) of the {:.0} us tick{}",
            t,
            each,
            (budget_ns / each).floor(),
            STEP_BUDGET_FRACTION * 100.0,
            budget_ns / 1e3,
            tick_ns / 1e3,
            if budget_ns / each >= MAX_ACTUATORS as f64 {
                " (a plant holds at most MAX_ACTUATORS = 64)"
            } else {
                ""
            }
        );
    }
}

criterion_group!(benches, bench_many, bench);
criterion_main!(benches);
