"""Reads a PAC recording with the independent Python `mcap` reader and its protobuf and ROS 2
decoders; prints message counts per topic, the metadata, the attachments' names, the decoded
contact force, the 3D view's entity ids and frames, and the URDF's first line, as JSON."""

import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory(), Ros2DecoderFactory()])
    counts, force, entities, frames, urdf = {}, [], set(), set(), ""
    for schema, channel, message, decoded in reader.iter_decoded_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.topic == "/plant/out":
            force.append(decoded.force)
        elif channel.topic == "/scene":
            entities.update(e.id for e in decoded.entities)
        elif channel.topic == "/tf":
            frames.update(t.child_frame_id for t in decoded.transforms)
        elif channel.topic == "/robot_description":
            urdf = decoded.data
    metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    attachments = [a.name for a in reader.iter_attachments()]
print(json.dumps({
    "counts": counts,
    "metadata": metadata,
    "attachments": attachments,
    "force": force,
    "entities": sorted(entities),
    "frames": sorted(frames),
    "urdf": urdf.splitlines()[1] if urdf else "",
}))
