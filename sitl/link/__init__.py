"""The LoRa link in simulation: the gateway byte stream (``lora_link``), its pty (``pty``), record/replay (``record``)."""

from sitl.link.lora_link import DroneState, LinkEvent, LinkFaults, LoraLink, SerialScheduler, SlotOutput
from sitl.link.pty import PtyPort
from sitl.link.record import StreamRecorder, read_record, replay, replay_file

__all__ = [
    "DroneState",
    "LinkEvent",
    "LinkFaults",
    "LoraLink",
    "PtyPort",
    "SerialScheduler",
    "SlotOutput",
    "StreamRecorder",
    "read_record",
    "replay",
    "replay_file",
]
