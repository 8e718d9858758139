"""IEEE C37.118.2-2011 in and out (ROS-free): the frame codec (:mod:`tac.c37.frames`), TAC
samples <-> data blocks (:mod:`tac.c37.mapping`), streams (:mod:`tac.c37.stream`: reassembly,
a concentrated stream or one PMU per stream) and TCP (:mod:`tac.c37.tcp`: a server answering
command frames, a client reconnecting with backoff)."""

from tac.c37.frames import (
    C37Error,
    CommandFrame,
    ConfigChanged,
    ConfigFrame,
    ConfigMismatch,
    CrcError,
    DataBlock,
    DataFrame,
    DataRateMismatch,
    FrameSizeError,
    HeaderFrame,
    NoConfig,
    Stamp,
    StationConfig,
    SyncError,
    TruncatedFrame,
    UnknownFrame,
    crc16,
    crc_ccitt,
    decode,
    encode,
)
from tac.c37.mapping import PmuChannels, StreamMap
from tac.c37.stream import Decoder, Encoder, FrameReader

__all__ = [
    "C37Error", "CommandFrame", "ConfigChanged", "ConfigFrame", "ConfigMismatch", "CrcError",
    "DataBlock", "DataFrame", "DataRateMismatch", "Decoder", "Encoder", "FrameReader",
    "FrameSizeError", "HeaderFrame", "NoConfig", "PmuChannels", "Stamp", "StationConfig",
    "StreamMap", "SyncError", "TruncatedFrame", "UnknownFrame", "crc16", "crc_ccitt", "decode",
    "encode",
]
