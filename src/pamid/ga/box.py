"""A search space of named parameters in a box, mapped onto the GA's unit cube.

:class:`BoxProblem` holds the names, the bounds (user units), the values held fixed and
the linear map between a parameter set and a genome in ``[0, 1]^d``. The identification
and the controller tuning problems derive from it; it checks its bounds and fixed values
once, when it is built.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from pamid.errors import ConfigError

__all__ = ["BoxProblem"]


class BoxProblem:
    """Names, bounds and fixed values of a search, and the genome mapping.

    Parameters
    ----------
    names : sequence of str
        The parameters, in genome order.
    lower, upper : ndarray, shape (d,)
        Search range of each parameter (user units).
    fixed : mapping of str to float, optional
        Parameters held at a value (user units), which must lie within their range.
    where : str
        Config section named in error messages (``"parameters"``, ``"controller"``...).
    """

    def __init__(
        self, names: Sequence[str], lower, upper, fixed: Mapping[str, float] | None = None, where: str = "parameters"
    ):
        self.names = tuple(names)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.fixed = dict(fixed or {})
        d = len(self.names)
        if self.lower.shape != (d,) or self.upper.shape != (d,):
            raise ConfigError(f"bounds must have {d} entries", where=where)
        for i, name in enumerate(self.names):
            if not self.lower[i] <= self.upper[i]:
                raise ConfigError(
                    f"lower bound {self.lower[i]} is above upper bound {self.upper[i]}",
                    where=f"{where}.{name}",
                    hint="did you swap lower and upper?",
                )
        for name, v in self.fixed.items():
            if name not in self.names:
                raise ConfigError(
                    f"unknown parameter {name!r} held fixed",
                    where=f"{where}.{name}",
                    hint=f"known: {', '.join(self.names)}",
                )
            i = self.names.index(name)
            if not self.lower[i] <= v <= self.upper[i]:
                raise ConfigError(
                    f"fixed value {v} lies outside the range [{self.lower[i]}, {self.upper[i]}]",
                    where=f"{where}.{name}.fixed",
                    hint="widen the bounds or change the value",
                )

    @property
    def dim(self) -> int:
        """Number of genes (all parameters; fixed ones are held by the GA)."""
        return len(self.names)

    def ga_fixed(self) -> dict[int, float]:
        """Fixed genes as ``{index: position in [0, 1]}`` for the GA, including zero-width ranges."""
        out = {}
        for i, name in enumerate(self.names):
            width = self.upper[i] - self.lower[i]
            if name in self.fixed:
                out[i] = 0.0 if width == 0 else float((self.fixed[name] - self.lower[i]) / width)
            elif width == 0:
                out[i] = 0.0
        return out

    def decode(self, genomes: np.ndarray) -> np.ndarray:
        """Unit-cube genomes ``(n, d)`` (or one ``(d,)``) to parameter values (user units) ``(n, d)``."""
        g = np.asarray(genomes, dtype=float)
        if g.ndim == 1:
            g = g[None, :]
        if g.ndim != 2 or g.shape[1] != self.dim:
            raise ConfigError(f"expected genomes of shape (N, {self.dim}), got {g.shape}")
        vals = self.lower + g * (self.upper - self.lower)
        for name, v in self.fixed.items():
            vals[:, self.names.index(name)] = v
        return vals

    def encode(self, values: np.ndarray) -> np.ndarray:
        """Parameter values (user units) ``(n, d)`` to unit-cube genomes, clipped to [0, 1]."""
        v = np.asarray(values, dtype=float)
        if v.ndim == 1:
            v = v[None, :]
        width = np.where(self.upper > self.lower, self.upper - self.lower, 1.0)
        return np.clip((v - self.lower) / width, 0.0, 1.0)
