"""Reference foraging simulator of the authors' Robotarium setup (physics in :mod:`.physics`)."""

import os

# The physics must reach the C library's scalar sin/cos/atan2 on every CPU: with
# Intel SVML present, numba would vectorise loops into SVML's own (differently
# rounded) kernels.  This must be set before numba is first imported.
os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")
