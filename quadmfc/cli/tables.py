"""The one number format and the one table layout of everything the commands print: the
metrics table of ``run`` and ``compare``, the sweep's summary, tune's costs."""

def fmt(v: float | None) -> str:
    """A number in 4 significant digits (scientific outside [1e-3, 1e5)); None is ``-``."""
    if v is None:
        return "-"
    a = abs(v)
    return f"{v:.4g}" if a == 0 or 1e-3 <= a < 1e5 else f"{v:.3e}"


# A value is starred only if it beats every other by more than round-off: this share of the
# larger magnitude, or, for values near 0, this much in the metric's own unit.
STAR_REL, STAR_ABS = 1e-9, 1e-12


def better(vals: list[float]) -> int | None:
    """The index of the value of lowest magnitude if it beats every other beyond round-off."""
    mags = [abs(v) for v in vals]
    best = min(range(len(mags)), key=mags.__getitem__)
    beaten = all(m - mags[best] > max(STAR_REL * m, STAR_ABS)
                 for i, m in enumerate(mags) if i != best)
    return best if beaten else None


def render(rows: list[list[str]]) -> list[str]:
    """The lines of a table: ``rows[0]`` the header, then a rule, then the other rows; each
    column as wide as its widest cell, two spaces between, no trailing blanks."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]

    def line(r: list[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()

    return [line(rows[0]), line(["-" * w for w in widths]), *(line(r) for r in rows[1:])]
