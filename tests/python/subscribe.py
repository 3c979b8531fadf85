"""Subscribes to a run's step outputs (pac/<run>/*/out) like a live tool would, until `--expect`
messages arrived; prints the count per key and the last payload per key (hex) as JSON."""

import argparse
import json
import threading

import zenoh

ap = argparse.ArgumentParser()
ap.add_argument("--run", required=True)
ap.add_argument("--connect", action="append", default=[])
ap.add_argument("--expect", type=int, required=True)
ap.add_argument("--timeout", type=float, default=60.0)
args = ap.parse_args()

conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("connect/endpoints", json.dumps(args.connect))
conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
session = zenoh.open(conf)

counts, last, lock, done = {}, {}, threading.Lock(), threading.Event()


def on_sample(sample):
    key = str(sample.key_expr)
    with lock:
        counts[key] = counts.get(key, 0) + 1
        last[key] = sample.payload.to_bytes().hex()
        if sum(counts.values()) >= args.expect:
            done.set()


sub = session.declare_subscriber(f"pac/{args.run}/*/out", on_sample)
# Tell the test the subscription is declared (the publisher waits for it on its own).
print("subscribed", flush=True)
done.wait(args.timeout)
with lock:
    print(json.dumps({"counts": counts, "last": last}), flush=True)
session.close()
