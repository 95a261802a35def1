"""MCAP files: :mod:`.format` (constants shared by reader and writer), :mod:`.records` (what a
walk finds), :mod:`.scan` (the record walk), :mod:`.index` (a chunk's messages from its message
indexes), :mod:`.decode` (channels to columns, the choice of decoder), :mod:`.fastjson`,
:mod:`.source` (a scan as the readers' Source) and :mod:`.write` (the writer)."""

from lugretool.logs.mcap.decode import ChannelData, channel_data, decode_payloads, numeric_paths, parse_field_path
from lugretool.logs.mcap.scan import iter_raw_messages, scan_mcap
from lugretool.logs.mcap.scanned import Channel, McapScan, MessageBlock, RawMessage, Schema

__all__ = [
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
