"""Print the demo's comparison table from `modelac evaluate --json` outputs.

    python tools/demo_table.py NAME=FILE.json [NAME=FILE.json ...]
"""

import json
import sys

from rich.console import Console
from rich.table import Table


def main(args: list[str]) -> None:
    table = Table(title="forward speed of each policy on the crawler (mm/s of robot time)")
    for col in ("policy", "mean", "min", "max", "trials", "states", "greedy"):
        table.add_column(col, justify="right" if col not in ("policy",) else "left")
    for arg in args:
        name, path = arg.split("=", 1)
        with open(path) as fh:
            r = json.load(fh)
        table.add_row(name, f"{r['forward_speed_mm_s']:.1f}", f"{r['min']:.1f}", f"{r['max']:.1f}", str(r["trials"]), str(r["n_states"]), str(r["greedy"]))
    Console().print(table)


if __name__ == "__main__":
    main(sys.argv[1:])
