"""Where each error block sits in a controller's slow state, and which columns the divergence rule reads."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ErrorLayout"]


@dataclass(frozen=True)
class ErrorLayout:
    """The error blocks of a controller's slow state z, for the Results and the divergence rule.

    Attributes:
        blocks: the block names, e.g. ("position", "velocity", "acceleration") or ("tangent", "force").
        block_columns: block name -> its columns of z.
        position_columns: the columns the divergence rule reads (q, or ζ on a surface).
        position_label: their name in a stop reason ("position", "ζ").
        true_position: whether a run also reports the error of the true joint positions (a free arm).
    """

    blocks: tuple[str, ...]
    block_columns: dict[str, slice]
    position_columns: slice
    position_label: str = "position"
    true_position: bool = True

    @classmethod
    def equal_blocks(cls, blocks: tuple[str, ...], n: int) -> ErrorLayout:
        """Consecutive blocks of ``n`` columns each, the first being the joint positions."""
        return cls(tuple(blocks), {b: slice(i * n, (i + 1) * n) for i, b in enumerate(blocks)}, slice(0, n))
