"""A rogue peer: publishes traffic that is not the run's own on the run's keys, once it started.

Kinds, each once on every key given:
  garbage      - random bytes without an envelope (not a PAC peer at all)
  old-version  - a well-formed message under an envelope of protocol version 1
  other-run    - a well-formed message under an envelope of another run id
  bad-payload  - garbage under the run's own envelope (a peer that copied it); only on --bad-keys
Prints what it sent as JSON on stdout.
"""

import argparse
import json
import sys
import threading

import zenoh
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

# The run's protocol version (protocol::wire::PROTOCOL_VERSION); version 1 is the old one.
PROTOCOL_VERSION = 5


def classes(path):
    fds = descriptor_pb2.FileDescriptorSet.FromString(open(path, "rb").read())
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    get = lambda n: message_factory.GetMessageClass(pool.FindMessageTypeByName("pac.v1." + n))
    return get("Envelope"), get("PlantOutput")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", required=True)
    ap.add_argument("--connect", required=True)
    ap.add_argument("--descriptor", required=True)
    ap.add_argument("--keys", nargs="+", required=True)
    ap.add_argument("--bad-keys", nargs="*", default=[])
    ap.add_argument("--timeout", type=float, default=30.0)
    args = ap.parse_args()
    Envelope, PlantOutput = classes(args.descriptor)

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/gossip/autoconnect_strategy", '"greater-zid"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    session = zenoh.open(conf)

    # Wait until the run is stepping (the plant's `started` token), then until each key has
    # a subscriber, so that every message sent is delivered.
    started = threading.Event()
    token = session.liveliness().declare_subscriber(
        f"pac/{args.run}/started/plant", lambda s: started.set(), history=True)
    if not started.wait(args.timeout):
        sys.exit("rogue: the run never started")
    publishers, listeners = {}, []
    for k in sorted(set(args.keys) | set(args.bad_keys)):
        p = session.declare_publisher(k)
        matched = threading.Event()
        listeners.append(p.declare_matching_listener(
            lambda status, m=matched: m.set() if status.matching else None))
        if not (p.matching_status.matching or matched.wait(args.timeout)):
            sys.exit(f"rogue: nobody subscribes {k}")
        publishers[k] = p

    message = PlantOutput(step=3, t=0.003, position=0.25, stiffness=3600.0, force=1.0,
                          state=[0.0, 0.0, 0.0, 0.0]).SerializeToString()
    old = Envelope(protocol_version=1, run_id=args.run).SerializeToString()
    other = Envelope(protocol_version=PROTOCOL_VERSION, run_id=args.run + "-other").SerializeToString()
    ours = Envelope(protocol_version=PROTOCOL_VERSION, run_id=args.run).SerializeToString()
    sent = {"garbage": 0, "old-version": 0, "other-run": 0, "bad-payload": 0}
    for k in args.keys:
        publishers[k].put(b"\xff\x00garbage\x17")
        sent["garbage"] += 1
        publishers[k].put(message, attachment=old)
        sent["old-version"] += 1
        publishers[k].put(message, attachment=other)
        sent["other-run"] += 1
    for k in args.bad_keys:
        publishers[k].put(b"\xff\xff\xff\xff", attachment=ours)
        sent["bad-payload"] += 1
    print(json.dumps(sent), flush=True)
    session.close()


if __name__ == "__main__":
    main()
