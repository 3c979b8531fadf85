"""Reads a PAC recording with the independent Python `mcap` reader and its protobuf decoder;
prints message counts per topic, the metadata, and the decoded contact force as JSON."""

import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    counts, force = {}, []
    for schema, channel, message, decoded in reader.iter_decoded_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.topic == "/plant/out":
            force.append(decoded.force)
    metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
print(json.dumps({"counts": counts, "metadata": metadata, "force": force}))
