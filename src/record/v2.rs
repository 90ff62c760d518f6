//! Format 2 (read only): recordings of ABI 2 (before format 3). Its header block is format
//! 3's; its tick frames hold ABI 2's 64-byte command and 96-byte feedback entries
//! ([`crate::wire::v2`]), which are decoded here and converted to ABI 3's, so every reader of
//! recordings sees one kind of [`TickFrame`]. The fields ABI 3 added read as zero: the lever
//! input and PWM phase (ABI 2 had none, which is what 0 means), and the valve openings and
//! the rod position (not recorded; 0, not a value derived from the recorded position, which
//! carries the sensor faults). The command and feedback headers keep the version recorded
//! (2). The byte layout is in docs/recording.md "Format 2".

use super::format::{take, RecordingHeader, TickFrame, PLANT_TICK_BYTES};
use crate::telemetry::tick::{ActuatorTick, RxKind};
use crate::wire::v2::{CommandEntry, FeedbackEntry};

/// Bytes of one actuator's part of a format-2 tick frame when its feedback is recorded: rx 4,
/// ABI 2 command entry 64, applied inputs 32, ABI 2 feedback entry 96.
pub const ACTUATOR_TICK_BYTES_V2: usize = 196;
/// Bytes of an ABI 2 feedback entry in a format-2 tick frame.
pub const FEEDBACK_ENTRY_BYTES_V2: usize = 96;

/// Payload bytes of a format-2 tick frame (variant 0) of `actuators` actuators, `recorded` of
/// them with their feedback: the only legal length for a tick frame of that file.
pub const fn tick_payload_bytes_v2(actuators: usize, recorded: usize) -> usize {
    4 + PLANT_TICK_BYTES
        + actuators * (ACTUATOR_TICK_BYTES_V2 - FEEDBACK_ENTRY_BYTES_V2)
        + recorded * FEEDBACK_ENTRY_BYTES_V2
}

/// Decodes a format-2 tick payload (variant 0 included) into `frame`, the entries converted
/// to ABI 3 ([`CommandEntry::to_v3`], [`FeedbackEntry::to_v3`]).
pub(crate) fn decode_tick_v2(
    payload: &[u8],
    header: &RecordingHeader,
    frame: &mut TickFrame,
) -> Result<(), String> {
    let mut b = payload;
    let variant: u32 = take(&mut b)?;
    if variant != 0 {
        return Err(format!("variant {variant} is not a tick"));
    }
    frame.plant = take(&mut b)?;
    frame.actuators.clear();
    for d in &header.actuators {
        let rx: RxKind = take(&mut b)?;
        let command: CommandEntry = take(&mut b)?;
        let applied = take(&mut b)?;
        let feedback = if d.feedback_recorded {
            take::<FeedbackEntry>(&mut b)?.to_v3()
        } else {
            crate::wire::FeedbackEntry::default()
        };
        frame.actuators.push(ActuatorTick {
            rx,
            command: command.to_v3(),
            applied,
            feedback,
        });
    }
    if !b.is_empty() {
        return Err(format!("{} unused payload bytes", b.len()));
    }
    Ok(())
}

/// Appends the payload of a format-2 tick frame (the ABI 2 view of `frame`'s entries: what
/// ABI 3 added is dropped). For tests of the format-2 reader, which no longer has a writer.
pub fn encode_tick_v2(
    out: &mut Vec<u8>,
    frame: &TickFrame,
    header: &RecordingHeader,
) -> Result<(), String> {
    use super::format::encoding;
    if frame.actuators.len() != header.actuators.len() {
        return Err(format!(
            "a tick of {} actuators for a recording of {}",
            frame.actuators.len(),
            header.actuators.len()
        ));
    }
    let e =
        |r: Result<usize, bincode::error::EncodeError>| r.map(|_| ()).map_err(|e| e.to_string());
    e(bincode::encode_into_std_write(0u32, out, encoding()))?;
    e(bincode::encode_into_std_write(frame.plant, out, encoding()))?;
    for (a, d) in frame.actuators.iter().zip(&header.actuators) {
        e(bincode::encode_into_std_write(a.rx, out, encoding()))?;
        let c = CommandEntry::from_v3(&a.command);
        e(bincode::encode_into_std_write(c, out, encoding()))?;
        e(bincode::encode_into_std_write(a.applied, out, encoding()))?;
        if d.feedback_recorded {
            let f = FeedbackEntry::from_v3(&a.feedback);
            e(bincode::encode_into_std_write(f, out, encoding()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RecordedActuator;

    #[test]
    fn a_format_2_tick_decodes_with_the_new_fields_zero() {
        let h = RecordingHeader::new(
            "simplified",
            1_000_000,
            String::new(),
            String::new(),
            String::new(),
            (0..3)
                .map(|i| RecordedActuator {
                    name: format!("a{i}"),
                    feedback_recorded: i != 1,
                    ..RecordedActuator::default()
                })
                .collect(),
        );
        let mut f = TickFrame::default();
        f.plant.feedback.tick = 5;
        f.plant.feedback.version = 2;
        for i in 0..3 {
            let mut a = ActuatorTick {
                rx: RxKind::Applied,
                ..ActuatorTick::default()
            };
            a.command.current_ma = 1.0 + i as f64;
            a.command.pwm_direction = -1;
            a.command.lever_input_m = 0.01; // not in ABI 2: dropped
            a.feedback.position_m = 0.1 * i as f64;
            a.feedback.commands_rejected = i;
            a.feedback.rod_position_m = 0.2; // dropped
            f.actuators.push(a);
        }
        let mut b = Vec::new();
        encode_tick_v2(&mut b, &f, &h).unwrap();
        assert_eq!(b.len(), tick_payload_bytes_v2(3, 2));
        assert_eq!(b.len(), 4 + 154 + 196 + 100 + 196);
        let mut back = TickFrame::default();
        decode_tick_v2(&b, &h, &mut back).unwrap();
        assert_eq!(back.plant, f.plant, "headers as recorded (version 2)");
        for (i, (a, r)) in f.actuators.iter().zip(&back.actuators).enumerate() {
            assert_eq!(r.command.current_ma, a.command.current_ma);
            assert_eq!(r.command.pwm_direction, -1);
            assert_eq!((r.command.lever_input_m, r.command.pwm_phase), (0.0, 0.0));
            assert_eq!(r.feedback.rod_position_m, 0.0);
            if i == 1 {
                assert_eq!(r.feedback, crate::wire::FeedbackEntry::default());
            } else {
                assert_eq!(r.feedback.position_m, a.feedback.position_m);
                assert_eq!(r.feedback.commands_rejected, i as u64);
            }
        }
        // a format-3 decoder does not take it (the lengths differ)
        assert!(super::super::format::decode_tick(&b, &h, &mut back).is_err());
    }
}
