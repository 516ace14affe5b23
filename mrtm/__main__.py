"""``python -m mrtm``: the command line (:func:`mrtm._stop.launch`)."""

from mrtm._stop import launch

raise SystemExit(launch())
