"""The configuration a user asks for: a mode's preset, a TOML file over it, ``--set KEY=VALUE`` last.

Every command resolves its :class:`golden.config.Config` here, so ``match``, ``sim``, ``warn``,
``verilog``, ``ise``, ``synth``, ``config`` and ``make evaluate`` read the same file the same way:

1. the preset of ``--mode`` (or of the file's ``mode`` key when no ``--mode`` is given);
2. the keys of ``--config FILE.toml``: top-level keys, or the keys of a ``[config]`` table;
3. each ``--set KEY=VALUE`` in order (``VALUE`` in the field's type: an integer, ``true``/``false``,
   a name, or a comma-separated list for ``steps``).

``width`` and ``height`` follow the input images unless one of the three sets them
(:attr:`Resolved.explicit` says which keys were set). An unknown key, a value of the wrong type or
an impossible combination raises :class:`golden.config.ConfigError` with one line that names the
key and the allowed values; nothing has been written by then.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from dataclasses import dataclass

from accuracy.io import work_width
from golden.config import MODES, Config, ConfigError, preset
from golden.cycles import frame_cycle_bound, frame_fps_bound, has_model, line_cycle_bound

__all__ = ["Resolved", "resolve", "to_toml", "implied", "field_names", "work_width"]

#: Keys of the file and of ``--set``: every field of :class:`Config` but the mode itself.
_FIELDS = {f.name: f for f in dataclasses.fields(Config)}


def field_names() -> list[str]:
    return [name for name in _FIELDS if name != "mode"]


@dataclass(frozen=True)
class Resolved:
    """A resolved configuration and the keys the user set (file or ``--set``), mode excluded."""

    cfg: Config
    explicit: frozenset
    source: str  # "preset", or the file and the --set items, for the report

    def fit_width(self, image_width: int, image_height: int) -> Config:
        """The configuration for images of this size: ``width`` (padded to a whole number of
        control-point spacings and fitness lanes) and ``height`` follow the images unless set."""
        changes = {}
        if "width" not in self.explicit:
            changes["width"] = work_width(self.cfg, image_width)
        if "height" not in self.explicit:
            changes["height"] = image_height
        return dataclasses.replace(self.cfg, **changes) if changes else self.cfg


def _unknown(key: str) -> ConfigError:
    near = difflib.get_close_matches(key, field_names(), n=1)
    hint = f" (did you mean {near[0]}?)" if near else ""
    return ConfigError(f"unknown configuration key {key!r}{hint}; keys are {', '.join(field_names())}")


def _kind(name: str) -> str:
    default = _FIELDS[name].default
    if name == "steps":
        return "steps"
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    return "str"


def _coerce(name: str, value, where: str):
    """A value from TOML (already typed) or from --set (a string) in the field's type."""
    kind = _kind(name)
    text = isinstance(value, str)
    if kind == "bool":
        if isinstance(value, bool):
            return value
        if text and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
        raise ConfigError(f"{where}{name} = {value!r}: expected true or false")
    if kind == "int":
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if text:
            try:
                return int(value, 0)
            except ValueError:
                pass
        raise ConfigError(f"{where}{name} = {value!r}: expected an integer")
    if kind == "steps":
        items = value.split(",") if text else value
        try:
            steps = tuple(int(str(s).strip(), 0) for s in items)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}steps = {value!r}: expected 32 comma-separated integers") from None
        return steps
    if not isinstance(value, str):
        raise ConfigError(f"{where}{name} = {value!r}: expected a name")
    return value


def _read_file(path: str) -> dict:
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"configuration file {path}: not found") from None
    except IsADirectoryError:
        raise ConfigError(f"configuration file {path}: is a folder, not a TOML file") from None
    except OSError as exc:
        raise ConfigError(f"configuration file {path}: cannot read ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"configuration file {path}: not valid TOML ({exc})") from None
    table = data.get("config", {})
    if not isinstance(table, dict):
        raise ConfigError(f"configuration file {path}: [config] must be a table")
    # other tables are what `seeing-eye config` writes beside the keys (derived and implied values)
    keys = {k: v for k, v in data.items() if not isinstance(v, dict)}
    keys.update(table)
    return keys


def _parse_set(item: str) -> tuple[str, str]:
    key, eq, value = item.partition("=")
    key = key.strip()
    if not eq or not key:
        raise ConfigError(f"--set {item!r}: expected KEY=VALUE")
    return key, value.strip()


def resolve(mode: str | None = None, config_file: str | None = None, sets=()) -> Resolved:
    """The configuration of ``mode`` (default the file's ``mode``, else ``paper``), the file's keys
    and the ``--set`` items over it, checked; raises ConfigError naming the offending key."""
    from_file = _read_file(config_file) if config_file else {}
    file_mode = from_file.pop("mode", None)
    if mode is None:
        mode = file_mode if file_mode is not None else "paper"
    if not isinstance(mode, str) or mode not in MODES:
        raise ConfigError(f"unknown mode {mode!r}; modes are {', '.join(MODES)}")
    values = {}
    where = f"{config_file}: " if config_file else ""
    for key, value in from_file.items():
        if key not in _FIELDS or key == "mode":
            raise _unknown(key)
        values[key] = _coerce(key, value, where)
    for item in sets:
        key, value = _parse_set(item)
        if key == "mode":
            raise ConfigError("--set mode=...: choose the mode with --mode")
        if key not in _FIELDS:
            raise _unknown(key)
        values[key] = _coerce(key, value, "--set ")
    cfg = preset(mode, **values)
    parts = [f"mode {mode}"] + ([config_file] if config_file else []) + [f"--set {s}" for s in sets]
    return Resolved(cfg, frozenset(values), ", ".join(parts))


def implied(cfg: Config) -> dict:
    """What a configuration implies for the hardware, from its fields alone: the cycle bounds of a line
    and a frame (:mod:`golden.cycles`, where the GA has a model), memory bits of each block and the
    multipliers of the fitness module's squares."""
    levels_bits = (cfg.disp_levels - 1).bit_length()
    cycles = {}
    if has_model(cfg):
        cycles = {"line_cycle_bound": line_cycle_bound(cfg), "frame_cycle_bound": frame_cycle_bound(cfg),
                  "fps_bound_at_100_mhz": round(frame_fps_bound(cfg), 2)}
    return {**cycles,
        "genes_per_citizen": cfg.n_genes,
        "fitness_cycles_per_citizen": cfg.width // cfg.lanes,
        "line_memory_bits": 2 * 2 * cfg.width * cfg.pixel_bits,  # two cameras, double-buffered
        "gene_bank_bits": 2 * cfg.population * cfg.n_genes * cfg.gene_bits,
        "random_fifo_bits": 8 * cfg.fifo_depth,
        "square_multipliers": cfg.lanes if cfg.match == "ssd" else 0,
        "disparity_level_bits": levels_bits,
    }


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_toml(cfg: Config, extra: dict | None = None) -> str:
    """The resolved configuration as TOML that :func:`resolve` reads back, with the derived widths
    and what it implies as tables (ignored when the file is read again)."""
    lines = ["# seeing-eye configuration (seeing-eye config); [derived] and [implied] are read-only",
             f"mode = {_toml_value(cfg.mode)}"]
    for name in field_names():
        lines.append(f"{name} = {_toml_value(getattr(cfg, name))}")
    derived = {k: getattr(cfg, k) for k in (
        "n_genes", "disp_levels", "cost_bits", "segment_cost_bits", "disparity_bits", "x_bits",
        "position_bits", "stop_threshold", "good_threshold")}
    for title, table in (("derived", derived), ("implied", implied(cfg)), *(extra or {}).items()):
        lines += ["", f"[{title}]"] + [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"
