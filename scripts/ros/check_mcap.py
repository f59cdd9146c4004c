"""Decode a tagalong MCAP recording with Foxglove's mcap + mcap-ros2-support (the readers
rosbag2 users and Foxglove use) and check that the named topics are there and decode.

Usage: check_mcap.py FILE.mcap TOPIC...
"""

import sys
from collections import Counter

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main() -> int:
    path, topics = sys.argv[1], sys.argv[2:]
    counts = Counter()
    sample = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            sample.setdefault(channel.topic, (schema.name, decoded))
    for topic in sorted(counts):
        print(f"  {topic}: {counts[topic]} ({sample[topic][0]})")
    missing = [t for t in topics if counts[t] == 0]
    if missing:
        print(f"check_mcap: no decodable message on {', '.join(missing)}", file=sys.stderr)
        return 1
    scan = sample.get("/scan", (None, None))[1]
    if scan is not None and len(scan.ranges) == 0:
        print("check_mcap: /scan decoded with no ranges", file=sys.stderr)
        return 1
    cmd = sample.get("/cmd_vel", (None, None))[1]
    if cmd is not None and not hasattr(cmd, "linear"):
        print("check_mcap: /cmd_vel has no linear field", file=sys.stderr)
        return 1
    print(f"check_mcap: {sum(counts.values())} messages decoded")
    return 0


if __name__ == "__main__":
    sys.exit(main())
