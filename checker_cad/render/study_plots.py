"""A study's pictures: the contact sheet of every variant's preview and a Pareto plot of two
figures (matplotlib, Agg; written atomically)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["pareto_front", "render_contact_sheet", "render_pareto"]

_STATUS_COLOUR = {"ok": "#1a7f37", "missed": "#b35900", "failed": "#c0392b"}


def _sort_key(value: Any) -> tuple[int, float]:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    return (0, float(value)) if ok else (1, 0.0)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def render_contact_sheet(path: str | Path, rows: Sequence[dict[str, Any]], *,
                         sort_by: str, params: Sequence[str], title: str = "") -> Path:
    """Every variant's preview in a grid, labelled with its parameters, status and
    ``sort_by`` figure, sorted by that figure (missing values last).

    Parameters
    ----------
    rows : sequence of dict
        Rows with ``folder``, ``preview`` (file name in the folder, or None), ``status``,
        ``key``, the parameters and the figures.
    sort_by : str
    params : sequence of str
        The varied parameters shown in each label.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    from checker_cad.io.atomic import atomic_path

    order = sorted(rows, key=lambda r: _sort_key(r.get(sort_by)))
    n = max(len(order), 1)
    ncols = min(n, max(1, math.ceil(math.sqrt(n * 1.3))))
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.0 * ncols, 3.2 * nrows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for i, (ax, r) in enumerate(zip(axes.ravel(), order), start=1):
        pic = Path(r["folder"]) / r["preview"] if r.get("preview") else None
        if pic is not None and pic.is_file():
            ax.imshow(mpimg.imread(str(pic)))
        else:
            ax.text(0.5, 0.5, (r.get("error") or "no preview")[:60], ha="center", va="center",
                    wrap=True, fontsize=7, transform=ax.transAxes)
        label = ", ".join(f"{p}={_fmt(r.get(p))}" for p in params) or r["key"]
        ax.set_title(f"{i}. {label}\n{r['status']}, {sort_by} = {_fmt(r.get(sort_by))}",
                     fontsize=7, color=_STATUS_COLOUR.get(r["status"], "black"))
    fig.suptitle(title or f"{len(rows)} variants, sorted by {sort_by}", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)


def pareto_front(x: Sequence[float], y: Sequence[float]) -> list[int]:
    """Indices of the points no other point dominates (both figures minimised)."""
    pts = list(zip(x, y))
    return [i for i, (a, b) in enumerate(pts)
            if not any((c <= a and d <= b) and (c < a or d < b) for c, d in pts)]


def render_pareto(path: str | Path, rows: Sequence[dict[str, Any]], x: str, y: str) -> Path:
    """Scatter of figure ``y`` against figure ``x`` for the variants that have both, the
    non-dominated ones (both minimised) joined and labelled by their row key."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from checker_cad.io.atomic import atomic_path

    pts = [r for r in rows if _sort_key(r.get(x))[0] == 0 and _sort_key(r.get(y))[0] == 0]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    if pts:
        xs, ys = [float(r[x]) for r in pts], [float(r[y]) for r in pts]
        ax.scatter(xs, ys, c=[_STATUS_COLOUR.get(r["status"], "grey") for r in pts], s=28)
        front = sorted(pareto_front(xs, ys), key=lambda i: (xs[i], ys[i]))
        ax.plot([xs[i] for i in front], [ys[i] for i in front], "k--", lw=1, label="Pareto front")
        for i in front:
            ax.annotate(pts[i]["key"][:6], (xs[i], ys[i]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, f"no variant has both {x} and {y}", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"{len(pts)} of {len(rows)} variants (green ok, orange missed)", fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)
