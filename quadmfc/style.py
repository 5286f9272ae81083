"""One colour per controller, the same in recordings and figures (RGB, 0-255)."""

from collections.abc import Sequence

Color = tuple[int, int, int]
COLORS: dict[str, Color] = {"pd": (235, 120, 40), "ipd": (40, 140, 235)}
PALETTE: tuple[Color, ...] = (
    (60, 180, 90), (200, 70, 200), (220, 200, 40), (40, 200, 200), (230, 60, 60),
)


def colors(names: Sequence[str]) -> list[Color]:
    """The controllers' own colours; others take the palette in turn."""
    others = iter(PALETTE * (len(names) // len(PALETTE) + 1))
    return [COLORS.get(n) or next(others) for n in names]
