"""What the RTL can be built for: the checks of a configuration against the hardware's own limits,
made before anything is elaborated, so that a command refuses an impossible configuration at once.

:class:`golden.config.Config` checks what the algorithm needs; these are the limits of this
implementation on top (each block raises the same condition as a ``ValueError`` when built
directly). A failed check raises :class:`golden.config.ConfigError` naming the key and the values
allowed.
"""

from __future__ import annotations

from golden.config import Config, ConfigError

from .board import WORD_BITS
from .fitness import min_depth
from .top import LINE_BITS

__all__ = ["TAG_BITS", "check_hardware"]

#: Citizen tag bits of the line engine (tags name the citizens in flight in the fitness pipeline).
TAG_BITS = 4


def check_hardware(cfg: Config) -> None:
    """Raise ConfigError unless the line engine, the top and the board can be built for ``cfg``."""
    if cfg.algorithm == "segment" and cfg.seed_prev_line and cfg.seed_lag != 1:
        raise ConfigError(f"seed_lag = {cfg.seed_lag}: the engine keeps one previous line; "
                          "seed_lag must be 1")
    if cfg.population > (1 << TAG_BITS):
        raise ConfigError(f"population = {cfg.population}: the engine names at most {1 << TAG_BITS} "
                          f"citizens (2..{1 << TAG_BITS})")
    need = min_depth(cfg, cfg.lanes)
    if cfg.fitness_depth < need:
        raise ConfigError(f"fitness_depth = {cfg.fitness_depth}: {cfg.lanes} lanes at this width need a "
                          f"pipeline of at least {need} cycles")
    if cfg.disparity_bits > WORD_BITS:
        raise ConfigError(f"disp_min..disp_max = {cfg.disp_min}..{cfg.disp_max} at spacing "
                          f"{cfg.spacing}: the {cfg.disparity_bits}-bit disparity does not fit the "
                          f"board's {WORD_BITS}-bit word")
    if cfg.height >= (1 << LINE_BITS) or cfg.width >= (1 << LINE_BITS):
        raise ConfigError(f"width x height = {cfg.width}x{cfg.height}: the board counts lines and "
                          f"pixels in {LINE_BITS} bits (at most {(1 << LINE_BITS) - 1})")
    if cfg.cost_bits > 2 * WORD_BITS or cfg.generations.bit_length() > WORD_BITS:
        raise ConfigError(f"generations = {cfg.generations}, cost_bits = {cfg.cost_bits}: the line "
                          f"statistics do not fit the board's {WORD_BITS}-bit words")
