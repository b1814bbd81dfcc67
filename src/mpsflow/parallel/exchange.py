"""Particles between MPI ranks: migration to the owners, the halo, field updates.

Each rank owns the particles in its box of a :class:`~.partition.Partition` and holds,
after them, copies of the particles of other ranks within one cell of its box (its
halo; a cell is ``re_max + skin`` wide).  Between two neighbour-list rebuilds no
particle moves more than ``skin / 2``, so the halo holds every particle within
``re_max`` of an owned one and the same send lists serve until the next rebuild:

- :meth:`Exchange.migrate` sends every owned particle whose cell now lies in another
  rank's box to that rank (all its per-particle arrays, the global ``id`` among them);
  :meth:`Exchange.repartition` does so for a new partition (any rank to any rank);
- :meth:`Exchange.build_halo` sends each neighbour rank the owned particles within one
  cell of its box and keeps those send lists;
- :meth:`Exchange.refresh` copies fields from the owners to the halo copies after a
  stage wrote them, one message each way per neighbour rank;
- :meth:`Exchange.any` is the collective "does any rank want a rebuild".

Only neighbour ranks (boxes within one cell of each other) exchange messages: a
particle that moved less than a cell since the last rebuild is owned by a neighbour,
and that is asserted.  Messages are received in increasing rank order, so the local
order of the particles, and with it every result, is the same run after run.
:attr:`Exchange.messages` and :attr:`Exchange.bytes` count what this rank sent.

mpi4py is imported by the caller (a communicator is passed in), never by ``mpsflow``.
"""

from __future__ import annotations

import numpy as np

from .partition import Partition

_TAG_PARTICLES = 11
_TAG_FIELDS = 12


class ExchangeError(RuntimeError):
    """Particles went astray: an owner that is not a neighbour rank."""


def neighbour_ranks(partition: Partition, rank: int) -> list[int]:
    """The ranks whose boxes lie within one cell of ``rank``'s box (sides, edges and
    corners touching included), in increasing order."""
    lo, hi = partition.boxes[rank]
    return [r for r, (lo_r, hi_r) in enumerate(partition.boxes)
            if r != rank and np.all(lo_r <= hi) and np.all(hi_r >= lo)]


def take(arrays: dict[str, np.ndarray], index: np.ndarray) -> dict[str, np.ndarray]:
    """The rows ``index`` of every array."""
    return {k: v[index] for k, v in arrays.items()}


def join(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The arrays of ``parts`` one after the other (the keys of the first)."""
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


class Exchange:
    """The particle traffic of one rank (``comm``: an mpi4py communicator)."""

    def __init__(self, comm, partition: Partition):
        if partition.ranks != comm.Get_size():
            raise ValueError(f"a partition into {partition.ranks} boxes for "
                             f"{comm.Get_size()} ranks")
        self.comm = comm
        self.rank = comm.Get_rank()
        self.partition = partition
        self.neighbours = neighbour_ranks(partition, self.rank)
        self.send_lists: dict[int, np.ndarray] = {}  # owned indices each neighbour gets
        self.halo_slices: dict[int, slice] = {}  # where its particles sit in my arrays
        self.messages = 0
        self.bytes = 0

    # ------------------------------------------------------------ at rebuilds
    def _swap(self, outgoing: dict[int, dict[str, np.ndarray]]) -> list[dict]:
        """One message of arrays to and from every neighbour; what came, in rank order."""
        requests = [self.comm.isend(outgoing[r], dest=r, tag=_TAG_PARTICLES)
                    for r in self.neighbours]
        incoming = [self.comm.recv(source=r, tag=_TAG_PARTICLES) for r in self.neighbours]
        for r in self.neighbours:
            self.messages += 1
            self.bytes += sum(a.nbytes for a in outgoing[r].values())
        for req in requests:
            req.wait()
        return incoming

    def migrate(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The particles this rank owns after moving: ``arrays`` (this rank's particles,
        ``pos`` among the keys) without those that left, plus those that came, sorted
        by ``id``."""
        owner = self.partition.owner(arrays["pos"])
        leaving = (owner != self.rank) & ~np.isin(owner, self.neighbours)
        if np.any(leaving):
            raise ExchangeError(f"rank {self.rank}: {int(leaving.sum())} particles moved "
                                "further than a cell since the last rebuild")
        came = self._swap({r: take(arrays, owner == r) for r in self.neighbours})
        mine = join([take(arrays, owner == self.rank), *came])
        return take(mine, np.argsort(mine["id"], kind="stable"))

    def repartition(self, arrays: dict[str, np.ndarray],
                    partition: Partition) -> dict[str, np.ndarray]:
        """The particles this rank owns in ``partition``, a new cut of the same ranks:
        every particle goes to its new owner, whichever rank that is (one all-to-all),
        sorted by ``id``.  This exchange then serves ``partition``; build the halo
        next."""
        owner = partition.owner(arrays["pos"])
        size = self.comm.Get_size()
        outgoing = [take(arrays, owner == r) for r in range(size)]
        came = self.comm.alltoall(outgoing)
        for r in range(size):
            if r != self.rank:
                self.messages += 1
                self.bytes += sum(a.nbytes for a in outgoing[r].values())
        self.partition = partition
        self.neighbours = neighbour_ranks(partition, self.rank)
        mine = join(came)
        return take(mine, np.argsort(mine["id"], kind="stable"))

    def build_halo(self, owned: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Owned particles then the halo: copies of every neighbour's particles within
        one cell of this rank's box, grouped by rank.  Keeps the send lists for
        :meth:`refresh`."""
        n = owned["pos"].shape[0]
        me = np.full(n, self.rank)
        self.send_lists = {r: self.partition.halo(owned["pos"], me, r)
                           for r in self.neighbours}
        came = self._swap({r: take(owned, idx) for r, idx in self.send_lists.items()})
        self.halo_slices = {}
        start = n
        for r, part in zip(self.neighbours, came, strict=True):
            count = part["pos"].shape[0]
            self.halo_slices[r] = slice(start, start + count)
            start += count
        return join([owned, *came])

    # ------------------------------------------------------------ between stages
    def refresh(self, *fields: np.ndarray) -> None:
        """Overwrite the halo copies of ``fields`` (float64 arrays ``(N,)`` or ``(N, k)``
        over owned + halo particles) with the owners' values, in place."""
        from mpi4py import MPI

        for f in fields:  # written through 2D views of them
            if f.dtype != np.float64 or not f.flags.c_contiguous:
                raise TypeError(f"refresh takes contiguous float64 fields, not {f.dtype}")
        columns = [f.reshape(f.shape[0], -1) for f in fields]
        width = sum(c.shape[1] for c in columns)
        requests = []
        received = {}
        for r, where in self.halo_slices.items():
            if where.stop > where.start:
                received[r] = np.empty((where.stop - where.start, width))
                requests.append(self.comm.Irecv(received[r], source=r, tag=_TAG_FIELDS))
        for r, idx in self.send_lists.items():
            if idx.size:
                buf = np.concatenate([c[idx] for c in columns], axis=1)
                requests.append(self.comm.Isend(buf, dest=r, tag=_TAG_FIELDS))
                self.messages += 1
                self.bytes += buf.nbytes
        MPI.Request.Waitall(requests)
        for r, buf in received.items():
            where = self.halo_slices[r]
            k = 0
            for c in columns:
                c[where] = buf[:, k:k + c.shape[1]]
                k += c.shape[1]

    def any(self, flag: bool) -> bool:
        """Whether ``flag`` holds on any rank (collective)."""
        from mpi4py import MPI

        return bool(self.comm.allreduce(bool(flag), op=MPI.LOR))

    def counters(self) -> tuple[int, int]:
        """``(messages, bytes)`` this rank sent since the last call; resets them."""
        out = (self.messages, self.bytes)
        self.messages = self.bytes = 0
        return out
