"""``python -m mrtm``: the command line (:func:`mrtm.cli.main`)."""

from mrtm._stop import command_name, stopped

try:
    from mrtm.cli import main
except KeyboardInterrupt:  # Ctrl-C while Python loads mrtm: a clean stop, not a traceback
    raise SystemExit(stopped(command_name())) from None

raise SystemExit(main())
