"""Raw expedited-SDO frames the bench sends without canopen's client (bus scans before a Network exists)."""

from __future__ import annotations

import struct

from .objects import DEVICE_TYPE

_INITIATE_UPLOAD = 0x40  # ccs = 2: initiate upload request


def upload_request(index: int, subindex: int = 0) -> bytes:
    """The 8 data bytes of an SDO initiate-upload request for ``index:subindex``."""
    return struct.pack("<BHB4x", _INITIATE_UPLOAD, index, subindex)


UPLOAD_DEVICE_TYPE = upload_request(DEVICE_TYPE)  # every CANopen node has 0x1000: a presence check
