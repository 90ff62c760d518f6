#!/usr/bin/env python3
"""A foreign (Python) client of the ehas-hil plant, using iceoryx2==0.10.0 from PyPI.

It opens the plant's services with the ctypes mirrors of tools/ehas_hil_abi.py, drives the
actuator with a constant current for a number of ticks, sends one invalid command (NaN), and
prints a JSON summary: what it sent, what the plant echoed, how the position moved. The
integration test tests/python_client.rs runs it against a live plant.

    python3 tools/py_client.py --prefix ehas/gt-fuel --iox-config hil-config/iceoryx2.toml
"""
import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import iceoryx2 as iox2  # noqa: E402
from ehas_hil_abi import ABI_VERSION, FB_COMMAND_REJECTED, Command, Feedback  # noqa: E402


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


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--prefix", default="ehas/gt-fuel")
    ap.add_argument("--iox-config", default="hil-config/iceoryx2.toml")
    ap.add_argument("--current-ma", type=float, default=3.0)
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--timeout-s", type=float, default=10.0)
    a = ap.parse_args()

    iox2.set_log_level(iox2.LogLevel.Warn)
    cfg = iox2.config.from_file(iox2.FilePath.new(a.iox_config))
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("py-client"))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .config(cfg)
        .create(iox2.ServiceType.Ipc)
    )
    fb_svc = open_with_retry(
        lambda: node.service_builder(iox2.ServiceName.new(a.prefix + "/feedback")).publish_subscribe(Feedback).open(),
        a.timeout_s,
    )
    ev = open_with_retry(
        lambda: node.service_builder(iox2.ServiceName.new(a.prefix + "/feedback-ready")).event().open(), a.timeout_s
    )
    cmd_svc = open_with_retry(
        lambda: node.service_builder(iox2.ServiceName.new(a.prefix + "/command")).publish_subscribe(Command).open(),
        a.timeout_s,
    )
    # a buffer of 64 (the service's most, see README) so that no tick's flags are lost when
    # this process is scheduled late: every sample received is looked at, the newest answered
    sub = fb_svc.subscriber_builder().buffer_size(64).create()
    listener = ev.listener_builder().create()
    pub = cmd_svc.publisher_builder().create()

    seen_status = 0

    def newest():
        nonlocal seen_status
        fb = None
        while True:
            s = sub.receive()
            if s is None:
                return fb
            fb = Feedback.from_buffer_copy(s.payload().contents)
            seen_status |= fb.status

    seq = 0
    first = None
    last = None
    echoes_ok = True
    max_echo = 0
    rejected_before = None
    rejected_flag_seen = False
    answered = set()
    deadline = time.monotonic() + a.timeout_s + a.ticks * 0.01
    while len(answered) < a.ticks and time.monotonic() < deadline:
        listener.timed_wait(iox2.Duration.from_millis(100))
        fb = newest()
        if fb is None or fb.tick in answered:
            continue
        answered.add(fb.tick)
        if first is None:
            first = fb
        last = fb
        if fb.command_sequence > seq:
            echoes_ok = False  # the plant echoed a sequence we never sent
        max_echo = max(max_echo, fb.command_sequence)
        if seen_status & FB_COMMAND_REJECTED:
            rejected_flag_seen = True
        seq += 1
        c = Command(version=ABI_VERSION, flags=0, sequence=seq, send_time_ns=now_ns(),
                    current_ma=a.current_ma, load_n=0.0, supply_pa=0.0, return_pa=0.0)
        if seq == a.ticks // 2:
            rejected_before = fb.commands_rejected
            c.current_ma = math.nan  # an invalid command: the plant must reject and count it
        pub.send_copy(c)
    out = {
        "feedback_received": len(answered),
        "commands_sent": seq,
        "max_sequence_echoed": max_echo,
        "echoes_ok": echoes_ok,
        "first_position_m": first.position_m if first else None,
        "last_position_m": last.position_m if last else None,
        "last_current_applied_ma": last.current_applied_ma if last else None,
        "rejected_before": rejected_before,
        "rejected_after": last.commands_rejected if last else None,
        "rejected_flag_seen": rejected_flag_seen,
        "feedback_version": last.version if last else None,
    }
    print(json.dumps(out))
    return 0 if last is not None else 1


if __name__ == "__main__":
    sys.exit(main())
