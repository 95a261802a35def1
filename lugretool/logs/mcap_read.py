"""Former home of the MCAP reader, now the :mod:`lugretool.logs.mcap` package; kept so that
``from lugretool.logs.mcap_read import scan_mcap`` goes on working."""

from lugretool.logs.mcap import (
    Channel,
    ChannelData,
    McapScan,
    MessageBlock,
    RawMessage,
    Schema,
    channel_data,
    decode_payloads,
    iter_raw_messages,
    numeric_paths,
    parse_field_path,
    scan_mcap,
)
from lugretool.logs.mcap.format import MAGIC

__all__ = [
    "MAGIC",
    "Channel",
    "ChannelData",
    "McapScan",
    "MessageBlock",
    "RawMessage",
    "Schema",
    "channel_data",
    "decode_payloads",
    "iter_raw_messages",
    "numeric_paths",
    "parse_field_path",
    "scan_mcap",
]
