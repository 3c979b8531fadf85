"""The PAC controller participant in Python: proof that the wire format serves other tools.

It speaks the same protocol as the Rust `controller` binary (pac/v1/pac.proto, keys under
pac/<run>/) using only eclipse-zenoh and protobuf; the message classes are built from the
FileDescriptorSet that `orchestrator schema --out FILE` writes.
"""

import argparse
import queue
import socket
import sys
import time
import tomllib

import zenoh
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PROTOCOL_VERSION = 5
# The orchestrator takes its copies of our outputs in batches of at most this many steps.
COPY_BATCH = 64


def message_classes(descriptor_path):
    fds = descriptor_pb2.FileDescriptorSet.FromString(open(descriptor_path, "rb").read())
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    names = ["Envelope", "Instantiate", "Ready", "Control", "PlantOutput", "ObserverOutput", "ControllerOutput", "Failure",
             "OutputCopies", "StepCopy", "StepBundle"]
    return {n: message_factory.GetMessageClass(pool.FindMessageTypeByName("pac.v1." + n)) for n in names}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", default="default")
    ap.add_argument("--connect", action="append", default=[])
    ap.add_argument("--descriptor", required=True)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--low-latency-transport", action="store_true")
    ap.add_argument("--queued-transport", action="store_true")  # the default; still accepted
    args = ap.parse_args()
    pb = message_classes(args.descriptor)
    run = args.run

    # The same transport settings as the Rust participants (queued unless asked otherwise).
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    if args.low_latency_transport:
        conf.insert_json5("transport/unicast/lowlatency", "true")
        conf.insert_json5("transport/unicast/qos/enabled", "false")
    conf.insert_json5("scouting/gossip/autoconnect_strategy", '"greater-zid"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", str(args.connect).replace("'", '"'))
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    session = zenoh.open(conf)

    inbox = queue.Queue()
    pending = {}
    live = set()

    def on_data(sample):
        inbox.put(("data", str(sample.key_expr), bytes(sample.payload.to_bytes())))

    def on_token(sample):
        inbox.put(("token", str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    key = lambda *parts: "/".join(["pac", run, *parts])
    subs = [session.declare_subscriber(k, on_data) for k in [
        key("controller", "instantiate"), key("control"), key("observer", "step")]]
    subs.append(session.liveliness().declare_subscriber(key("subscribed", "*"), on_token, history=True))

    def absorb(block, deadline):
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError("timed out")
        try:
            kind, k, value = inbox.get(block, left if block else None)
        except queue.Empty:
            return False
        if kind == "token":
            (live.add if value else live.discard)(k)
        elif k == key("observer", "step"):
            # The observer's bundle: its zhat_k and the plant's y_k it forwards, each filed
            # under its producer's out key.
            names = {1: "plant", 2: "observer", 3: "controller"}
            for item in pb["StepBundle"].FromString(value).items:
                pending.setdefault(key(names[item.role], "out"), []).append(item.message)
        else:
            if k == key("control"):
                c = pb["Control"].FromString(value)
                if c.command == 2:  # TERMINATE
                    raise SystemExit(0 if not c.reason else 1)
            pending.setdefault(k, []).append(value)
        return True

    def next_on(k, what):
        deadline = time.monotonic() + args.timeout
        while not pending.get(k):
            try:
                absorb(True, deadline)
            except TimeoutError:
                sys.exit(f"python controller: timed out waiting for {what}")
        return pending[k].pop(0)

    # Every message carries the run's envelope as its Zenoh attachment; receivers drop the rest.
    envelope = pb["Envelope"](protocol_version=PROTOCOL_VERSION, run_id=run).SerializeToString()
    put = lambda k, payload: session.put(k, payload, attachment=envelope)
    alive = session.liveliness().declare_token(key("alive", "controller", str(session.zid())))
    inst = pb["Instantiate"].FromString(next_on(key("controller", "instantiate"), "the instantiation"))
    if inst.protocol_version != PROTOCOL_VERSION:
        sys.exit(f"python controller: orchestrator speaks protocol {inst.protocol_version}")
    scenario = tomllib.loads(inst.scenario_toml)
    gain = list(inst.controller.k)
    h = scenario["simulation"]["step"]
    n = round(scenario["simulation"]["duration"] / h)
    target = scenario["controller"]["target_force"]

    subscribed = session.liveliness().declare_token(key("subscribed", "controller"))
    deadline = time.monotonic() + args.timeout
    for role in ["plant", "observer", "orchestrator"]:
        while key("subscribed", role) not in live:
            absorb(True, deadline)
    ready = pb["Ready"](role=3, protocol_version=PROTOCOL_VERSION, host=socket.gethostname())
    put(key("controller", "ready"), ready.SerializeToString())

    # Wait for START, answering a repeated Instantiate with Ready again.
    while True:
        while not pending.get(key("control")) and not pending.get(key("controller", "instantiate")):
            absorb(True, deadline)
        if pending.get(key("controller", "instantiate")):
            pending[key("controller", "instantiate")].clear()
            put(key("controller", "ready"), ready.SerializeToString())
        if pending.get(key("control")):
            c = pb["Control"].FromString(pending[key("control")].pop(0))
            if c.command == 1:
                break

    # The control law of controller/src/lib.rs: trapezoidal integrator, u = 0 - K·[zhat; w].
    # Each u_k goes to the plant in a bundle on controller/step; the orchestrator's copy goes
    # in a batch on controller/copies (this participant steps fast enough that it needs no timer
    # for a batch's age).
    w, last_y = 0.0, 0.0
    copies = []
    for k in range(n + 1):
        est = pb["ObserverOutput"].FromString(next_on(key("observer", "out"), "zhat_k"))
        plant = pb["PlantOutput"].FromString(next_on(key("plant", "out"), "y_k"))
        assert est.step == k and plant.step == k, (est.step, plant.step, k)
        y = plant.force
        if k > 0:
            w = w + h * (target - 0.5 * (last_y + y))
        z = list(est.estimate) + [w]
        dot = 0.0
        for g, x in zip(gain, z):
            dot += g * x
        u = 0.0 - dot
        out = pb["ControllerOutput"](step=k, t=k * h, actuation=u, integral=w)
        # u_k goes around the loop to the plant (which forwards it to the observer).
        bundle = pb["StepBundle"](items=[pb["StepCopy"](role=3, message=out.SerializeToString())])
        put(key("controller", "step"), bundle.SerializeToString())
        copies.append(pb["StepCopy"](role=3, message=out.SerializeToString()))
        if len(copies) == COPY_BATCH or k == n:
            put(key("controller", "copies"), pb["OutputCopies"](copies=copies).SerializeToString())
            copies = []
        last_y = y

    # Stay until the orchestrator ends the run.
    deadline = time.monotonic() + args.timeout
    try:
        while True:
            absorb(True, deadline)
    except SystemExit as e:
        session.close()
        raise
    except TimeoutError:
        sys.exit("python controller: no terminate from the orchestrator")


if __name__ == "__main__":
    main()
