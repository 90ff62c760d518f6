/*
 * ehas-hil IPC ABI, version 1: C mirror of src/wire/mod.rs.
 *
 * Payloads exchanged over iceoryx2 0.10 shared memory. Every struct is naturally aligned with
 * no padding; times are CLOCK_MONOTONIC nanoseconds; pressures are absolute pascals. The
 * iceoryx2 type name of each payload is given by its EHAS_*_TYPE_NAME macro: a client must
 * register the payload under exactly that name, or opening the service fails.
 *
 * A test (tests/abi_mirrors.rs) compiles this header and checks every size and offset against
 * the Rust definitions.
 */
#ifndef EHAS_HIL_ABI_H
#define EHAS_HIL_ABI_H

#include <stdint.h>

#define EHAS_ABI_VERSION 1u

/* Command.flags */
#define EHAS_CMD_SUPPLY_OVERRIDE (1u << 0)
#define EHAS_CMD_RETURN_OVERRIDE (1u << 1)

/* Feedback.status */
#define EHAS_FB_STALE_COMMAND    (1u << 0)
#define EHAS_FB_AT_RETRACT_STOP  (1u << 1)
#define EHAS_FB_AT_EXTEND_STOP   (1u << 2)
#define EHAS_FB_FAULT_ACTIVE     (1u << 3)
#define EHAS_FB_OVERRUN          (1u << 4)
#define EHAS_FB_COMMAND_REJECTED (1u << 5)
#define EHAS_FB_NO_COMMAND_YET   (1u << 6)
#define EHAS_FB_PLAYBACK         (1u << 7)
#define EHAS_FB_MODEL_INVALID    (1u << 8) /* latched: last valid state held */
#define EHAS_FB_CAVITATION       (1u << 9)

#define EHAS_COMMAND_TYPE_NAME  "ehas_hil::Command_v1"
#define EHAS_FEEDBACK_TYPE_NAME "ehas_hil::Feedback_v1"
#define EHAS_SHADOW_TYPE_NAME   "ehas_hil::Shadow_v1"
#define EHAS_STATUS_TYPE_NAME   "ehas_hil::Status_v1"

/* <prefix>/command: controller -> plant, latest value wins. 56 bytes. */
typedef struct ehas_command {
    uint32_t version;      /* EHAS_ABI_VERSION */
    uint32_t flags;        /* EHAS_CMD_* */
    uint64_t sequence;     /* echoed in the feedback */
    uint64_t send_time_ns; /* CLOCK_MONOTONIC at send, echoed */
    double current_ma;     /* mA, positive extends */
    double load_n;         /* N, positive opposes extension */
    double supply_pa;      /* Pa, with EHAS_CMD_SUPPLY_OVERRIDE */
    double return_pa;      /* Pa, with EHAS_CMD_RETURN_OVERRIDE */
} ehas_command;

/* <prefix>/feedback: plant -> controllers, every tick; then <prefix>/feedback-ready is notified. 144 bytes. */
typedef struct ehas_feedback {
    uint32_t version;
    uint32_t status;               /* EHAS_FB_* */
    uint64_t tick;
    uint64_t sim_time_ns;
    uint64_t publish_time_ns;
    uint64_t command_sequence;     /* of the command applied (0: none) */
    uint64_t command_send_time_ns;
    double position_m;             /* LVDT */
    double velocity_m_s;
    double p_head_pa;
    double p_rod_pa;
    double supply_pa;
    double return_pa;
    double lagged_current_ma;
    double current_applied_ma;
    double load_n;
    uint64_t fault_mask;
    uint64_t commands_rejected;
    uint64_t deadline_misses;
} ehas_feedback;

/* <prefix>/shadow: shadow mode only. 88 bytes. */
typedef struct ehas_shadow {
    uint32_t version;
    uint32_t reserved;
    uint64_t tick;
    double simplified_position_m;
    double simplified_velocity_m_s;
    double simplified_p_head_pa;
    double simplified_p_rod_pa;
    double reference_position_m;
    double reference_velocity_m_s;
    double reference_p_head_pa;
    double reference_p_rod_pa;
    double position_diff_m;
} ehas_shadow;

/* <prefix>/status: about once a second. 136 bytes. */
typedef struct ehas_status {
    uint32_t version;
    uint32_t state;                /* 1 running, 2 stopping */
    uint64_t ticks;
    uint64_t misses_late_wakeup;
    uint64_t misses_compute_overrun;
    uint64_t commands_received;
    uint64_t commands_rejected;
    uint64_t watchdog_trips;
    uint64_t wakeup_p99_ns;
    uint64_t wakeup_max_ns;
    uint64_t compute_p99_ns;
    uint64_t compute_max_ns;
    uint64_t records_dropped;
    uint64_t fault_changes_applied;
    uint64_t fault_changes_rejected;
    uint64_t misses_late_response;  /* of the misses: feedback after the next deadline */
    uint64_t response_p99_ns;       /* feedback out - tick deadline */
    uint64_t response_max_ns;
} ehas_status;

#define EHAS_ACK_TYPE_NAME "ehas_hil::Ack_v1"

/* <prefix>/ack: client -> `replay --playback --lockstep`. 16 bytes. */
typedef struct ehas_ack {
    uint32_t version;
    uint32_t reserved;
    uint64_t tick;                 /* Feedback.tick processed */
} ehas_ack;

#endif /* EHAS_HIL_ABI_H */
