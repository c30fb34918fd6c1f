"""``seeing-eye config [--mode M] [--config F] [--set K=V ...] [--size WxH]``: the resolved
configuration as TOML, with its derived widths and what it implies for the hardware.

The output is a configuration file: ``seeing-eye config --set disp_max=127 > wide.toml`` and then
``--config wide.toml`` on any command (the ``[derived]`` and ``[implied]`` tables are ignored when
it is read back).
"""

from __future__ import annotations

from rtl.limits import check_hardware

from .common import add_config_arguments, config_from_args, parse_size
from .configuration import to_toml

__all__ = ["add_parser", "run"]


def add_parser(sub):
    c = sub.add_parser("config", help="print the resolved configuration (mode, --config, --set) as TOML")
    add_config_arguments(c)
    c.add_argument("--size", metavar="WxH", help="the images' size: width and height follow it unless set "
                   "(the width padded to whole control-point spacings)")
    c.set_defaults(func=run)


def run(args) -> int:
    resolved = config_from_args(args)
    size = parse_size(args.size) if args.size else None
    cfg = resolved.fit_width(*size) if size else resolved.cfg
    check_hardware(cfg)
    print(to_toml(cfg), end="")
    return 0
