"""Check Connectivity (Algorithm 1): who can talk to whom.

Links are the pairs of robots whose Euclidean distance is strictly below the
sensing range.  A pair at distance exactly 0 is not linked: the authors find
neighbours with ``np.where(dist_updated > 0)`` after zeroing far pairs, so
coincident robots drop out with the diagonal.  Links can also be imposed from
outside (a disconnection schedule) with :func:`imposed_graph`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from .errors import ConfigError

if TYPE_CHECKING:  # networkx costs 0.3 s to import: every command would pay it to start
    import networkx as nx


def connectivity_graph(positions: Sequence[Sequence[float]], sensing_range: float) -> nx.Graph:
    """The link graph of robots at ``positions`` (one ``(x, y)`` per robot).

    Examples
    --------
    >>> g = connectivity_graph([(0, 0), (0.3, 0), (1, 0), (1, 0)], 0.5)
    >>> sorted(g.edges())
    [(0, 1)]
    >>> sorted(g.nodes())
    [0, 1, 2, 3]
    """
    if not sensing_range >= 0:
        raise ConfigError(f"sensing range must be non-negative, got {sensing_range!r}")
    import networkx as nx

    n = len(positions)
    g = nx.Graph()
    g.add_nodes_from(range(n))
    for i in range(n):
        xi, yi = positions[i][0], positions[i][1]
        for j in range(i + 1, n):
            if linked(xi, yi, positions[j][0], positions[j][1], sensing_range):
                g.add_edge(i, j)
    return g


def linked(xi: float, yi: float, xj: float, yj: float, sensing_range: float) -> bool:
    """Check Connectivity for one pair: distance strictly between 0 and the range.

    Plain arithmetic on floats, so the compiled engine compiles this very function.

    >>> linked(0.0, 0.0, 0.3, 0.4, 0.5), linked(0.0, 0.0, 0.3, 0.4, 0.6), linked(1.0, 1.0, 1.0, 1.0, 9.0)
    (False, True, False)
    """
    dx = xi - xj
    dy = yi - yj
    d = math.sqrt(dx * dx + dy * dy)
    return 0 < d < sensing_range


def imposed_graph(n: int, links: Iterable[tuple[int, int]]) -> nx.Graph:
    """A link graph from an explicit link set (robots ``0..n-1``)."""
    import networkx as nx

    g = nx.Graph()
    g.add_nodes_from(range(n))
    for a, b in links:
        if not (0 <= a < n and 0 <= b < n) or a == b:
            raise ConfigError(f"bad link ({a}, {b}) for {n} robots")
        g.add_edge(a, b)
    return g


def graph_links(g: nx.Graph) -> tuple[tuple[int, int], ...]:
    """The sorted ``(i, j)``, ``i < j`` pairs of a link graph (a deterministic order)."""
    return tuple(sorted((min(a, b), max(a, b)) for a, b in g.edges()))


def neighbours(links: Iterable[tuple[int, int]], i: int) -> list[int]:
    """Robot ``i``'s neighbours in ascending id order (the order the authors merge in)."""
    return sorted({b if a == i else a for a, b in links if i in (a, b)})
