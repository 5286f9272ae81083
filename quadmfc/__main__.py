"""``python -m quadmfc`` is the ``quadmfc`` command."""

from quadmfc.cli import main

main()
