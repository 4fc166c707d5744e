"""The markdown document the reproduction scripts write (docs/BENCHMARKS.md)."""

from __future__ import annotations

__all__ = ["Doc"]


class Doc(list):
    """The markdown lines (echoed to stdout as they come)."""

    def __call__(self, text: str) -> None:
        """A paragraph: ``text`` and a blank line."""
        self += [text, ""]
        print(text, end="\n\n")

    def table(self, header, rows) -> None:
        """A markdown table."""
        self("\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                       + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]))
