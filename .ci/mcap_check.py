"""An independent reader of an eyecatch log: the official Python `mcap` package lists its
channels and message counts, and checks what every log must have."""

import json
import sys
from collections import Counter

from mcap.reader import make_reader


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counts = Counter()
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            if channel.topic == "/sim/scene":
                # A foxglove.SceneUpdate: the hand's and the ball's entities.
                ids = [e["id"] for e in json.loads(message.data)["entities"]]
                assert ids == ["hand", "ball"], ids
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    for channel in sorted(summary.channels.values(), key=lambda c: c.topic):
        schema = summary.schemas.get(channel.schema_id)
        print(f"{channel.topic:32} {counts[channel.topic]:7} messages  "
              f"{schema.name if schema else '-'} ({channel.message_encoding})")
    meta = metadata.get("eyecatch", {})
    print("log format", meta.get("log_format"), "eyecatch", meta.get("eyecatch_version"),
          "source", meta.get("source_hash"))
    stats = summary.statistics
    ticks = counts["/eyecatch/tick/inputs"]
    assert meta.get("log_format") == "8", meta
    assert ticks > 0 and ticks == counts["/eyecatch/tick/outputs"] == counts["/eyecatch/tick"], counts
    assert counts["/eyecatch/config"] == 1, counts
    scene = [c for c in summary.channels.values() if c.topic == "/sim/scene"]
    assert len(scene) == 1 and summary.schemas[scene[0].schema_id].name == "foxglove.SceneUpdate", scene
    assert scene[0].message_encoding == "json", scene
    assert stats.message_count == sum(counts.values()), (stats.message_count, counts)
    print(f"ok: {ticks} ticks, {stats.message_count} messages in {stats.chunk_count} chunks")


if __name__ == "__main__":
    main(sys.argv[1])
