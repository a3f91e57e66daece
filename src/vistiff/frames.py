"""Frame conventions shared by every layer (no MuJoCo needed): SI units, w-x-y-z quaternions."""

from __future__ import annotations

import numpy as np

#: TCP orientation pointing straight down, tool x along world x (w-x-y-z): a half turn
#: about world x. Read-only, so no caller can change it for the others.
TOOL_DOWN = np.array([0.0, 1.0, 0.0, 0.0])
TOOL_DOWN.setflags(write=False)
