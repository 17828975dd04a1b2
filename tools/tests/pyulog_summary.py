"""Reads ULog files with pyulog (PX4's reader, independent of ours) and prints what the Rust tests
check, as one JSON object: {path: {topics: {name: {count, fields, t0_us, t1_us, last, max}}, info,
params, dropouts_ms, messages, corrupt}}. `last` is each field's last value, `max` its largest
finite absolute value. Exit status 3 when pyulog is missing (the test says how to install it)."""
import json
import math
import sys

try:
    from pyulog import ULog
except ImportError as e:  # the Rust test turns this into a failure naming the fix
    print(f"pyulog is not installed: {e}", file=sys.stderr)
    sys.exit(3)


def num(v):
    v = float(v)
    return v if math.isfinite(v) else None


def summary(path):
    log = ULog(path)
    topics = {}
    for d in log.data_list:
        name = d.name if d.multi_id == 0 else f"{d.name}.{d.multi_id}"
        fields = [f.field_name for f in d.field_data]
        ts = d.data["timestamp"]
        increasing = bool(all(ts[i] < ts[i + 1] for i in range(len(ts) - 1)))
        topics[name] = {
            "count": int(len(ts)),
            "fields": fields,
            "t0_us": int(ts[0]),
            "t1_us": int(ts[-1]),
            "increasing": increasing,
            "last": {f: num(d.data[f][-1]) for f in fields},
            "max": {
                f: max((abs(float(x)) for x in d.data[f] if math.isfinite(float(x))), default=None)
                for f in fields
            },
        }
    info = {k: (v if isinstance(v, (str, int, float)) else repr(v)) for k, v in log.msg_info_dict.items()}
    return {
        "topics": topics,
        "info": info,
        "params": {k: float(v) for k, v in log.initial_parameters.items()},
        "dropouts_ms": [int(o.duration) for o in log.dropouts],
        "messages": [m.message for m in log.logged_messages],
        "corrupt": bool(log.file_corruption),
    }


print(json.dumps({p: summary(p) for p in sys.argv[1:]}))
