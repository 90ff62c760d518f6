//! The set-up the in-process model tests share (included with `#[path]` by faults.rs,
//! simplified_bank.rs, simplified_bank_avx.rs and model_parts_golden.rs): gt-fuel's parameters, constant inputs at its
//! supply and return, and for the lane-by-lane bank tests the bank, the fault windows of each
//! lane and the output bits compared.
#![allow(dead_code)]

use std::path::Path;

use ehas_hil::config::HilConfig;
use ehas_hil::model::bank::SimplifiedBank;
use ehas_hil::model::{Params, PlantInputs, PlantOutputs};

/// The first actuator's parameters of `hil-config/gt-fuel.toml`.
pub fn gt_fuel() -> Params {
    params_of("gt-fuel.toml")
}

/// The first actuator's parameters of the shipped set `hil-config/<file>`.
pub fn params_of(file: &str) -> Params {
    config_of(file).first().params.clone()
}

/// The shipped configuration `hil-config/<file>`.
pub fn config_of(file: &str) -> HilConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config")
        .join(file);
    HilConfig::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"))
}

/// Inputs with `current_ma` and `load_n` at `p`'s supply and return pressures.
pub fn inputs(p: &Params, current_ma: f64, load_n: f64) -> PlantInputs {
    PlantInputs {
        current_ma,
        load_n,
        supply_pa: p.supply_pa,
        return_pa: p.return_pa,
        ..PlantInputs::default()
    }
}

/// Whether lane `lane`'s fault with the window `period` (ticks) is on at tick `k`: on for the
/// first half of each period, the lanes shifted by `offset` ticks each.
pub fn fault_on(lane: usize, k: u64, period: u64, offset: u64) -> bool {
    (k + offset * lane as u64) % period < period / 2
}

/// A bank of simplified actuators with the parameters `params` (one lane each).
pub fn bank(params: &[Params]) -> SimplifiedBank {
    SimplifiedBank::new(params).unwrap_or_else(|(i, e)| panic!("lane {i}: {e}"))
}

/// The bits of every output field, as the bit-for-bit comparisons see them.
pub fn bits(o: &PlantOutputs) -> [u64; PlantOutputs::FIELDS] {
    o.field_bits()
}
