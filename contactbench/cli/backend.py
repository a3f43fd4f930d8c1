"""``--backend`` and ``--address``: where the parallel commands (generate, study, plan, execute)
run their jobs (see contactbench.backends)."""

from __future__ import annotations

import argparse

from contactbench.cli.lazy import Choices, library

__all__ = ["add_backend_arguments", "backend_from"]


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """The two options, in a group of their own."""
    g = parser.add_argument_group("where the jobs run")
    g.add_argument("--backend", choices=Choices(library("backends", "BACKENDS")), default=None,
                   help="local processes (default), or Ray tasks (needs the extra [ray]); the results are the same, "
                        "and a run started on one resumes on the other")
    g.add_argument("--address", default=None, metavar="ADDR",
                   help="with --backend ray: the cluster (`ray start --head` prints it; 'auto': the one this machine "
                        "is in); default: a Ray instance of this machine with --workers CPUs")


def backend_from(args: argparse.Namespace) -> dict:
    """The keyword arguments ``backend`` and ``address`` of the library's functions (without
    ``--backend``, none: the library's default, contactbench.backends.DEFAULT_BACKEND)."""
    return {"address": args.address} if args.backend is None else {"backend": args.backend, "address": args.address}
