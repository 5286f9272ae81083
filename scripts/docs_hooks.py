"""mkdocs hook (mkdocs.yml ``hooks``): the docstrings' Sphinx roles as plain code.

The package's docstrings cross-reference with Sphinx roles
(``:class:`~quadmfc.flight.memory.Log```), which mkdocstrings renders literally. This drops the role
and, for ``~``, shows only the last name, as Sphinx would.
"""

import re

ROLE = re.compile(r":(?:class|mod|func|meth|attr|data|exc|obj):<code>(~?)([^<]*)</code>")


def _code(m: re.Match) -> str:
    name = m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2)
    return f"<code>{name}</code>"


def on_page_content(html: str, **_) -> str:
    return ROLE.sub(_code, html)
