"""``python -m quadmfc`` and the ``quadmfc`` console script: the command of ``quadmfc.cli``.

Ctrl-C and SIGTERM are handled from the first instant, before the heavy imports: either one
while starting up exits 130 with one line, never a traceback. Later, both end the flights where
they are and write what was flown (see ``quadmfc.cli``).
"""

import signal
import sys


def main() -> None:
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:  # left alone if ignored (nohup)
        signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM is Ctrl-C
    try:
        from quadmfc import cli

        cli.main()
    except KeyboardInterrupt:
        print("quadmfc: interrupted", file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":
    main()
