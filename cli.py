"""From a checkout: ``python cli.py ...`` is the installed ``quadmfc`` command."""

from quadmfc.__main__ import main

if __name__ == "__main__":
    main()
