"""Demonstration datasets: HDF5 recording, loading and validation."""

from vistiff.data.demos import FIELDS, Demo, DemoRecorder, load_demos, write_demo

__all__ = ["FIELDS", "Demo", "DemoRecorder", "load_demos", "write_demo"]
