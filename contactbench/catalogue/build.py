"""The catalogue computed from the geometry: states, witnesses and G-Nom (no cache).

The geometries are the nominal one and ``N_DEVIATED`` deviated ones, fixed by
``CATALOGUE_SEED``, with every vertex on the rim of its bound (block vertices
``shape + block_position``, peg vertices ``shape``): the widest per-vertex deviations.
:mod:`~contactbench.catalogue.search` finds the contact sets each realizes,
:mod:`~contactbench.catalogue.adjacency` joins them into G-Nom.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from contactbench.catalogue.adjacency import make_or_break_pairs, vertex_on_vertex_pairs
from contactbench.catalogue.search import Probe, deviated_geometries, search
from contactbench.catalogue.states import Catalogue, State, StateGraph, TaskModel, Witness, state_key
from contactbench.errors import TaskError
from contactbench.geometry import peg_frame


__all__ = ["compute_catalogue", "ALGORITHM_VERSION", "WITNESS_CLEARANCE"]

ALGORITHM_VERSION = 2  # 2: adjacency gradients place the peg frame with the grasp angle
WITNESS_CLEARANCE = 1e-3  # m: clearance beyond which a nominal witness is preferred


def compute_catalogue(task: TaskModel) -> Catalogue:
    """Compute the catalogue and G-Nom from the geometry (no cache).

    Parameters
    ----------
    task : Task
        The task: its nominal geometry and the geometries deviated within its bounds are
        searched.

    Returns
    -------
    Catalogue
        The states (E0 first, the task's named states by their names) and G-Nom."""
    geometries = [task.nominal_geometry()] + deviated_geometries(task)
    found = [search(task, gi, g) for gi, g in enumerate(geometries)]
    cname = np.array([c.name for c in task.all_contacts])
    # best candidate per contact set and per geometry
    best: dict[frozenset[str], dict[int, tuple[float, NDArray]]] = {}
    for fd in found:
        if not len(fd.q):
            continue
        keys, inv = np.unique(fd.holds, axis=0, return_inverse=True)
        inv = inv.ravel()
        for k, row in enumerate(keys):
            members = np.flatnonzero(inv == k)
            j = members[np.argmax(fd.clearance[members])]
            best.setdefault(frozenset(cname[row]), {})[fd.geometry] = (float(fd.clearance[j]), fd.q[j])

    def witness_of(per_geom: dict[int, tuple[float, NDArray]]) -> Witness:
        gi = max(per_geom, key=lambda g: (min(per_geom[g][0], WITNESS_CLEARANCE), g == 0, -g))
        return Witness(geometries[gi], per_geom[gi][1])

    named = {cs: n for n, cs in task.state_names.items()}
    for n, cs in task.state_names.items():
        if cs not in best:
            raise TaskError(task.source, f"states.{n}", f"{sorted(cs)} is not realizable on any "
                                                        "geometry the bounds allow")
    if task.goal and task.goal not in best:
        raise TaskError(task.source, "insertion.goal", "the goal contacts are not realizable")
    order = [cs for cs in task.state_names.values()]
    order += sorted((cs for cs in best if cs not in named), key=lambda cs: (len(cs), state_key(cs)))
    states = [State("E0", frozenset(), _free_witness(task))]
    states += [State(named.get(cs, state_key(cs)), cs, witness_of(best[cs])) for cs in order]
    names = [s.name for s in states]
    index = {s.contacts: i for i, s in enumerate(states)}

    clearest = {cs: {g: per[g][1] for g in sorted(per, key=lambda g: -per[g][0])} for cs, per in best.items()}
    edges = make_or_break_pairs(task, geometries, states, clearest)
    edges |= vertex_on_vertex_pairs(task, geometries, index, names)
    return Catalogue(tuple(states), StateGraph(tuple(names), frozenset(edges)))


def _free_witness(task: TaskModel) -> Witness:
    """A nominal pose in the workspace with the peg far from the block (E0's witness)."""
    g = task.nominal_geometry()
    probe = Probe(task, g)
    lo, hi = task.workspace.low, task.workspace.high
    for fy in (0.9, 0.75, 0.5, 0.25):
        for fx in (0.5, 0.25, 0.75, 0.1, 0.9):
            q = np.array([lo[0] + fx * (hi[0] - lo[0]), lo[1] + fy * (hi[1] - lo[1]), (lo[2] + hi[2]) / 2])
            origin, theta = peg_frame(q, g.grasp)
            res = probe.evaluate(origin[None], np.array([theta]))
            if res["ok"][0] and not res["holds"].any():
                return Witness(g, q)
    raise TaskError(task.source, "workspace", "holds no pose where the peg is free of the block")

