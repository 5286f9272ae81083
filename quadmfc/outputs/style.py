"""One colour per controller, the same in recordings and figures (RGB, 0-255).

A controller and its tuned variant (``pd`` and ``pd_tuned``: the name with ``_tuned`` after it)
are one family: they share a hue. In figures the variant is drawn dashed in the same colour; in
recordings (whose plots have no line styles) in a darker shade of it.
"""

from collections.abc import Sequence

Color = tuple[int, int, int]
COLORS: dict[str, Color] = {"pd": (235, 120, 40), "ipd": (40, 140, 235)}
PALETTE: tuple[Color, ...] = (
    (60, 180, 90), (200, 70, 200), (220, 200, 40), (40, 200, 200), (230, 60, 60),
)
VARIANT_SUFFIX = "_tuned"
VARIANT_DARKER = 0.4  # a variant's recording colour: its family's, this much towards black
CHANGED = "\u2020"  # the dagger on names flown with overrides, in figures and recordings


def family(name: str) -> str:
    """The controller a name is a variant of (``pd`` for ``pd_tuned``), else the name."""
    return name.removesuffix(VARIANT_SUFFIX) or name


def is_variant(name: str) -> bool:
    return family(name) != name


def colors(names: Sequence[str]) -> list[Color]:
    """Each controller's family colour: its own, or the palette's next one in turn for each
    family without one."""
    own: dict[str, Color] = {}
    others = iter(PALETTE * (len(names) // len(PALETTE) + 1))
    for n in names:
        f = family(n)
        if f not in own:
            own[f] = COLORS.get(f) or next(others)
    return [own[family(n)] for n in names]


def linestyles(names: Sequence[str]) -> list[str]:
    """matplotlib line styles: a tuned variant dashed, every other controller solid."""
    return ["--" if is_variant(n) else "-" for n in names]


def recording_colors(names: Sequence[str]) -> list[Color]:
    """The colours of :func:`colors`, a tuned variant's a darker shade of its family's."""
    return [tuple(int(round(c * (1 - VARIANT_DARKER))) for c in rgb) if is_variant(n) else rgb
            for n, rgb in zip(names, colors(names), strict=True)]
