"""The paper's figures 4 and 5 for a chosen orientation, states and sensed sample.

(a) physical space at the sensed configuration: the uncertainty regions of the block's
vertices and edges and of the peg's vertices; (b) a C-space slice at the sensed orientation
with each chosen state's DC and the sensed configuration; (c, d) the dual force plane
``[fy/τ, −fx/τ]`` with the contact-point region ``cc`` and the direction region ``dc`` of
the first two single-contact states; (e) their DGr; (f) the DGr of the states with several
contacts, the sensed wrench and the image of its sensor box. Signed regions: τ > 0 filled,
τ < 0 hatched (the paper's signed points). DGr is the cone the classifier tests (robot and
sensor errors left out, as in the paper).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from contactbench.contacts import contact_features
from contactbench.geometry import peg_vertices_world, rotate
from contactbench.plotting import save_figure
from contactbench.task import Task

from contactbench.analytic.cones import in_cone_plus_box
from contactbench.analytic.domains import ConfigurationDomains
from contactbench.analytic.forces import ForceDomains
from contactbench.extras import require

__all__ = ["plot_domains", "example_sample", "dual_point"]

PLOT_CHUNK = 4096   # grid points per call of the cone test (bounded temporaries)
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def dual_point(w: NDArray) -> NDArray:
    """The paper's dual representation of wrenches: the pole ``p = [fy/τ, −fx/τ]`` of the
    force's line of action, which is the set of points ``r`` (relative to P_r, gripper frame)
    with ``p · r = 1`` (from ``r × f = τ``).

    Parameters
    ----------
    w : ndarray of shape (..., 3)
        Wrenches ``(fx, fy, tau)`` [N, N, N·m].

    Returns
    -------
    ndarray of shape (..., 2), [1/m]
        ``[fy/τ, −fx/τ]`` (infinite where τ = 0).

    Examples
    --------
    >>> dual_point(np.array([0.0, 1.0, 0.5])).tolist()
    [2.0, -0.0]
    """
    w = np.asarray(w, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([w[..., 1] / w[..., 2], -w[..., 0] / w[..., 2]], -1)


def _wrench_of_dual(p: NDArray, sign: float) -> NDArray:
    """Unit-torque wrenches ``(N, 3)`` whose dual points are ``p (N, 2)`` with torque sign ``sign``."""
    return sign * np.stack([-p[:, 1], p[:, 0], np.ones(len(p))], -1)


def _in_cone(G: NDArray, w: NDArray) -> NDArray[np.bool_]:
    """Whether points ``w (N, 3)`` lie in the cone of generators ``G (n, 3)``: the classifier's
    own test, :func:`~contactbench.analytic.cones.in_cone_plus_box` with an empty box, in
    chunks (it forms every sample's facets, and the grid shares one cone)."""
    return np.concatenate([in_cone_plus_box(w[k:k + PLOT_CHUNK], np.broadcast_to(G, (len(w[k:k + PLOT_CHUNK]), *G.shape)),
                                            np.zeros(3)) for k in range(0, len(w), PLOT_CHUNK)])


def example_sample(task: Task, state: str, force: float = 5.0) -> NDArray:
    """A sensed sample at a state's witness, free of errors.

    Parameters
    ----------
    task : Task
        The task.
    state : str
        The state's name.
    force : float, [N]
        What every contact of the state pushes along its normal, at its contact point.

    Returns
    -------
    ndarray of shape (6,)
        ``[x, y, phi, fx, fy, tau]`` [m, m, rad, N, N, N·m]: the witness pose (world) and the
        wrench in the gripper frame, torque about P_r.
    """
    s = task.state(state)
    w = s.witness
    g, q = w.geometry, w.pose
    features = contact_features([task.contact(name) for name in s.contacts], g.block, g.peg)
    point, _, _, normal = features.in_world(q, g.grasp)
    # the force on the peg: along the block's outward normal (type 1), into the peg (type 2)
    f = force * np.where(features.type1[:, None], normal, -normal)
    r = point - q[:2]
    total = np.r_[f.sum(axis=0), np.sum(r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0])]
    return np.r_[q, rotate(-q[2], total[:2]), total[2]]


def _nearest_contact(task: Task, X: NDArray, states: list[str]) -> float:
    """The smallest distance [m] from the sensed P_r to a nominal contact vertex of the states."""
    q = X[:3]
    pw = peg_vertices_world(q, task.peg.vertices, task.grasp)
    d = [np.inf]
    for s in states:
        for name in task.state(s).contacts:
            c = task.contact(name)
            v = pw[c.vertex_index] if c.kind == 1 else task.block.vertices[c.vertex_index]
            d.append(float(np.linalg.norm(v - q[:2])))
    return max(min(d), 1e-3)


def _physical(ax, task: Task, X: NDArray) -> None:
    import matplotlib.patches as mpatches
    import shapely

    b = task.bounds
    q = X[:3]
    rb = b.shape + b.block_position
    bv = task.block.vertices
    nb = len(bv)
    ax.fill(*bv.T, color="0.9", ec="0.4", lw=0.8)
    for i in range(nb):
        band = shapely.LineString([bv[i], bv[(i + 1) % nb]]).buffer(rb)
        ax.fill(*np.asarray(band.exterior.coords).T, color="tab:blue", alpha=0.12, lw=0)
    for i, name in enumerate(task.block.vertex_names):
        ax.add_patch(mpatches.Circle(bv[i], rb, fill=False, ec="tab:blue", lw=0.6))
        ax.annotate(name, bv[i], fontsize=6, color="tab:blue", xytext=(2, 2), textcoords="offset points")
    # where each peg vertex can be, given the sensed configuration: the angles swept, then dilated
    radius = b.shape + b.grasp_position + b.robot_position
    psi = np.linspace(-b.robot_angle, b.robot_angle, 7)
    dl = np.linspace(-b.grasp_angle, b.grasp_angle, 7)
    P, D = np.meshgrid(psi, dl, indexing="ij")
    for i, name in enumerate(task.peg.vertex_names):
        v = task.peg.vertices[i]
        k = rotate(q[2] + P, task.grasp[:2] + rotate(task.grasp[2] + D, v)).reshape(-1, 2) + q[:2]
        region = shapely.MultiPoint(k).convex_hull.buffer(radius)
        ax.fill(*np.asarray(region.exterior.coords).T, color="tab:red", alpha=0.25, lw=0)
        ax.annotate(name, k.mean(axis=0), fontsize=6, color="tab:red", xytext=(3, -8), textcoords="offset points")
    pw = peg_vertices_world(q, task.peg.vertices, task.grasp)
    ax.fill(*pw.T, fill=False, ec="tab:red", lw=1.0)
    ax.plot(*q[:2], "k+", ms=8)
    ax.set_aspect("equal")
    span = np.ptp(pw, axis=0).max()
    c = pw.mean(axis=0)
    ax.set_xlim(c[0] - span, c[0] + span)
    ax.set_ylim(min(c[1] - span, bv[:, 1].max() - 0.02), c[1] + span)
    ax.set_title(f"(a) physical space at the sensed configuration\nφ_r = {np.degrees(q[2]):.1f}°: "
                 "block (blue) and peg vertex (red) regions", fontsize=9)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _cspace(ax, task: Task, X: NDArray, states: list[str], half: float = 0.04, n: int = 241) -> None:
    q = X[:3]
    dc = ConfigurationDomains(task)
    xs = np.linspace(q[0] - half, q[0] + half, n)
    ys = np.linspace(q[1] - half, q[1] + half, n)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, q[2])], -1)
    inside = dc.contains(grid)
    names = [c.name for c in dc.contacts]
    handles = []
    import matplotlib.patches as mpatches

    for i, sname in enumerate(states):
        s = task.state(sname)
        if not s.contacts:
            continue
        m = np.all(inside[:, [names.index(c) for c in s.contacts]], axis=1).reshape(gx.shape)
        col = COLOURS[i % len(COLOURS)]
        if m.any():
            ax.contourf(gx, gy, m.astype(float), levels=[0.5, 1.5], colors=[col], alpha=0.25)
            ax.contour(gx, gy, m.astype(float), levels=[0.5], colors=[col], linewidths=1)
        handles.append(mpatches.Patch(color=col, alpha=0.4, label=f"DC of {sname}"))
    ax.plot(*q[:2], "ko", mfc="none", ms=8)
    ax.plot(*q[:2], "k.", ms=3)
    ax.legend(handles=handles, fontsize=7, loc="upper right")
    ax.set_aspect("equal")
    ax.set_title(f"(b) C-space slice at φ_r = {np.degrees(q[2]):.1f}°, sensed configuration ○", fontsize=9)
    ax.set_xlabel("x_r [m]")
    ax.set_ylabel("y_r [m]")


def _signed(ax, grid_p, mask_plus, mask_minus, shape, col, extent, label):
    """Draw a signed dual region: τ > 0 filled, τ < 0 hatched."""
    gx, gy = grid_p
    for m, hatch in ((mask_plus, None), (mask_minus, "////")):
        m = m.reshape(shape).astype(float)
        if not m.any():
            continue
        if hatch is None:
            ax.contourf(gx, gy, m, levels=[0.5, 1.5], colors=[col], alpha=0.3)
        else:
            ax.contourf(gx, gy, m, levels=[0.5, 1.5], colors="none", hatches=[hatch])
        ax.contour(gx, gy, m, levels=[0.5], colors=[col], linewidths=1)
    import matplotlib.patches as mpatches

    return mpatches.Patch(fc=col, alpha=0.4, label=label)


def _dual_axes(ax, extent, title):
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xlabel("fy/τ [1/m]")
    ax.set_ylabel("−fx/τ [1/m]")
    ax.set_title(title, fontsize=9)


def plot_domains(task: Task, X: NDArray, states: list[str], out: str | Path, *, contact: str = "conditioned",
                 block: str = "per-vertex", extent: float | None = None, n: int = 301) -> Path:
    """Write the figure described in the module docstring.

    Parameters
    ----------
    task : Task
        The task.
    X : ndarray of shape (6,)
        The sensed sample ``[x, y, phi, fx, fy, tau]`` [m, m, rad, N, N, N·m].
    states : list of str
        The states drawn (the first two single-contact ones in panels c–e).
    out : str or Path
        The PNG file.
    contact, block : str
        As in :class:`~contactbench.analytic.forces.ForceDomains`.
    extent : float, optional, [1/m]
        Half-width of the dual-plane panels (default: from the nearest contact).
    n : int
        Grid points per side of the dual-plane panels.

    Returns
    -------
    Path
        ``out``.
    """
    matplotlib = require("matplotlib")

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X = np.asarray(X, dtype=float).reshape(6)
    for s in states:
        task.state(s)  # unknown names fail here, with suggestions
    fdr = ForceDomains(task, contact=contact, block=block, robot=False, sensor=False)
    p_sensed = dual_point(X[3:6])
    if extent is None:  # a contact point at distance d from P_r has dual points near 1/d
        extent = float(np.clip(max(3.0 / _nearest_contact(task, X, states),
                                   1.5 * np.abs(p_sensed[np.isfinite(p_sensed)]).max(initial=0.0)), 15.0, 150.0))
    ticks = np.linspace(-extent, extent, n)
    gx, gy = np.meshgrid(ticks, ticks)
    P = np.stack([gx.ravel(), gy.ravel()], -1)
    Xq = np.broadcast_to(X[:6], (len(P), 6)).copy()
    singles = [s for s in states if len(task.state(s).contacts) == 1]
    multis = [s for s in states if len(task.state(s).contacts) > 1]

    gens = fdr.generators(X[None, :])   # every grid point shares the sensed configuration

    def dgr(sname: str, sign: float) -> NDArray:
        G = fdr.state_generators(gens, task.state(sname).contacts)[0]
        w = _wrench_of_dual(P, sign) / np.array([1.0, 1.0, fdr.length])  # the cone's torque scale
        return _in_cone(G, w)

    def cc_dc(sname: str, sign: float) -> tuple[NDArray, NDArray]:
        (name,) = task.state(sname).contacts
        w = _wrench_of_dual(P, sign)
        centre, half = fdr.direction_cone(name, Xq)
        ang = np.angle(np.exp(1j * (np.arctan2(w[:, 1], w[:, 0]) - centre)))
        dc = np.abs(ang) <= half
        lo, hi = fdr.torque_range(name, Xq, w[:, :2])
        cc = (w[:, 2] >= lo - 1e-12) & (w[:, 2] <= hi + 1e-12)
        return cc, dc

    fig, axes = plt.subplots(2, 3, figsize=(15, 9.6))
    _physical(axes[0, 0], task, X)
    _cspace(axes[0, 1], task, X, states)
    colour = {s: COLOURS[i % len(COLOURS)] for i, s in enumerate(states)}
    for ax, sname, tag in zip((axes[0, 2], axes[1, 0]), singles[:2], ("(c)", "(d)")):
        (cp, dp), (cm, dm) = cc_dc(sname, 1.0), cc_dc(sname, -1.0)
        h1 = _signed(ax, (gx, gy), cp, cm, gx.shape, "tab:gray", extent, f"cc of {sname}")
        h2 = _signed(ax, (gx, gy), dp, dm, gx.shape, colour[sname], extent, f"dc of {sname}")
        ax.legend(handles=[h1, h2], fontsize=7, loc="upper right")
        _dual_axes(ax, extent, f"{tag} {sname}: contact-point region cc and direction region dc")
    for ax in (axes[0, 2], axes[1, 0])[len(singles[:2]):]:
        ax.set_axis_off()
    ax = axes[1, 1]
    handles = [_signed(ax, (gx, gy), dgr(s, 1.0), dgr(s, -1.0), gx.shape, colour[s], extent, f"DGr of {s}")
               for s in singles]
    if handles:
        ax.legend(handles=handles, fontsize=7, loc="upper right")
    _dual_axes(ax, extent, "(e) DGr of the single-contact states")
    ax = axes[1, 2]
    handles = [_signed(ax, (gx, gy), dgr(s, 1.0), dgr(s, -1.0), gx.shape, colour[s], extent, f"DGr of {s}")
               for s in multis or singles]
    b = task.bounds
    corners = np.array([[sx, sy, st] for sx in (-1, 1) for sy in (-1, 1) for st in (-1, 1)], float) \
        * [b.sensor_force, b.sensor_force, b.sensor_torque]
    box = dual_point(X[3:6] + corners)
    ax.plot(*box.T, "k.", ms=4, label="sensor box corners")
    if np.all(np.isfinite(p_sensed)):
        ax.plot(*p_sensed, "ko", mfc="none", ms=9)
        sign = "+" if X[5] > 0 else "−"
        ax.annotate(f"sensed (τ {sign})", p_sensed, fontsize=7, xytext=(6, 6), textcoords="offset points")
    import matplotlib.lines as mlines

    handles.append(mlines.Line2D([], [], color="k", marker="o", mfc="none", ls="", label="sensed wrench"))
    ax.legend(handles=handles, fontsize=7, loc="upper right")
    _dual_axes(ax, extent, "(f) DGr of the multi-contact states, sensed wrench and its box")
    fig.suptitle(f"task {task.name!r}, contact={contact}, block={block}: sample x={X[0]:.4f} m, y={X[1]:.4f} m, "
                 f"φ={np.degrees(X[2]):.1f}°, f=({X[3]:.2f}, {X[4]:.2f}) N, τ={X[5]:.3f} N·m   "
                 "(dual regions: τ>0 filled, τ<0 hatched)", fontsize=10)
    return save_figure(fig, out, tight=True)
