"""From a checkout: ``python cli.py ...`` is the installed ``quadmfc`` command."""

from quadmfc.cli import main

if __name__ == "__main__":
    main()
