/*
 * ehas-hil IPC ABI, version 3: the C11 mirror of src/wire/.
 * GENERATED from src/wire/layout.rs: do not edit; `EHAS_BLESS_ABI=1 cargo test --test abi_mirrors` rewrites it.
 *
 * Payloads exchanged over iceoryx2 0.10 shared memory (services under the plant's
 * ipc.service_prefix; docs/abi.md says which service carries which). Every struct is
 * naturally aligned with no padding; times are CLOCK_MONOTONIC nanoseconds; pressures are
 * absolute pascals. A client registers a payload under its EHAS_*_TYPE_NAME with sizeof
 * and _Alignof of the struct, or opening the service fails. The static assertions below
 * hold on every target where uint64_t and double are 8-byte aligned (x86-64, AArch64).
 */
#ifndef EHAS_HIL_ABI_H
#define EHAS_HIL_ABI_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
#define EHAS_STATIC_ASSERT(c, m) static_assert(c, m)
#define EHAS_ALIGNOF(t) alignof(t)
#else
#define EHAS_STATIC_ASSERT(c, m) _Static_assert(c, m)
#define EHAS_ALIGNOF(t) _Alignof(t)
#endif

/* version and array lengths */
#define EHAS_ABI_VERSION 3u /* layout version: the version field of every payload; a type name's _v<N> is the version its layout last changed in (3 for the entries and frames, 2 for the rest) */
#define EHAS_MAX_ACTUATORS 64u /* most actuators one plant can have: the length of every entry array */
#define EHAS_ACTUATOR_NAME_BYTES 32u /* bytes of ActuatorDescription.name */
#define EHAS_FAULT_CONTROL_TEXT_BYTES 8192u /* bytes of FaultControl.text */

/* CommandEntry.flags bits */
#define EHAS_CMD_SUPPLY_OVERRIDE 0x1u /* supply_pa overrides the configured supply pressure */
#define EHAS_CMD_RETURN_OVERRIDE 0x2u /* return_pa overrides the configured return pressure */
#define EHAS_CMD_VALVE_BITS 0x4u /* drive an on/off valve pair by the raw bits of valve_bits */
#define EHAS_CMD_PWM 0x8u /* drive an on/off valve pair by the PWM descriptor (pwm_*) */
#define EHAS_CMD_KNOWN_FLAGS 0xfu /* every flag of this version (others are rejected) */

/* CommandEntry.pwm_direction codes */
#define EHAS_PWM_FLOAT 2 /* both valves on for the whole period (pwm_duty ignored) */

/* FeedbackEntry.status and FeedbackHeader.status bits */
#define EHAS_FB_STALE_COMMAND 0x1u /* the last valid command is watchdog.timeout_s or more old: the watchdog action applies (before the first command: FB_NO_COMMAND_YET) */
#define EHAS_FB_AT_RETRACT_STOP 0x2u /* the piston is at the retracted stop */
#define EHAS_FB_AT_EXTEND_STOP 0x4u /* the piston is at the extended stop */
#define EHAS_FB_FAULT_ACTIVE 0x8u /* at least one injected fault is active (see fault_mask) */
#define EHAS_FB_OVERRUN 0x10u /* this tick follows one or more missed deadlines (header) */
#define EHAS_FB_COMMAND_REJECTED 0x20u /* this actuator's command entry received this tick was rejected (not applied), or the whole sample was */
#define EHAS_FB_NO_COMMAND_YET 0x40u /* this actuator has had no valid command since the plant started (it gets 0 mA) */
#define EHAS_FB_PLAYBACK 0x80u /* played back from a recording, not live (header; replay --playback --mark) */
#define EHAS_FB_MODEL_INVALID 0x100u /* latched: the model went non-finite or left its physical bounds; the state published is the last valid one (rt.on_model_invalid) */
#define EHAS_FB_CAVITATION 0x200u /* a chamber pressure is held at the pressure floor (an aiding load beyond what the fluid can hold) */

/* ActuatorDescription kind and mode codes */
#define EHAS_VALVE_PROPORTIONAL 1u /* valve_kind: proportional current-lag servovalve */
#define EHAS_HYDRAULICS_ALGEBRAIC 1u /* hydraulics_kind: algebraic chamber pressures at the tick (simplified model) */
#define EHAS_HYDRAULICS_STIFF 2u /* hydraulics_kind: chamber pressure ODEs at substeps (stiff reference) */
#define EHAS_MECHANICS_RIGID_PISTON 1u /* mechanics_kind: rigid piston, hybrid stick-slip friction, inelastic stops */
#define EHAS_MODE_SIMPLIFIED 1u /* mode: the simplified model is the plant */
#define EHAS_MODE_REFERENCE 2u /* mode: the stiff reference model is the plant */
#define EHAS_MODE_SHADOW 3u /* mode: simplified is the plant, the reference runs beside it (shadow service) */

/* FaultControl.op codes */
#define EHAS_FAULT_OP_REPLACE 1u /* replace the schedule with text */
#define EHAS_FAULT_OP_CLEAR 2u /* clear every fault */

/* FaultAck.result codes */
#define EHAS_FAULT_ACK_APPLIED 1u /* the schedule is in force from tick on */
#define EHAS_FAULT_ACK_REJECTED 2u /* the request was invalid (the plant logs why); nothing changed */
#define EHAS_FAULT_ACK_BUSY 3u /* earlier changes are still waiting for a tick boundary; nothing changed, try again */

/*
 * The header of a command sample. 32 bytes.
 */
typedef struct ehas_command_header {
    uint32_t version; /* must be ABI_VERSION, or the whole sample is rejected */
    uint32_t count; /* entries in use, 0 to the plant's actuator count (more: the whole sample is rejected); entries past it are not commanded by this sample */
    uint64_t sequence; /* chosen by the controller, increasing; echoed in the feedback header */
    uint64_t send_time_ns; /* ns; CLOCK_MONOTONIC at send; echoed in the feedback header */
    uint64_t reserved; /* 0 */
} ehas_command_header;
#define EHAS_COMMAND_HEADER_TYPE_NAME "ehas_hil::CommandHeader_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_command_header) == 32, "CommandHeader is 32 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_command_header) == 8, "CommandHeader is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_command_header, version) == 0, "CommandHeader.version at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_command_header, count) == 4, "CommandHeader.count at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_command_header, sequence) == 8, "CommandHeader.sequence at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_command_header, send_time_ns) == 16, "CommandHeader.send_time_ns at 16");
EHAS_STATIC_ASSERT(offsetof(ehas_command_header, reserved) == 24, "CommandHeader.reserved at 24");

/*
 * One actuator's command, at the actuator's index (its place in the plant description). An
 * entry within count is a command, also when it is all zeros (0 mA, no load); a bad entry (a
 * non-finite number, an unknown flag, a flag the actuator's valve kind does not take) is
 * rejected and flagged FB_COMMAND_REJECTED in that actuator's feedback entry only. 80 bytes.
 */
typedef struct ehas_command_entry {
    uint32_t flags; /* CMD_* bits */
    uint32_t valve_bits; /* with CMD_VALVE_BITS: bit 0 on/off valve 1 (extend), bit 1 valve 2 (retract) */
    double current_ma; /* mA; servovalve (torque-motor) current, positive extends */
    double load_n; /* N; external load, positive opposes extension */
    double supply_pa; /* Pa; supply pressure (absolute), with CMD_SUPPLY_OVERRIDE */
    double return_pa; /* Pa; return pressure (absolute), with CMD_RETURN_OVERRIDE */
    double pwm_duty; /* with CMD_PWM: duty, 0 to 1 */
    double pwm_hz; /* Hz; with CMD_PWM: PWM frequency (> 0) */
    int32_t pwm_direction; /* with CMD_PWM: +1 pulses valve 1, -1 valve 2, 0 neither, PWM_FLOAT both on */
    uint32_t reserved; /* 0 */
    double lever_input_m; /* m; input-lever displacement, read by the actuators whose loop is closed by a lever linkage and ignored by the others (no flag: 0 is the lever at neutral); must be finite (ABI 3) */
    double pwm_phase; /* with CMD_PWM: phase, a fraction of a period in [0, 1): the PWM grid's first boundary is delayed by pwm_phase / pwm_hz from the tick the descriptor takes effect; 0 starts it at once, as ABI 2 did (ABI 3) */
} ehas_command_entry;
#define EHAS_COMMAND_ENTRY_TYPE_NAME "ehas_hil::CommandEntry_v3"
EHAS_STATIC_ASSERT(sizeof(ehas_command_entry) == 80, "CommandEntry is 80 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_command_entry) == 8, "CommandEntry is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, flags) == 0, "CommandEntry.flags at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, valve_bits) == 4, "CommandEntry.valve_bits at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, current_ma) == 8, "CommandEntry.current_ma at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, load_n) == 16, "CommandEntry.load_n at 16");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, supply_pa) == 24, "CommandEntry.supply_pa at 24");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, return_pa) == 32, "CommandEntry.return_pa at 32");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, pwm_duty) == 40, "CommandEntry.pwm_duty at 40");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, pwm_hz) == 48, "CommandEntry.pwm_hz at 48");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, pwm_direction) == 56, "CommandEntry.pwm_direction at 56");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, reserved) == 60, "CommandEntry.reserved at 60");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, lever_input_m) == 64, "CommandEntry.lever_input_m at 64");
EHAS_STATIC_ASSERT(offsetof(ehas_command_entry, pwm_phase) == 72, "CommandEntry.pwm_phase at 72");

/*
 * Service <prefix>/command. The controller's command for the whole plant, one sample per tick
 * at most (the newest by send_time_ns, then sequence, wins). 5152 bytes.
 */
typedef struct ehas_command_frame {
    ehas_command_header header; /* version, count, sequence, send time */
    ehas_command_entry entries[EHAS_MAX_ACTUATORS]; /* one entry per actuator, in the plant's order */
} ehas_command_frame;
#define EHAS_COMMAND_FRAME_TYPE_NAME "ehas_hil::CommandFrame_v3"
EHAS_STATIC_ASSERT(sizeof(ehas_command_frame) == 5152, "CommandFrame is 5152 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_command_frame) == 8, "CommandFrame is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_command_frame, header) == 0, "CommandFrame.header at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_command_frame, entries) == 32, "CommandFrame.entries at 32");

/*
 * The header of a feedback sample. 64 bytes.
 */
typedef struct ehas_feedback_header {
    uint32_t version; /* ABI_VERSION */
    uint32_t status; /* plant-wide FB_* bits: the OR of every entry's status, plus FB_OVERRUN and FB_PLAYBACK */
    uint64_t tick; /* plant tick this feedback belongs to (0-based) */
    uint64_t sim_time_ns; /* ns; simulated time at the end of this tick, (tick + 1) x tick_ns */
    uint64_t publish_time_ns; /* ns; CLOCK_MONOTONIC just before publishing */
    uint64_t command_sequence; /* sequence of the newest command sample applied (0: none yet) */
    uint64_t command_send_time_ns; /* ns; send_time_ns of that sample (0: none yet) */
    uint64_t deadline_misses; /* missed cycles since start */
    uint32_t count; /* entries in use: the plant's actuator count */
    uint32_t reserved; /* 0 */
} ehas_feedback_header;
#define EHAS_FEEDBACK_HEADER_TYPE_NAME "ehas_hil::FeedbackHeader_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_feedback_header) == 64, "FeedbackHeader is 64 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_feedback_header) == 8, "FeedbackHeader is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, version) == 0, "FeedbackHeader.version at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, status) == 4, "FeedbackHeader.status at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, tick) == 8, "FeedbackHeader.tick at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, sim_time_ns) == 16, "FeedbackHeader.sim_time_ns at 16");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, publish_time_ns) == 24, "FeedbackHeader.publish_time_ns at 24");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, command_sequence) == 32, "FeedbackHeader.command_sequence at 32");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, command_send_time_ns) == 40, "FeedbackHeader.command_send_time_ns at 40");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, deadline_misses) == 48, "FeedbackHeader.deadline_misses at 48");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, count) == 56, "FeedbackHeader.count at 56");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_header, reserved) == 60, "FeedbackHeader.reserved at 60");

/*
 * One actuator's feedback, at the actuator's index. 128 bytes.
 */
typedef struct ehas_feedback_entry {
    uint32_t status; /* FB_* bits of this actuator */
    uint32_t reserved; /* 0 */
    double position_m; /* m; LVDT position, 0 = fully retracted (after sensor faults) */
    double velocity_m_s; /* m/s; piston velocity */
    double p_head_pa; /* Pa; head-chamber pressure transducer, absolute (after sensor faults) */
    double p_rod_pa; /* Pa; rod-chamber pressure transducer, absolute (after sensor faults) */
    double supply_pa; /* Pa; supply pressure in effect */
    double return_pa; /* Pa; return pressure in effect */
    double lagged_current_ma; /* mA; valve stage state as an equivalent current (the proportional valve's lagged current) */
    double current_applied_ma; /* mA; current applied this tick (after validation and watchdog action) */
    double load_n; /* N; external load applied this tick */
    uint64_t fault_mask; /* active fault bits of this actuator (bit per fault kind, see docs/recording.md) */
    uint64_t commands_rejected; /* command entries of this actuator rejected since start */
    double valve_opening_1; /* the valve stage's first opening, a signed fraction of full opening, -1 to 1; meaning per valve kind (see the valve openings section of docs/abi.md) (ABI 3) */
    double valve_opening_2; /* the valve stage's second opening, as valve_opening_1 (0 for kinds with one opening) (ABI 3) */
    double rod_position_m; /* m; rod position relative to the cylinder body, the model's value (no sensor fault applies): the true position unless the output is not the rod (a surface on a linkage) (ABI 3) */
    uint64_t reserved2; /* 0 (ABI 3) */
} ehas_feedback_entry;
#define EHAS_FEEDBACK_ENTRY_TYPE_NAME "ehas_hil::FeedbackEntry_v3"
EHAS_STATIC_ASSERT(sizeof(ehas_feedback_entry) == 128, "FeedbackEntry is 128 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_feedback_entry) == 8, "FeedbackEntry is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, status) == 0, "FeedbackEntry.status at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, reserved) == 4, "FeedbackEntry.reserved at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, position_m) == 8, "FeedbackEntry.position_m at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, velocity_m_s) == 16, "FeedbackEntry.velocity_m_s at 16");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, p_head_pa) == 24, "FeedbackEntry.p_head_pa at 24");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, p_rod_pa) == 32, "FeedbackEntry.p_rod_pa at 32");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, supply_pa) == 40, "FeedbackEntry.supply_pa at 40");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, return_pa) == 48, "FeedbackEntry.return_pa at 48");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, lagged_current_ma) == 56, "FeedbackEntry.lagged_current_ma at 56");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, current_applied_ma) == 64, "FeedbackEntry.current_applied_ma at 64");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, load_n) == 72, "FeedbackEntry.load_n at 72");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, fault_mask) == 80, "FeedbackEntry.fault_mask at 80");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, commands_rejected) == 88, "FeedbackEntry.commands_rejected at 88");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, valve_opening_1) == 96, "FeedbackEntry.valve_opening_1 at 96");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, valve_opening_2) == 104, "FeedbackEntry.valve_opening_2 at 104");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, rod_position_m) == 112, "FeedbackEntry.rod_position_m at 112");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_entry, reserved2) == 120, "FeedbackEntry.reserved2 at 120");

/*
 * Service <prefix>/feedback. The plant's feedback for one tick, published every tick; then the
 * event <prefix>/feedback-ready is notified. 8256 bytes.
 */
typedef struct ehas_feedback_frame {
    ehas_feedback_header header; /* tick, times, echoed sequence, plant-wide status */
    ehas_feedback_entry entries[EHAS_MAX_ACTUATORS]; /* one entry per actuator, in the plant's order */
} ehas_feedback_frame;
#define EHAS_FEEDBACK_FRAME_TYPE_NAME "ehas_hil::FeedbackFrame_v3"
EHAS_STATIC_ASSERT(sizeof(ehas_feedback_frame) == 8256, "FeedbackFrame is 8256 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_feedback_frame) == 8, "FeedbackFrame is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_frame, header) == 0, "FeedbackFrame.header at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_feedback_frame, entries) == 64, "FeedbackFrame.entries at 64");

/*
 * One actuator's shadow comparison: the simplified model (the plant) beside the stiff
 * reference, on the same inputs. 72 bytes.
 */
typedef struct ehas_shadow_entry {
    double simplified_position_m; /* m; simplified model (the plant) */
    double simplified_velocity_m_s; /* m/s */
    double simplified_p_head_pa; /* Pa */
    double simplified_p_rod_pa; /* Pa */
    double reference_position_m; /* m; stiff reference model */
    double reference_velocity_m_s; /* m/s */
    double reference_p_head_pa; /* Pa */
    double reference_p_rod_pa; /* Pa */
    double position_diff_m; /* m; simplified - reference */
} ehas_shadow_entry;
#define EHAS_SHADOW_ENTRY_TYPE_NAME "ehas_hil::ShadowEntry_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_shadow_entry) == 72, "ShadowEntry is 72 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_shadow_entry) == 8, "ShadowEntry is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, simplified_position_m) == 0, "ShadowEntry.simplified_position_m at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, simplified_velocity_m_s) == 8, "ShadowEntry.simplified_velocity_m_s at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, simplified_p_head_pa) == 16, "ShadowEntry.simplified_p_head_pa at 16");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, simplified_p_rod_pa) == 24, "ShadowEntry.simplified_p_rod_pa at 24");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, reference_position_m) == 32, "ShadowEntry.reference_position_m at 32");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, reference_velocity_m_s) == 40, "ShadowEntry.reference_velocity_m_s at 40");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, reference_p_head_pa) == 48, "ShadowEntry.reference_p_head_pa at 48");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, reference_p_rod_pa) == 56, "ShadowEntry.reference_p_rod_pa at 56");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_entry, position_diff_m) == 64, "ShadowEntry.position_diff_m at 64");

/*
 * Service <prefix>/shadow. The shadow comparison of every actuator in shadow mode, every tick
 * (the service exists only when at least one actuator runs in shadow mode). 4640 bytes.
 */
typedef struct ehas_shadow_frame {
    uint32_t version; /* ABI_VERSION */
    uint32_t count; /* entries in use: the plant's actuator count */
    uint64_t tick; /* plant tick (as the feedback's) */
    uint64_t shadow_mask; /* bit i set: actuator i runs in shadow mode and entries[i] is valid */
    uint64_t reserved; /* 0 */
    ehas_shadow_entry entries[EHAS_MAX_ACTUATORS]; /* one entry per actuator (zero where its bit in shadow_mask is clear) */
} ehas_shadow_frame;
#define EHAS_SHADOW_FRAME_TYPE_NAME "ehas_hil::ShadowFrame_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_shadow_frame) == 4640, "ShadowFrame is 4640 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_shadow_frame) == 8, "ShadowFrame is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_frame, version) == 0, "ShadowFrame.version at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_frame, count) == 4, "ShadowFrame.count at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_frame, tick) == 8, "ShadowFrame.tick at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_frame, shadow_mask) == 16, "ShadowFrame.shadow_mask at 16");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_frame, reserved) == 24, "ShadowFrame.reserved at 24");
EHAS_STATIC_ASSERT(offsetof(ehas_shadow_frame, entries) == 32, "ShadowFrame.entries at 32");

/*
 * One actuator as the plant describes it. 48 bytes.
 */
typedef struct ehas_actuator_description {
    uint8_t name[EHAS_ACTUATOR_NAME_BYTES]; /* the actuator's name, UTF-8, zero-padded (no terminator when all 32 bytes are used) */
    uint32_t valve_kind; /* VALVE_* code */
    uint32_t hydraulics_kind; /* HYDRAULICS_* code of the model that is the plant */
    uint32_t mechanics_kind; /* MECHANICS_* code */
    uint32_t mode; /* MODE_* code */
} ehas_actuator_description;
#define EHAS_ACTUATOR_DESCRIPTION_TYPE_NAME "ehas_hil::ActuatorDescription_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_actuator_description) == 48, "ActuatorDescription is 48 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_actuator_description) == 4, "ActuatorDescription is 4-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_actuator_description, name) == 0, "ActuatorDescription.name at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_actuator_description, valve_kind) == 32, "ActuatorDescription.valve_kind at 32");
EHAS_STATIC_ASSERT(offsetof(ehas_actuator_description, hydraulics_kind) == 36, "ActuatorDescription.hydraulics_kind at 36");
EHAS_STATIC_ASSERT(offsetof(ehas_actuator_description, mechanics_kind) == 40, "ActuatorDescription.mechanics_kind at 40");
EHAS_STATIC_ASSERT(offsetof(ehas_actuator_description, mode) == 44, "ActuatorDescription.mode at 44");

/*
 * Service <prefix>/description. The plant's actuators, published once at start-up with history
 * 1, so a client that starts later still gets it: resolve a name to its index here once, then
 * read and write entries[index]. 3088 bytes.
 */
typedef struct ehas_plant_description {
    uint32_t version; /* ABI_VERSION */
    uint32_t count; /* actuators in the plant */
    uint64_t tick_ns; /* ns; plant tick period */
    ehas_actuator_description actuators[EHAS_MAX_ACTUATORS]; /* one per actuator, in the plant's order (index = entry index in every frame) */
} ehas_plant_description;
#define EHAS_PLANT_DESCRIPTION_TYPE_NAME "ehas_hil::PlantDescription_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_plant_description) == 3088, "PlantDescription is 3088 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_plant_description) == 8, "PlantDescription is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_plant_description, version) == 0, "PlantDescription.version at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_plant_description, count) == 4, "PlantDescription.count at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_plant_description, tick_ns) == 8, "PlantDescription.tick_ns at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_plant_description, actuators) == 16, "PlantDescription.actuators at 16");

/*
 * Service <prefix>/status. Plant status, published about once a second by the non-real-time
 * side, history 1. 136 bytes.
 */
typedef struct ehas_status {
    uint32_t version; /* ABI_VERSION */
    uint32_t state; /* 1 running, 2 stopping */
    uint64_t ticks; /* ticks executed */
    uint64_t misses_late_wakeup; /* missed cycles caused by late wake-ups (the OS) */
    uint64_t misses_compute_overrun; /* missed cycles caused by compute overruns (ours) */
    uint64_t commands_received; /* valid commands applied */
    uint64_t commands_rejected; /* commands rejected */
    uint64_t watchdog_trips; /* transitions into the stale state */
    uint64_t wakeup_p99_ns; /* ns; wake-up lateness p99 since start */
    uint64_t wakeup_max_ns; /* ns; wake-up lateness max since start */
    uint64_t compute_p99_ns; /* ns; compute time p99 since start */
    uint64_t compute_max_ns; /* ns; compute time max since start */
    uint64_t records_dropped; /* telemetry records dropped (ring full) */
    uint64_t fault_changes_applied; /* fault schedule changes applied while running */
    uint64_t fault_changes_rejected; /* fault schedule changes rejected (invalid) */
    uint64_t misses_late_response; /* of the missed cycles, feedback published after the next deadline */
    uint64_t response_p99_ns; /* ns; response time (feedback out - tick deadline) p99 since start */
    uint64_t response_max_ns; /* ns; response time max since start */
} ehas_status;
#define EHAS_STATUS_TYPE_NAME "ehas_hil::Status_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_status) == 136, "Status is 136 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_status) == 8, "Status is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_status, version) == 0, "Status.version at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_status, state) == 4, "Status.state at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_status, ticks) == 8, "Status.ticks at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_status, misses_late_wakeup) == 16, "Status.misses_late_wakeup at 16");
EHAS_STATIC_ASSERT(offsetof(ehas_status, misses_compute_overrun) == 24, "Status.misses_compute_overrun at 24");
EHAS_STATIC_ASSERT(offsetof(ehas_status, commands_received) == 32, "Status.commands_received at 32");
EHAS_STATIC_ASSERT(offsetof(ehas_status, commands_rejected) == 40, "Status.commands_rejected at 40");
EHAS_STATIC_ASSERT(offsetof(ehas_status, watchdog_trips) == 48, "Status.watchdog_trips at 48");
EHAS_STATIC_ASSERT(offsetof(ehas_status, wakeup_p99_ns) == 56, "Status.wakeup_p99_ns at 56");
EHAS_STATIC_ASSERT(offsetof(ehas_status, wakeup_max_ns) == 64, "Status.wakeup_max_ns at 64");
EHAS_STATIC_ASSERT(offsetof(ehas_status, compute_p99_ns) == 72, "Status.compute_p99_ns at 72");
EHAS_STATIC_ASSERT(offsetof(ehas_status, compute_max_ns) == 80, "Status.compute_max_ns at 80");
EHAS_STATIC_ASSERT(offsetof(ehas_status, records_dropped) == 88, "Status.records_dropped at 88");
EHAS_STATIC_ASSERT(offsetof(ehas_status, fault_changes_applied) == 96, "Status.fault_changes_applied at 96");
EHAS_STATIC_ASSERT(offsetof(ehas_status, fault_changes_rejected) == 104, "Status.fault_changes_rejected at 104");
EHAS_STATIC_ASSERT(offsetof(ehas_status, misses_late_response) == 112, "Status.misses_late_response at 112");
EHAS_STATIC_ASSERT(offsetof(ehas_status, response_p99_ns) == 120, "Status.response_p99_ns at 120");
EHAS_STATIC_ASSERT(offsetof(ehas_status, response_max_ns) == 128, "Status.response_max_ns at 128");

/*
 * Service <prefix>/ack. A client's acknowledgement of a feedback sample, used by replay
 * --playback --lockstep: the player publishes the next recorded sample only after the client
 * under test acknowledged the previous one (then notifies <prefix>/ack-ready). A live plant
 * ignores it. 16 bytes.
 */
typedef struct ehas_ack {
    uint32_t version; /* ABI_VERSION */
    uint32_t reserved; /* 0 */
    uint64_t tick; /* the feedback header's tick processed */
} ehas_ack;
#define EHAS_ACK_TYPE_NAME "ehas_hil::Ack_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_ack) == 16, "Ack is 16 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_ack) == 8, "Ack is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_ack, version) == 0, "Ack.version at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_ack, reserved) == 4, "Ack.reserved at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_ack, tick) == 8, "Ack.tick at 8");

/*
 * Service <prefix>/fault-control. A request to change the fault schedule of a running plant
 * (non-real-time side). The text is a fault schedule TOML (the format of hil-config/faults/),
 * UTF-8, text_len bytes; its times count from the plant's start, and events already due start
 * at the next tick boundary. 8208 bytes.
 */
typedef struct ehas_fault_control {
    uint32_t version; /* ABI_VERSION */
    uint32_t op; /* FAULT_OP_* */
    uint32_t text_len; /* bytes; length of the schedule text */
    uint32_t request_id; /* echoed in the FaultAck (0: no answer wanted) */
    uint8_t text[EHAS_FAULT_CONTROL_TEXT_BYTES]; /* fault schedule TOML, UTF-8 */
} ehas_fault_control;
#define EHAS_FAULT_CONTROL_TYPE_NAME "ehas_hil::FaultControl_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_fault_control) == 8208, "FaultControl is 8208 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_fault_control) == 4, "FaultControl is 4-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_control, version) == 0, "FaultControl.version at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_control, op) == 4, "FaultControl.op at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_control, text_len) == 8, "FaultControl.text_len at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_control, request_id) == 12, "FaultControl.request_id at 12");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_control, text) == 16, "FaultControl.text at 16");

/*
 * Service <prefix>/fault-ack. The plant's answer to a FaultControl request, from its
 * non-real-time side, then the event <prefix>/fault-ack-ready is notified: a few milliseconds
 * after the tick boundary the change applied at. 24 bytes.
 */
typedef struct ehas_fault_ack {
    uint32_t version; /* ABI_VERSION */
    uint32_t result; /* FAULT_ACK_* */
    uint32_t request_id; /* the request's request_id */
    uint32_t reserved; /* 0 */
    uint64_t tick; /* applied: the first tick run with the new schedule (the feedback header's tick of the first feedback showing it); otherwise the ticks run so far */
} ehas_fault_ack;
#define EHAS_FAULT_ACK_TYPE_NAME "ehas_hil::FaultAck_v2"
EHAS_STATIC_ASSERT(sizeof(ehas_fault_ack) == 24, "FaultAck is 24 bytes");
EHAS_STATIC_ASSERT(EHAS_ALIGNOF(ehas_fault_ack) == 8, "FaultAck is 8-byte aligned");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_ack, version) == 0, "FaultAck.version at 0");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_ack, result) == 4, "FaultAck.result at 4");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_ack, request_id) == 8, "FaultAck.request_id at 8");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_ack, reserved) == 12, "FaultAck.reserved at 12");
EHAS_STATIC_ASSERT(offsetof(ehas_fault_ack, tick) == 16, "FaultAck.tick at 16");

#endif /* EHAS_HIL_ABI_H */
