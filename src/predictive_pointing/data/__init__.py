"""Data layer: one canonical segment format fed by three sources (synthetic, rodare, local)."""

from .segments import Segment, read_index, read_segment, write_index, write_segment

__all__ = ["Segment", "read_index", "read_segment", "write_index", "write_segment"]
