"""The contact-state catalogue (G-Nom's nodes) and its adjacency (G-Nom's arcs).

A *state* is a set of basic contacts that can hold together, without interpenetration, with
the gripper inside the workspace, on the nominal geometry or on some geometry the bounds
allow (docs/architecture.md §3). The catalogue is computed from the geometry only, in three rooms:

* :mod:`~contactbench.catalogue.search`: the contact poses each geometry realizes (a sliced
  C-space of segment intersections, tested for interpenetration and the workspace);
* :mod:`~contactbench.catalogue.adjacency`: G-Nom's arcs (contacts made or broken together,
  and vertex-on-vertex transitions);
* :mod:`~contactbench.catalogue.build` assembles states and witnesses, and
  :mod:`~contactbench.catalogue.cache` keeps the result in memory and on disk.

Each state keeps a witness (a geometry and a gripper pose) at which exactly its contacts
hold. Use :attr:`contactbench.Task.states` and :attr:`contactbench.Task.graph`; this
package is what they call. It stands below the task model: it reads a task's geometry, bounds
and contacts (its type named for type checkers only) and imports nothing of ``contactbench.task``.
"""

from contactbench.catalogue.build import compute_catalogue
from contactbench.catalogue.cache import cache_dir, catalogue, catalogue_key, is_cached
from contactbench.catalogue.search import contact_poses, contact_sets, contacts_at, deviated_geometries
from contactbench.catalogue.states import Catalogue, State, StateGraph, Witness, state_key

__all__ = ["Witness", "State", "StateGraph", "Catalogue", "catalogue", "catalogue_key", "compute_catalogue",
           "is_cached", "cache_dir", "contact_poses", "contacts_at", "contact_sets", "deviated_geometries",
           "state_key"]
