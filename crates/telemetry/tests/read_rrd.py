"""Summarises an .rrd file as JSON for the Rust tests of mantis-telemetry.

Output: {"/entity/path": {"rows": N, "sim_time_ns": [...] | null, "has_log_time": bool,
          "columns": {"Archetype:field": [row values]}}}. Per-row values are the Arrow
values as Python lists; long lists (image buffers) are summarised as
{"len": n, "sum": s, "head": [...]} so the output stays small.
"""

import json
import sys

import pyarrow as pa
from rerun.experimental import RrdReader

CONTROL = "rerun.controls.RowId"
TIMELINES = ("log_time", "log_tick", "sim_time")


def summarise(value):
    if isinstance(value, (bytes, bytearray)):
        value = list(value)
    if isinstance(value, list):
        flat = value
        if len(flat) == 1 and isinstance(flat[0], (list, bytes, bytearray)):
            inner = summarise(flat[0])
            return [inner]
        if len(flat) > 64 and all(isinstance(v, (int, float)) for v in flat):
            return {"len": len(flat), "sum": float(sum(flat)), "head": flat[:8]}
        return [summarise(v) for v in flat]
    return value


def main(path):
    out = {}
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        entity = str(chunk.entity_path)
        entry = out.setdefault(
            entity, {"rows": 0, "sim_time_ns": None, "has_log_time": False, "columns": {}}
        )
        entry["rows"] += chunk.num_rows
        names = batch.schema.names
        if "log_time" in names:
            entry["has_log_time"] = True
        if "sim_time" in names:
            times = batch.column("sim_time").cast(pa.int64()).to_pylist()
            entry["sim_time_ns"] = (entry["sim_time_ns"] or []) + times
        for name in names:
            if name == CONTROL or name in TIMELINES:
                continue
            values = [summarise(v) for v in batch.column(name).to_pylist()]
            entry["columns"].setdefault(name, []).extend(values)
    json.dump(out, sys.stdout, default=str)


if __name__ == "__main__":
    main(sys.argv[1])
