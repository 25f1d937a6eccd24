"""Plane geometry shared by the simulations and the analysis: rectangles, hulls, distances."""

import math

import numpy as np


def rectangle_corners(centre, yaw: float, half_sizes) -> np.ndarray:
    """Corners (4, 2), counter-clockwise, of a rectangle of half sides (hx, hy) at yaw [m]."""
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = np.broadcast_to(np.asarray(half_sizes, dtype=float), (2,))
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return np.asarray(centre, dtype=float)[:2] + local @ np.array([[c, s], [-s, c]])


def convex_hull(points) -> np.ndarray:
    """Convex hull (counter-clockwise, no repeated point) of 2-D points, monotone chain."""
    pts = sorted(map(tuple, np.round(np.asarray(points, dtype=float), 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_violation(point, polygon) -> float:
    """Distance by which a point lies outside a convex CCW polygon (0 inside) [m].

    The largest signed distance to the edges' lines (exact outside an edge, a lower bound of
    the Euclidean distance near a vertex).
    """
    p = np.asarray(point, dtype=float)[:2]
    worst = -math.inf
    n = len(polygon)
    for i in range(n):
        a, b = polygon[i], polygon[(i + 1) % n]
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / max(float(np.linalg.norm(edge)), 1e-15)
        worst = max(worst, float(normal @ (p - a)))
    return max(0.0, worst)
