"""Reads a recording whose writer was killed (no summary, no footer) with the Python `mcap`
stream reader: prints how many messages per topic were recovered and the last step."""

import json
import sys

from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

counts, topics = {}, {}
try:
    with open(sys.argv[1], "rb") as f:
        for record in StreamReader(f, skip_magic=False).records:
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message):
                t = topics.get(record.channel_id, "?")
                counts[t] = counts.get(t, 0) + 1
except Exception as e:  # the torn end of the file
    print(json.dumps({"counts": counts, "stopped": str(e)}))
    sys.exit(0)
print(json.dumps({"counts": counts, "stopped": ""}))
