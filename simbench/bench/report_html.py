"""The HTML pieces both report modules draw with: a figure as an inline PNG, a captioned image, a table."""

from __future__ import annotations

import base64
import html
import io

__all__ = ["png", "img", "table"]


def png(fig) -> str:
    """A matplotlib figure as base64 PNG (the figure is closed)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def img(b64: str, caption: str) -> str:
    """A self-contained ``<figure>`` of a base64 PNG with its caption."""
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{b64}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def table(header, rows) -> str:
    """An HTML table: header cells escaped, row cells as given (they may hold markup)."""
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"
