"""Where the simulator's commands find the `danced` binary they drive."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

DANCED_HELP = "the danced binary (default target/release/danced, else target/debug/danced)"


def find_danced(explicit: str | None = None, prefer: tuple[str, ...] = ("release", "debug")) -> str | None:
    """`explicit` if given, else the first built `target/PROFILE/danced` in `prefer` order, else None."""
    if explicit:
        return explicit
    for profile in prefer:
        c = REPO / "target" / profile / "danced"
        if c.is_file():
            return str(c)
    return None
