"""ParticleSet: the particles of a scene as a struct of arrays.

Kinds: FLUID, WALL (one row on the boundary; pressure unknowns with Neumann rows) and DUMMY
(layers outside the wall; not unknowns, eliminated through their parent wall particle).
Distribution-ready from the start: every particle has a global id ``gid`` that never changes,
the first ``n_owned`` particles are owned by this rank and the rest are ghosts (halo copies).
A serial run owns everything.
"""
from dataclasses import dataclass, fields

import numpy as np

FLUID = 0
WALL = 1
DUMMY = 2
KIND_NAMES = {FLUID: "fluid", WALL: "wall", DUMMY: "dummy"}


@dataclass
class ParticleSet:
    """The particles of a scene or of a rank's part of it, one array per field (module
    docstring); the fields' units are noted beside them."""
    x: np.ndarray                      # (n, 2) position [m]
    kind: np.ndarray                   # (n,) int8 FLUID / WALL / DUMMY
    vol: np.ndarray                    # (n,) volume m / rho0 [m^2]
    gid: np.ndarray                    # (n,) int64 global id
    u: np.ndarray = None               # (n, 2) velocity [m/s]
    p: np.ndarray = None               # (n,) pressure [Pa]
    rho: np.ndarray = None             # (n,) density [kg/m^3]
    normal: np.ndarray = None          # (n, 2) outward unit normal of wall particles (bisector at corners)
    face_normals: np.ndarray = None    # (n, 2, 2) the two wall-face normals meeting at a wall particle
    parent: np.ndarray = None          # (n,) int64 local index of a dummy's parent wall particle, else -1
    offset: np.ndarray = None          # (n, 2) dummy position relative to its parent [m]
    free_surface: np.ndarray = None    # (n,) bool, Dirichlet p = 0
    n_owned: int = -1

    def __post_init__(self):
        n = self.x.shape[0]
        zeros2 = lambda: np.zeros((n, 2))
        self.x = np.ascontiguousarray(self.x, dtype=np.float64)
        self.kind = np.ascontiguousarray(self.kind, dtype=np.int8)
        self.vol = np.ascontiguousarray(self.vol, dtype=np.float64)
        self.gid = np.ascontiguousarray(self.gid, dtype=np.int64)
        self.u = zeros2() if self.u is None else np.ascontiguousarray(self.u, dtype=np.float64)
        self.p = np.zeros(n) if self.p is None else np.ascontiguousarray(self.p, dtype=np.float64)
        self.rho = np.zeros(n) if self.rho is None else np.ascontiguousarray(self.rho, dtype=np.float64)
        self.normal = zeros2() if self.normal is None else np.ascontiguousarray(self.normal, dtype=np.float64)
        if self.face_normals is None:
            self.face_normals = np.repeat(self.normal[:, None, :], 2, axis=1)
        self.parent = np.full(n, -1, np.int64) if self.parent is None else np.asarray(self.parent, np.int64)
        self.offset = zeros2() if self.offset is None else np.ascontiguousarray(self.offset, dtype=np.float64)
        self.free_surface = (np.zeros(n, bool) if self.free_surface is None
                             else np.ascontiguousarray(self.free_surface, dtype=bool))
        if self.n_owned < 0:
            self.n_owned = n
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray) and v.shape[0] != n:
                raise ValueError(f"ParticleSet.{f.name} has {v.shape[0]} entries, expected {n}")

    def __len__(self):
        return self.x.shape[0]

    def count(self, kind, owned_only=True):
        """The number of particles of ``kind`` (FLUID, WALL or DUMMY), owned ones only unless
        owned_only is False."""
        kinds = self.kind[: self.n_owned] if owned_only else self.kind
        return int(np.count_nonzero(kinds == kind))

    @property
    def n_fluid(self):
        """The number of owned fluid particles."""
        return self.count(FLUID)

    @property
    def n_wall(self):
        """The number of owned wall particles."""
        return self.count(WALL)

    @property
    def n_dummy(self):
        """The number of owned dummy particles."""
        return self.count(DUMMY)

    def owned_mask(self):
        """True for this rank's particles, False for ghosts."""
        m = np.zeros(len(self), bool)
        m[: self.n_owned] = True
        return m

    def mask(self, kind):
        """True for the particles (owned and ghosts) of ``kind``."""
        return self.kind == kind

    def take(self, index):
        """A new ParticleSet of the particles ``index`` (in that order), parents remapped; every
        dummy's parent must be among them. All taken particles are owned."""
        index = np.asarray(index, np.int64)
        newpos = np.full(len(self), -1, np.int64)
        newpos[index] = np.arange(index.shape[0])
        parent = self.parent[index]
        has = parent >= 0
        parent[has] = newpos[parent[has]]
        if np.any(parent[has] < 0):
            raise ValueError("take(): a dummy's parent wall particle was not taken")
        kw = {f.name: getattr(self, f.name)[index] for f in fields(self)
              if isinstance(getattr(self, f.name), np.ndarray)}
        kw["parent"] = parent
        return ParticleSet(**kw, n_owned=index.shape[0])

    @staticmethod
    def concat(parts):
        """Concatenates particle sets (parents offset accordingly; gids kept)."""
        kw = {}
        offs = np.cumsum([0] + [len(p) for p in parts[:-1]])
        for f in fields(ParticleSet):
            if f.name == "n_owned":
                continue
            arrs = [getattr(p, f.name) for p in parts]
            if f.name == "parent":
                arrs = [np.where(a >= 0, a + o, -1) for a, o in zip(arrs, offs)]
            kw[f.name] = np.concatenate(arrs)
        return ParticleSet(**kw)
