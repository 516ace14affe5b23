"""``python -m mrtm``: the command line (:func:`mrtm.cli.main`)."""

try:
    from mrtm.cli import main
except KeyboardInterrupt:  # Ctrl-C while Python loads mrtm: a clean stop, not a traceback
    import sys

    exec("pass")  # noqa: S102  clears CPython's unhandled-Ctrl-C flag (mrtm.cli.forget_interrupt)

    words = [w for w in sys.argv[1:] if not w.startswith("-")][:1]
    print(" ".join(["mrtm", *words]) + ": interrupted (what finished is kept)", file=sys.stderr)
    raise SystemExit(130) from None

raise SystemExit(main())
