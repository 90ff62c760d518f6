#!/usr/bin/env python3
"""A foreign (Python) client of the ehas-hil plant (ABI 3), using iceoryx2==0.10.0 from PyPI.

It reads the plant's description once, resolves ONE actuator by name to its index, and from
then on commands only that actuator and reads only that actuator's feedback entry: a constant
current for a number of ticks, with one invalid entry (NaN) halfway, which the plant must reject
for this actuator alone. It prints a JSON summary: what it sent, what the plant echoed, how the
position moved. tests/python_client.rs runs it against a live plant of three actuators.

The command rule of ABI 3 (docs/abi.md, "Commanding a plant"): a sample commands the entries
0 .. count-1, and an entry within count is a command even when it is all zeros. So a client
that owns actuator i sends count = i + 1: the entries before i go out as zeros (0 mA, no load:
those actuators are commanded to the null current), the actuators after i are not commanded by
this client at all (their watchdogs run). With --observe-others the summary also records the
other actuators' last feedback entries, so a test can check exactly that.

    python3 tools/py_client.py --prefix ehas/three-actuators --actuator vsv --iox-config hil-config/iceoryx2.toml

--prefix is the plant's ipc.service_prefix: ehas/<name> by default, ehas/three-actuators for the
example rig (the default here, ehas/gt-fuel, is the plain parameter set's).
"""
import argparse
import ctypes
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import iceoryx2 as iox2  # noqa: E402
from ehas_hil_abi import (  # noqa: E402
    ABI_VERSION,
    FB_COMMAND_REJECTED,
    CommandEntry,
    CommandFrame,
    FeedbackEntry,
    FeedbackFrame,
    FeedbackHeader,
    PlantDescription,
)


def now_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def open_with_retry(builder_fn, timeout_s):
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return builder_fn()
        except Exception:  # the plant may still be starting
            if time.monotonic() > deadline:
                raise
            time.sleep(0.02)


def read_description(node, prefix, timeout_s) -> PlantDescription:
    """The plant's description (history 1: it arrives even though it was published before)."""
    svc = open_with_retry(
        lambda: node.service_builder(iox2.ServiceName.new(prefix + "/description"))
        .publish_subscribe(PlantDescription)
        .open(),
        timeout_s,
    )
    sub = svc.subscriber_builder().create()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        s = sub.receive()
        if s is not None:
            return PlantDescription.from_buffer_copy(s.payload().contents)
        time.sleep(0.01)  # the plant hands the history over from its non-real-time loop
    raise TimeoutError(f"{prefix}/description: nothing within {timeout_s} s")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--prefix", default="ehas/gt-fuel",
                    help="the plant's ipc.service_prefix (the example rig: ehas/three-actuators)")
    ap.add_argument("--iox-config", default="hil-config/iceoryx2.toml")
    ap.add_argument("--actuator", help="name of the actuator to drive (default: the first)")
    ap.add_argument("--current-ma", type=float, default=3.0)
    ap.add_argument("--lever-input-m", type=float, default=0.0,
                    help="the entry's lever_input_m (ABI 3; ignored by kinds without a lever)")
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--timeout-s", type=float, default=10.0)
    ap.add_argument("--observe-others", action="store_true",
                    help="also report the other actuators' last feedback entries (for tests)")
    a = ap.parse_args()

    iox2.set_log_level(iox2.LogLevel.Warn)
    # the rig's settings, also as iceoryx2's global configuration (docs/abi.md)
    cfg = iox2.config.setup_global_config_from_file(iox2.FilePath.new(a.iox_config))
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("py-client"))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .config(cfg)
        .create(iox2.ServiceType.Ipc)
    )

    # once, at start-up: the actuator's name to its index
    try:
        desc = read_description(node, a.prefix, a.timeout_s)
    except Exception as e:  # no plant on this prefix within the timeout: one line, not a trace
        sys.exit(f"py_client: no plant serves {a.prefix}/description after {a.timeout_s} s "
                 f"({type(e).__name__}: {e}); is it running, and is --prefix its "
                 f"ipc.service_prefix (a rig's is ehas/<rig name>)?")
    names = desc.names()
    name = a.actuator if a.actuator is not None else (names[0] if names else None)
    index = desc.index_of(name) if name is not None else None
    if index is None:
        print(f"py_client: the plant has no actuator {name!r} (it has {names})", file=sys.stderr)
        return 2

    fb_svc = open_with_retry(
        lambda: node.service_builder(iox2.ServiceName.new(a.prefix + "/feedback"))
        .publish_subscribe(FeedbackFrame)
        .open(),
        a.timeout_s,
    )
    ev = open_with_retry(
        lambda: node.service_builder(iox2.ServiceName.new(a.prefix + "/feedback-ready")).event().open(),
        a.timeout_s,
    )
    cmd_svc = open_with_retry(
        lambda: node.service_builder(iox2.ServiceName.new(a.prefix + "/command"))
        .publish_subscribe(CommandFrame)
        .open(),
        a.timeout_s,
    )
    # a buffer of 64 (the service's most, docs/abi.md) so that no tick's flags are lost when
    # this process is scheduled late: every sample received is looked at, the newest answered
    sub = fb_svc.subscriber_builder().buffer_size(64).create()
    listener = ev.listener_builder().create()
    pub = cmd_svc.publisher_builder().create()

    entry_offset = FeedbackFrame.entries.offset + index * ctypes.sizeof(FeedbackEntry)
    seen_status = 0
    others = {}

    def newest():
        """(header, this actuator's entry) of the newest feedback sample, copying only those."""
        nonlocal seen_status
        got = None
        while True:
            s = sub.receive()
            if s is None:
                return got
            frame = s.payload().contents  # a view into shared memory, not a copy
            base = ctypes.addressof(frame)
            header = FeedbackHeader.from_buffer_copy(FeedbackHeader.from_address(base))
            entry = FeedbackEntry.from_buffer_copy(FeedbackEntry.from_address(base + entry_offset))
            seen_status |= entry.status
            got = (header, entry)
            if a.observe_others:
                for i in range(min(header.count, len(frame.entries))):
                    if i != index:
                        e = frame.entries[i]
                        others[i] = {"status": e.status, "current_applied_ma": e.current_applied_ma,
                                     "commands_rejected": e.commands_rejected}

    seq = 0
    first = None
    last = None
    echoes_ok = True
    max_echo = 0
    rejected_before = None
    rejected_flag_seen = False
    answered = set()
    cmd = CommandFrame()
    cmd.header.version = ABI_VERSION
    cmd.header.count = index + 1  # covers this actuator; entries before it stay zero
    deadline = time.monotonic() + a.timeout_s + a.ticks * 0.01
    while len(answered) < a.ticks and time.monotonic() < deadline:
        listener.timed_wait(iox2.Duration.from_millis(100))
        got = newest()
        if got is None:
            continue
        header, entry = got
        if header.tick in answered:
            continue
        answered.add(header.tick)
        if first is None:
            first = (header, entry)
        last = (header, entry)
        if header.command_sequence > seq:
            echoes_ok = False  # the plant echoed a sequence we never sent
        max_echo = max(max_echo, header.command_sequence)
        if seen_status & FB_COMMAND_REJECTED:
            rejected_flag_seen = True
        seq += 1
        cmd.header.sequence = seq
        cmd.header.send_time_ns = now_ns()
        mine = cmd.entries[index]
        mine.flags = 0
        mine.current_ma = a.current_ma
        mine.load_n = 0.0
        mine.lever_input_m = a.lever_input_m
        if seq == a.ticks // 2:
            rejected_before = entry.commands_rejected
            mine.current_ma = math.nan  # an invalid entry: the plant must reject this one alone
        pub.send_copy(cmd)
    out = {
        "actuator": name,
        "index": index,
        "plant_actuators": names,
        "tick_ns": desc.tick_ns,
        "feedback_received": len(answered),
        "commands_sent": seq,
        "max_sequence_echoed": max_echo,
        "echoes_ok": echoes_ok,
        "first_position_m": first[1].position_m if first else None,
        "last_position_m": last[1].position_m if last else None,
        "last_current_applied_ma": last[1].current_applied_ma if last else None,
        "rejected_before": rejected_before,
        "rejected_after": last[1].commands_rejected if last else None,
        "rejected_flag_seen": rejected_flag_seen,
        "feedback_version": last[0].version if last else None,
        "feedback_count": last[0].count if last else None,
        # ABI 3's feedback fields, as the mirror reads them
        "last_valve_opening_1": last[1].valve_opening_1 if last else None,
        "last_valve_opening_2": last[1].valve_opening_2 if last else None,
        "last_rod_position_m": last[1].rod_position_m if last else None,
        "last_reserved2": last[1].reserved2 if last else None,
        "abi_version": ABI_VERSION,
        "type_names": [CommandFrame.type_name(), FeedbackFrame.type_name()],
        "entry_bytes": [ctypes.sizeof(CommandEntry), ctypes.sizeof(FeedbackEntry)],
    }
    if a.observe_others:
        out["others"] = {names[i]: v for i, v in sorted(others.items())}
    print(json.dumps(out))
    return 0 if last is not None else 1


if __name__ == "__main__":
    sys.exit(main())
