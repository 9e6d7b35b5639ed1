"""Component metadata from the vehicle, as QGroundControl's ComponentInformationManager gets
it: MAV_CMD_REQUEST_MESSAGE for COMPONENT_METADATA (397, what PX4 main streams; the older
COMPONENT_INFORMATION 395 is no longer in the dialect), then the general metadata file at its
``mftp://`` URI over MAVLink FTP, then the parameter metadata file (metadataTypes entry of
type 1) it points at. Both xz-compressed JSON.

CRCs are checked as PX4 computes them (``voliro_core.mavlink.crc``): COMPONENT_METADATA's
file_crc is the CRC of the general file's uncompressed JSON; the general file's ``fileCrc`` is
the CRC of the parameter file as downloaded. The parameter document is cached per vehicle
and general URI + CRC (QGC's cache key), so an unchanged vehicle is not downloaded again.
"""

from __future__ import annotations

import json
import lzma
import time
from dataclasses import dataclass
from typing import Any

from voliro_core.mavlink.crc import mavlink_crc32

from voliro_gcs.link.errors import FtpError, LinkError, MetadataError
from voliro_gcs.link.ftp import FtpClient, mftp_path
from voliro_gcs.link.transport import MavlinkTransport, mavlink

COMP_METADATA_TYPE_PARAMETER = 1
METADATA_WAIT_S = 2.0
MAX_JSON_BYTES = 32 * 1024 * 1024  # decompressed; a PX4 parameters.json is ~1 MB


@dataclass(frozen=True)
class ParameterMetadataFile:
    """The vehicle's parameter metadata document and where it came from."""

    document: dict[str, Any]  # PX4's parameters.json, not yet checked against the schema
    general_uri: str
    general_crc: int
    uri: str
    crc: int | None  # the general file's fileCrc for it (None when it lists none)


def decompress(data: bytes, what: str) -> bytes:
    """``data`` as is, or xz-decompressed when it is an xz stream (PX4 ships .json.xz)."""
    if not data.startswith(b"\xfd7zXZ\x00"):
        return data
    dec = lzma.LZMADecompressor(format=lzma.FORMAT_XZ)
    try:
        out = dec.decompress(data, max_length=MAX_JSON_BYTES)
    except lzma.LZMAError as exc:
        raise MetadataError(f"{what} is not valid xz: {exc}") from None
    if not dec.eof:
        raise MetadataError(f"{what} is truncated or larger than {MAX_JSON_BYTES} bytes")
    return out


def _json(data: bytes, what: str) -> dict[str, Any]:
    try:
        doc = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MetadataError(f"{what} is not JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise MetadataError(f"{what} is not a JSON object")
    return doc


class ComponentMetadataClient:
    """Fetches the vehicle's parameter metadata; ``MetadataError`` when it offers none."""

    def __init__(self, transport: MavlinkTransport) -> None:
        self.transport = transport
        self.ftp = FtpClient(transport)
        self._cache: dict[tuple[int, int, str, int], ParameterMetadataFile] = {}

    async def _component_metadata(self, timeout_s: float) -> Any:
        tr = self.transport
        sysid, compid = tr.target()
        with tr.subscription(lambda m: m.get_type() == "COMPONENT_METADATA") as sub:
            deadline = time.monotonic() + timeout_s
            for _ in range(3):
                msg_id = float(mavlink.MAVLINK_MSG_ID_COMPONENT_METADATA)
                request = mavlink.MAV_CMD_REQUEST_MESSAGE
                tr.send(
                    mavlink.MAVLink_command_long_message(
                        sysid, compid, request, 0, msg_id, 0, 0, 0, 0, 0, 0
                    )
                )
                # An UNSUPPORTED ack means no metadata; the message itself may come first.
                step = min(deadline, time.monotonic() + timeout_s / 3)
                while (m := await tr.next_message(sub, step)) is not None:
                    return m
        return None

    async def parameter_metadata(
        self, *, timeout_s: float = METADATA_WAIT_S
    ) -> ParameterMetadataFile:
        """The parameter metadata file (cached per vehicle, URI and CRC)."""
        tr = self.transport
        sysid, compid = tr.target()
        msg = await self._component_metadata(timeout_s)
        if msg is None:
            raise MetadataError("the vehicle sent no COMPONENT_METADATA")
        general_uri = str(msg.uri).rstrip("\0")
        general_crc = int(msg.file_crc)
        key = (sysid, compid, general_uri, general_crc)
        if key in self._cache:
            return self._cache[key]
        general_raw = decompress(await self._download(general_uri), general_uri)
        if mavlink_crc32(general_raw) != general_crc:
            raise MetadataError(
                f"{general_uri}: CRC {mavlink_crc32(general_raw):#010x}, "
                f"COMPONENT_METADATA says {general_crc:#010x}"
            )
        general = _json(general_raw, general_uri)
        entry = _parameter_entry(general, general_uri)
        uri = str(entry["uri"])
        raw = await self._download(uri)
        crc = entry.get("fileCrc")
        if isinstance(crc, int) and mavlink_crc32(raw) != crc:
            raise MetadataError(
                f"{uri}: CRC {mavlink_crc32(raw):#010x}, the general metadata says {crc:#010x}"
            )
        doc = _json(decompress(raw, uri), uri)
        result = ParameterMetadataFile(
            doc, general_uri, general_crc, uri, crc if isinstance(crc, int) else None
        )
        self._cache[key] = result
        return result

    async def _download(self, uri: str) -> bytes:
        try:
            path, comp = mftp_path(uri)
        except ValueError as exc:
            # https:// fallbacks need the internet, which a field ground station may not have.
            raise MetadataError(f"{exc}; only mftp:// metadata is downloaded") from None
        try:
            return await self.ftp.read_file(path, component=comp)
        except FtpError as exc:
            raise MetadataError(f"downloading {uri}: {exc}") from None
        except LinkError as exc:
            raise MetadataError(f"downloading {uri}: {exc}") from None


def _parameter_entry(general: dict[str, Any], where: str) -> dict[str, Any]:
    types = general.get("metadataTypes")
    if not isinstance(types, list):
        raise MetadataError(f"{where}: no metadataTypes list")
    for entry in types:
        if isinstance(entry, dict) and entry.get("type") == COMP_METADATA_TYPE_PARAMETER:
            if not isinstance(entry.get("uri"), str):
                raise MetadataError(f"{where}: the parameter entry has no uri")
            return entry
    raise MetadataError(f"{where}: lists no parameter metadata (type 1)")
