"""The staging helper's former home (it moved to :mod:`vistiff._staging`, shared by the
data exports and the experiments' output folders); kept so that old imports work."""

from vistiff._staging import staged

__all__ = ["staged"]
