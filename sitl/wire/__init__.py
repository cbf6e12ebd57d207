"""The wire protocol (``codec``) and the Python twins of the gateway firmware (``gateways``)."""

from sitl.wire.codec import (
    Beacon,
    Frame,
    FrameDecoder,
    FrameError,
    RelayedReport,
    Report,
    decode_beacon,
    decode_frame,
    encode_beacon,
    encode_frame,
    encode_relayed_report,
    encode_report,
)

__all__ = [
    "Beacon",
    "Frame",
    "FrameDecoder",
    "FrameError",
    "RelayedReport",
    "Report",
    "decode_beacon",
    "decode_frame",
    "encode_beacon",
    "encode_frame",
    "encode_relayed_report",
    "encode_report",
]
