"""Drawing a `StateGraph` with matplotlib: states on a circle, each as a stick figure of its
joint coordinates and touch bits, arrows for the transitions (width by probability).

The stick figure is a side view in joint coordinates, the same for every robot of the leg-major
layout: body bar, front legs on the right, left legs dark and right legs light; hip u=1 swings
the thigh backward, knee u=1 folds the shin to lift the foot; a filled foot is touching.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from modelac_cli.pipeline.pictures.state_graph import StateGraph, node_label

HIP_SWING_DEG = 70.0
"""Thigh angle from vertical over hip u in [0, 1] (u = 0.5 hangs straight down)."""
KNEE_FOLD_DEG = 100.0
"""Shin fold relative to the thigh over knee u in [0, 1]."""
LEG_COLOURS = ("#222222", "#8a8a8a")  # left legs, right legs
FOOT_COLOUR = "#2e8b57"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def leg_segments(u: np.ndarray, size: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, int]]:
    """Per leg (hip, knee, foot, side) in figure units for a figure `size` wide centred at 0.
    u: (J,) leg-major, hip then knee; legs FL, FR, BL, BR (side 0 left, 1 right)."""
    legs = []
    n_legs = len(u) // 2
    for k in range(n_legs):
        front = k < n_legs // 2
        side = k % 2
        hip = np.array([(0.42 if front else -0.42) * size + (0.03 * size if side else 0.0), 0.0])
        phi = math.radians((u[2 * k] - 0.5) * HIP_SWING_DEG)
        thigh = 0.28 * size * np.array([-math.sin(phi), -math.cos(phi)])
        psi = phi + math.radians(u[2 * k + 1] * KNEE_FOLD_DEG)
        shin = 0.28 * size * np.array([-math.sin(psi), -math.cos(psi)])
        knee = hip + thigh
        legs.append((hip, knee, knee + shin, side))
    return legs


def draw_figure(ax, centre: np.ndarray, size: float, u: np.ndarray, touch: np.ndarray) -> None:
    """One stick figure centred at `centre` (data units), `size` wide."""
    cx, cy = centre + np.array([0.0, 0.1 * size])
    ax.plot([cx - 0.5 * size, cx + 0.5 * size], [cy, cy], color="#c8641e", lw=4, solid_capstyle="round", zorder=4)
    for k, (hip, knee, foot, side) in enumerate(leg_segments(u, size)):
        pts = np.array([hip, knee, foot]) + [cx, cy]
        ax.plot(pts[:, 0], pts[:, 1], color=LEG_COLOURS[side], lw=1.6, zorder=5 - side)
        filled = k < len(touch) and touch[k]
        ax.plot(*pts[2], "o", ms=3.5, mec=FOOT_COLOUR, mfc=FOOT_COLOUR if filled else "white", zorder=6)


def circle_layout(n: int) -> np.ndarray:
    """(n, 2) positions on the unit circle, state 0 at the top, clockwise."""
    angles = math.pi / 2 - 2 * math.pi * np.arange(n) / max(n, 1)
    return np.stack([np.cos(angles), np.sin(angles)], axis=1)


def draw(graph: StateGraph, path: Path) -> None:
    """Write the figure to path (.png or .svg)."""
    plt = _pyplot()
    n = graph.n_states
    pos = circle_layout(n)
    cell = min(0.32, 2.0 * math.sin(math.pi / max(n, 2)) * 0.75) if n > 1 else 0.32
    inches = max(8.0, 0.75 * math.sqrt(max(n, 1)) * 3.2)
    fig, ax = plt.subplots(figsize=(inches, inches))
    top = max(1, int(graph.visits.max()) if n else 1)
    for s, t, p in graph.edges:
        ax.annotate("", xy=pos[t], xytext=pos[s], zorder=2,
                    arrowprops=dict(arrowstyle="-|>", lw=0.4 + 4.0 * p, color="#2c5d8f", alpha=0.45 + 0.5 * p,
                                    shrinkA=26, shrinkB=26, connectionstyle="arc3,rad=0.12", mutation_scale=10 + 8 * p))
        mid = 0.5 * (pos[s] + pos[t])
        normal = np.array([pos[t][1] - pos[s][1], pos[s][0] - pos[t][0]]) * 0.06
        ax.text(*(mid + normal), f"{p:.2f}", fontsize=6, color="#3b6ea5", ha="center", va="center", zorder=3)
    for s in range(n):
        x, y = pos[s]
        ax.add_patch(plt.Rectangle((x - cell / 2, y - cell / 2), cell, cell, fc="white", ec="#555",
                                   lw=0.5 + 2.5 * graph.visits[s] / top, zorder=3))
        draw_figure(ax, pos[s], 0.7 * cell, graph.u[s], graph.touch[s])
        side = 0.35 if n <= 20 else 0.05  # many states: labels beside their boxes, never above
        ha = "left" if x > side else "right" if x < -side else "center"
        va = "bottom" if ha == "center" and y > 0 else "top" if ha == "center" else "center"
        out = pos[s] + 0.58 * cell * np.array([np.sign(x) if ha != "center" else 0.0, np.sign(y) if ha == "center" else 0.0])
        ax.text(*out, node_label(graph, s, compact=n > 20), fontsize=6.5, ha=ha, va=va, zorder=6,
                bbox=dict(boxstyle="round,pad=0.2", fc="#fffbe6", ec="none", alpha=0.9))
    reach = 1.0 + 0.5 * cell + 0.55
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(graph.title + "\nbox border: visits; act: the policy's most likely pose (probability); "
                 "filled foot: touching", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
