"""``xyc bag recover BAG --out DIR``: a complete, indexed bag of whatever survived of a damaged
one (a recorder killed before it closed its file, a disk that filled, a file cut or
corrupted).

The records of the damaged ``.mcap`` are read in file order up to the first damage (the end
of a file cut short, a chunk whose CRC fails, a record that cannot be parsed); every message
before it is written, bytes unchanged, with its log time, into a new bag written by the
recorder's own writer (:class:`~xy_contour_control.ros.bag_writer.BagWriter`: the same
schemas, QoS, chunking, summary, footer and ``metadata.yaml``, with the run's params file and
run id recovered from the bag's ``/xy/config``). The new bag scores as the run it holds: as
``truncated`` when the run-end marker was lost, ``aborted``/``tripped``/``complete`` when it
survived.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from xy_interfaces_py import contract
from xy_interfaces_py.errors import BagError, InputError

from .bag_reader import Reading, mcap_file, records


@dataclass
class Recovered:
    """What :func:`recover` wrote: message counts per topic and why reading stopped."""

    bag: Path
    counts: dict[str, int]
    problem: str


def recover(source: str | Path, out: str | Path) -> Recovered:
    """Write a new bag at ``out`` (must not exist) of the messages ``source`` holds before
    its first damage; BagError when there is nothing to recover."""
    from mcap.records import Channel, Message
    from rclpy.serialization import deserialize_message

    from xy_interfaces_py.ros import messages as ros_messages

    from ..ros.bag_writer import BagWriter

    file = mcap_file(source)
    target = Path(out)
    if target.exists():
        raise InputError(f"{target} exists already; choose a new --out")
    kept: list[tuple[str, int, bytes]] = []
    channels: dict[int, str] = {}
    reading = Reading()
    for record in records(file, reading):
        if isinstance(record, Channel):
            if record.topic not in contract.RECORDED_TOPICS:
                raise BagError(f"{file} records {record.topic}, which no xy-contour run "
                               "records: not a bag of this project")
            channels[record.id] = record.topic
        elif isinstance(record, Message) and record.channel_id in channels:
            kept.append((channels[record.channel_id], record.log_time, bytes(record.data)))
    problem = reading.problem or "none: the file was complete"
    configs = [data for topic, _, data in kept if topic == contract.CONFIG]
    if not configs:
        raise BagError(f"{file}: nothing to recover: no /xy/config before the damage "
                       f"({problem})")
    run_id, params = contract.read_tagged(deserialize_message(
        configs[0], ros_messages.message_type(contract.CONFIG)))
    depths = {t: ros_messages.qos_for(t).depth for t in contract.RECORDED_TOPICS}
    writer = BagWriter(target, depths, params, run_id or "")
    counts: dict[str, int] = {}
    try:
        for topic, log_time, data in kept:
            writer.write(topic, log_time, data)
            counts[topic] = counts.get(topic, 0) + 1
    finally:
        writer.close()
    return Recovered(target, counts, problem)
