//! The flapper-nozzle valve's wear detector ([`ehas_hil::fdl_ehsv`]) on closed-loop data of
//! gt-fuel-ehsv in the engine: a slow pilot contamination ramp is found, and how early (the
//! `K_intas` and spool threshold at detection: before the threshold has doubled); hysteresis
//! growth is found and told apart; a healthy run raises nothing. Each case runs without and
//! with 0.02 mA rms of torque-motor noise.

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::faults::FaultSchedule;
use ehas_hil::fdl_ehsv::{ReversalDetector, ReversalSettings, ValveWear, WearDetection};
use ehas_hil::rt::engine::{Engine, PlantMode};
use ehas_hil::wire::CommandFrame;

const TICK: f64 = 1e-3;
const NOISE: [&str; 2] = ["ehsv.noise_ma_rms=0.0", "ehsv.noise_ma_rms=0.02"];

/// Closed loop (P, 2000 mA/m) on a +-3 mm triangle at 10 mm/s about the start, `seconds`
/// long, with the override `set` and `faults`; the detector and its findings.
fn run(set: &str, faults: &str, seconds: f64) -> (ReversalDetector, [Option<WearDetection>; 2]) {
    let cfg = HilConfig::load(
        Path::new("hil-config/gt-fuel-ehsv.toml"),
        &[set.to_string()],
    )
    .expect("set");
    let sched = FaultSchedule::from_toml_str("f.toml", faults, TICK).expect("faults");
    let mut e = Engine::with_faults(&cfg, PlantMode::Simplified, &sched);
    let x0 = cfg.actuators[0].initial_position_m;
    let mut det = ReversalDetector::new(ReversalSettings::default());
    let mut x = x0;
    let mut found = [None, None];
    for k in 0..(seconds / TICK) as u64 {
        let ph = (k as f64 * TICK / 1.2).fract();
        let tri = if ph < 0.5 {
            -3e-3 + 12e-3 * ph
        } else {
            9e-3 - 12e-3 * ph
        };
        let mut c = CommandFrame::default();
        c.header.count = 1;
        c.header.sequence = k + 1;
        c.entries[0].current_ma = (2000.0 * (x0 + tri - x)).clamp(-12.0, 12.0);
        let out = e.tick(Some(&c), false);
        let f = out.feedback.entries[0];
        x = f.position_m;
        if let Some(d) = det.update(&f) {
            found[d.kind as usize] = Some(d);
        }
    }
    (det, found)
}

#[test]
fn healthy_valve_raises_nothing() {
    for set in NOISE {
        let (det, found) = run(set, "seed = 1\n", 120.0);
        assert!(det.pairs() > 90, "{set}: {} reversal pairs", det.pairs());
        assert_eq!(
            found,
            [None, None],
            "{set}: baselines {:?}, last {:?}",
            det.baselines_ma(),
            det.window_ma()
        );
    }
}

#[test]
fn contamination_ramp_is_found_before_the_threshold_doubles_and_not_taken_for_hysteresis() {
    // K_intas from 0 at 10 s to 0.9 at 110 s (0.009 per s): the spool threshold
    // 0.0553/(1 - K_intas) mA doubles at K_intas 0.5 (66 s)
    let f = "seed = 1\n[[fault]]\nkind = \"pilot_contamination\"\nat_s = 10.0\nramp_s = 100.0\nmagnitude = 0.9\n";
    for set in NOISE {
        let (det, found) = run(set, f, 120.0);
        let c = found[ValveWear::Contamination as usize].expect("contamination found");
        let t = c.sample as f64 * TICK;
        let k_intas = (0.009 * (t - 10.0)).clamp(0.0, 0.9);
        println!(
            "{set}: contamination found at {t:.1} s: K_intas {k_intas:.3}, spool threshold {:.3} mA (healthy 0.055), W_e {:.4} mA vs baseline {:.4}",
            0.0553 / (1.0 - k_intas),
            c.value_ma,
            c.baseline_ma
        );
        assert!(
            k_intas > 0.1 && k_intas < 0.45,
            "{set}: found at K_intas {k_intas}"
        );
        assert!(
            found[ValveWear::Hysteresis as usize].is_none(),
            "{set}: {:?}",
            det.window_ma()
        );
    }
}

#[test]
fn hysteresis_growth_is_found_and_told_from_contamination() {
    let f = "seed = 1\n[[fault]]\nkind = \"hysteresis_growth\"\nat_s = 20.0\nmagnitude = 0.2\n";
    for set in NOISE {
        let (det, found) = run(set, f, 40.0);
        let h = found[ValveWear::Hysteresis as usize].expect("hysteresis found");
        assert!(
            h.sample as f64 * TICK > 20.0,
            "{set}: after the onset: {h:?}"
        );
        // once the window holds only faulty pairs, W_h is up by the 0.2 mA of extra play
        let grown = det.window_ma()[1] - det.baselines_ma()[1];
        assert!(
            (grown - 0.2).abs() < 0.02,
            "{set}: the play grew by {grown} mA, not 0.2"
        );
        assert!(
            found[ValveWear::Contamination as usize].is_none(),
            "{set}: {:?}",
            det.window_ma()
        );
    }
}
