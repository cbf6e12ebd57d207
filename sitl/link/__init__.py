"""The LoRa link in simulation: the gateway byte stream (``lora_link``), its pty (``pty``),
record/replay (``record``) and the ``sitl run`` slot sink that ties them together (``sink``)."""

from sitl.link.lora_link import DroneState, LinkEvent, LinkFaults, LoraLink, SerialScheduler, SlotOutput
from sitl.link.pty import PtyPort
from sitl.link.record import StreamRecorder, chunks_from_run_record, read_record, replay, replay_file
from sitl.link.sink import LoraSink

__all__ = [
    "DroneState",
    "LinkEvent",
    "LinkFaults",
    "LoraLink",
    "LoraSink",
    "PtyPort",
    "SerialScheduler",
    "SlotOutput",
    "StreamRecorder",
    "chunks_from_run_record",
    "read_record",
    "replay",
    "replay_file",
]
