"""Run ``python -m mrtm ARGS`` as a terminal starts it: SIGINT at its default and
unblocked.  A process inherits an ignored or blocked SIGINT from its parent, and the
test runner's worker sometimes has one (seen only in full cold-cache suite runs);
Ctrl-C tests must test mrtm, not that inheritance."""

import os
import signal
import sys

signal.signal(signal.SIGINT, signal.SIG_DFL)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
os.execv(sys.executable, [sys.executable, "-m", "mrtm", *sys.argv[1:]])
