#!/usr/bin/env python3
"""Check an MCAP export of ehas-hil (`ehas-hil export --mcap`, `replay --resimulate --mcap`)
with the PyPI packages ``mcap`` and ``jsonschema`` (tools/requirements.txt).

    mcap_check.py OUT.mcap [--csv INSPECT.csv]

Reads every message with ``mcap``, validates it against its channel's JSON schema (draft 7,
``jsonschema``), counts messages per topic and, with ``--csv`` (the CSV of ``inspect --csv`` or
``replay --resimulate --csv`` of the same frames), compares every value the CSV has with the
message of the same tick, actuator and field, exactly (JSON null stands for NaN and the
infinities). Prints one JSON object: counts, schemas, metadata and attachment names, the
number of values compared and the first mismatches. Exit 0 when every message validates and
every value matches, 1 otherwise.
"""
import argparse
import csv
import json
import math
import sys

from jsonschema import Draft7Validator
from mcap.reader import make_reader

# CSV column -> (stream, field): stream is a plant topic, or "command"/"feedback" for the
# actuator's own topic /actuators/<name>/<stream>.
PLANT = {
    "t_s": ("/timing", "t_s"),
    "wake_late_us": ("/timing", "wake_late_us"),
    "compute_us": ("/timing", "compute_us"),
    "receive_us": ("/timing", "receive_us"),
    "step_us": ("/timing", "step_us"),
    "publish_us": ("/timing", "publish_us"),
    "missed_before": ("/timing", "missed_before"),
    "miss_cause": ("/timing", "miss_cause"),
    "published": ("/timing", "published"),
    "deadline_ns": ("/timing", "deadline_ns"),
    "plant_rx": ("/command", "rx"),
    "commands_drained": ("/command", "commands_drained"),
    "cmd_sequence": ("/command", "sequence"),
    "cmd_send_time_ns": ("/command", "send_time_ns"),
    "fb_command_sequence": ("/feedback", "command_sequence"),
    "plant_status": ("/feedback", "status"),
    "deadline_misses_total": ("/feedback", "deadline_misses"),
}
# The actuator columns the rule below does not cover (the entry fields of the ABI follow the
# rule, so a field added in src/wire/layout.rs needs no line here).
ACTUATOR = {
    "rx": ("command", "rx"),
    "fb_load_n": ("feedback", "load_n"),
    "status": ("feedback", "status"),
    "fault_mask": ("feedback", "fault_mask"),
    "commands_rejected_total": ("feedback", "commands_rejected"),
}


def actuator_field(col):
    """(stream, field) of an actuator column: `cmd_X` is the command entry's X, `applied_X`
    the command message's applied_X, anything else the feedback entry's field of that name."""
    if col in ACTUATOR:
        return ACTUATOR[col]
    if col.startswith("cmd_"):
        return ("command", col[len("cmd_"):])
    if col.startswith("applied_"):
        return ("command", col)
    return ("feedback", col)


CODES = {"none": 0, "applied": 1, "rejected": 2, "late_wakeup": 1, "compute_overrun": 2}
SKIPPED = {"tick", "actuator", "stale"}  # keys, and a flag derived from status


def cell_value(text):
    """A CSV cell as a number (names of rx and miss causes as their codes)."""
    if text in CODES:
        return CODES[text]
    try:
        return int(text)
    except ValueError:
        return float(text)


def same(csv_v, msg_v):
    if msg_v is None:
        return isinstance(csv_v, float) and not math.isfinite(csv_v)
    if isinstance(csv_v, float) or isinstance(msg_v, float):
        return float(csv_v) == float(msg_v)
    return csv_v == msg_v


def read(path):
    counts, by_key, invalid, schemas = {}, {}, [], {}
    validators = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = channel.topic
            if channel.id not in validators:
                if channel.message_encoding != "json" or schema.encoding != "jsonschema":
                    invalid.append(f"{topic}: encodings {channel.message_encoding}/{schema.encoding}")
                s = json.loads(schema.data)
                Draft7Validator.check_schema(s)
                validators[channel.id] = Draft7Validator(s)
                schemas[topic] = schema.name
            m = json.loads(message.data)
            errs = list(validators[channel.id].iter_errors(m))
            if errs and len(invalid) < 10:
                invalid.append(f"{topic} tick {m.get('tick')}: {errs[0].message}")
            counts[topic] = counts.get(topic, 0) + 1
            by_key[(topic, m["tick"])] = m
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = {a.name: a.data.decode("utf-8") for a in reader.iter_attachments()}
    return counts, by_key, invalid, schemas, metadata, attachments, summary


def compare(rows, by_key):
    compared, mismatches = 0, []
    for row in rows:
        tick = int(row["tick"])
        name = row["actuator"]
        for col, text in row.items():
            if col in SKIPPED or text == "":
                continue
            if col in PLANT:
                topic, field = PLANT[col]
            else:
                stream, field = actuator_field(col)
                topic = f"/actuators/{name}/{stream}"
            m = by_key.get((topic, tick))
            if m is None:
                mismatches.append(f"{topic}: no message for tick {tick}")
                continue
            if field not in m:
                mismatches.append(f"CSV column {col} has no MCAP field ({topic} {field})")
                continue
            compared += 1
            if not same(cell_value(text), m.get(field)):
                mismatches.append(f"{topic} tick {tick} {field}: csv {text}, mcap {m.get(field)!r}")
            if len(mismatches) >= 10:
                return compared, mismatches
    return compared, mismatches


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mcap")
    ap.add_argument("--csv")
    a = ap.parse_args()
    counts, by_key, invalid, schemas, metadata, attachments, summary = read(a.mcap)
    compared, mismatches = 0, []
    if a.csv:
        with open(a.csv, newline="") as f:
            compared, mismatches = compare(csv.DictReader(f), by_key)
    out = {
        "messages": counts,
        "schemas": schemas,
        "invalid": invalid,
        "compared": compared,
        "mismatches": mismatches,
        "metadata": metadata,
        "attachments": attachments,
        "summary_channels": len(summary.channels) if summary else 0,
    }
    print(json.dumps(out))
    return 0 if not invalid and not mismatches else 1


if __name__ == "__main__":
    sys.exit(main())
