"""Copy a time window and some topics of a bag into a new, zstd-compressed one (small sample bags).

    python -m imp_ros.bag.trim SRC DST --topics /skin/taxels /ground_truth/objects --start 2 --duration 6
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from imp_ros.bag.reader import open_bag
from imp_ros.bag.writer import RunBagWriter


class TrimError(ValueError):
    """A topic not in the bag, or a window that holds nothing."""


def trim(source: Path, target: Path, topics: list[str], start: float = 0.0, duration: float = math.inf) -> int:
    """Copy ``topics`` of ``source`` from ``start`` [s] after its first message for ``duration`` [s]
    into ``target`` (raw CDR, timestamps kept); the number of messages copied."""
    with open_bag(source) as reader:
        known = {c.topic for c in reader.connections}
        missing = sorted(set(topics) - known)
        if missing:
            raise TrimError(f"topics {missing} are not in {source}; it has {sorted(known)}")
        begin = reader.start_time + int(start * 1e9)
        end = reader.end_time + 1 if math.isinf(duration) else begin + int(duration * 1e9)
        connections = [c for c in reader.connections if c.topic in topics]
        writer = RunBagWriter(target, compress=True)
        writer.open()
        try:
            out = {c.id: writer.add_topic(c.topic, c.msgtype) for c in connections}
            copied = 0
            for connection, timestamp, raw in reader.messages(connections=connections, start=begin, stop=end):
                writer.write(out[connection.id], timestamp, raw)
                copied += 1
        finally:
            writer.close()
    if copied == 0:
        raise TrimError(f"no message of {topics} between {start} s and {start + duration} s of {source}")
    return copied


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("source", type=Path)
    parser.add_argument("target", type=Path)
    parser.add_argument("--topics", nargs="+", required=True)
    parser.add_argument("--start", type=float, default=0.0, help="s after the bag's first message")
    parser.add_argument("--duration", type=float, default=math.inf, help="s")
    args = parser.parse_args(argv)
    try:
        print(f"{trim(args.source, args.target, args.topics, args.start, args.duration)} messages -> {args.target}")
    except TrimError as error:
        raise SystemExit(f"trim: {error}") from None


if __name__ == "__main__":
    main()
