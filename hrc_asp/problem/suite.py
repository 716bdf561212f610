"""The benchmark suite: named problems made of published assembly data, read from a data folder.

Each :class:`SuiteEntry` names one product of published data (``salbp/tonge70``, ``sop/ESC78``,
``mishra-deb/motor-drive``): its citation, the original files (path in the data folder and
sha256), the importer that reads them, its size and order strength, its reference (a published
optimum or best-known value, where one exists for this objective) and what had to be derived
because the source lacks it (:mod:`hrc_asp.problem.derive`, for the SALBP graphs).

The data files are their publishers'; this package holds none of them. They are read from the
data folder given as ``data_dir`` or by the environment variable :data:`DATA_ENV`
(``HRC_ASP_DATA``), whose layout is that of the published collection: ``salbp/*.IN2``,
``sop/instances/*.sop``, ``mishra_deb/*.csv``. A file whose sha256 differs from the registry's
is refused. :func:`~hrc_asp.problem.io.load_problem` takes an entry's name wherever it takes a
problem.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hrc_asp.errors import ProblemError
from hrc_asp.problem.derive import derive_assembly, derived_tool_count
from hrc_asp.problem.importers import import_problem
from hrc_asp.problem.importers.mishra_deb import read_mishra_deb
from hrc_asp.problem.io import register_named_problems
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.suite_entries import MISHRA_DEB_FILES, SALBP, SOP, SOP_SOURCES

#: The environment variable that names the data folder.
DATA_ENV = "HRC_ASP_DATA"
#: The families of entries: an entry's name is ``family/name``.
FAMILIES = ("salbp", "sop", "mishra-deb")

SCHOLL_1993 = ("Scholl, A. (1993). Data of Assembly Line Balancing Problems. Schriften zur "
               "Quantitativen Betriebswirtschaftslehre 16/93, TH Darmstadt")
TSPLIB_SOP = ("Reinelt, G. (1991). TSPLIB - A Traveling Salesman Problem Library. ORSA J. "
              "Comput. 3(4), 376-384 (sequential ordering problems, TSPLIB 1995)")
MISHRA_DEB = ("Mishra, A., Deb, S. (2019). Assembly sequence optimization using a flower "
              "pollination algorithm-based approach. J Intell Manuf 30, 461-482, "
              "doi:10.1007/s10845-016-1261-7; Mishra & Deb (2016), CAD/CAM, Robotics and "
              "Factories of the Future, Springer LNME")


@dataclass(frozen=True)
class DataFile:
    """One published file an entry is read from: its path in the data folder and its sha256."""

    path: str
    sha256: str


@dataclass(frozen=True)
class Reference:
    """What is published about an entry's optimum, in the source's own units.

    ``status``: ``"optimal"`` (``value`` is the proven optimum), ``"best_known"`` (``value``
    is the best known, ``lower_bound`` the best proven bound) or ``"none"`` (nothing published
    for this objective).
    """

    status: str
    value: float | None = None
    lower_bound: float | None = None
    source: str = ""


@dataclass(frozen=True)
class SuiteEntry:
    """One named problem of the suite (see the module's description)."""

    name: str
    citation: str
    files: tuple[DataFile, ...]  # the first is the original file the entry is named after
    importer: str
    tasks: int
    order_strength: float  # percent of the task pairs the precedence orders
    tools: int
    setups: int  # setup attributes besides the tool
    reference: Reference
    derivation: str = ""  # what hrc_asp.problem.derive added ("": nothing)

    @property
    def family(self) -> str:
        """``salbp``, ``sop`` or ``mishra-deb``."""
        return self.name.partition("/")[0]


def _salbp_entries() -> list[SuiteEntry]:
    entries = []
    for stem, original, tasks, strength, sha256 in SALBP:
        citation = SCHOLL_1993 + (f"; original graph: {original}" if original else "")
        entries.append(SuiteEntry(
            name=f"salbp/{stem.lower()}", citation=citation,
            files=(DataFile(f"salbp/{stem}.IN2", sha256),), importer="salbp-in2", tasks=tasks,
            order_strength=strength, tools=derived_tool_count(tasks), setups=0,
            reference=Reference("none", source="no published optimum for this objective"),
            derivation="tools, tool change time, time corrections and preferences "
                       "(hrc_asp.problem.derive)"))
    return entries


def _sop_entries() -> list[SuiteEntry]:
    entries = []
    for stem, nodes, strength, sha256, value, status, bound, sources in SOP:
        entries.append(SuiteEntry(
            name=f"sop/{stem}", citation=TSPLIB_SOP,
            files=(DataFile(f"sop/instances/{stem}.sop", sha256),), importer="tsplib-sop",
            tasks=nodes, order_strength=strength, tools=1, setups=1,
            reference=Reference(status, float(value), float(bound),
                                "; ".join(SOP_SOURCES[key] for key in sources))))
    return entries


#: Mishra & Deb's products: (entry name, product, its precedence file, tools, directions,
#: order strength %, counted changes).
_MISHRA_DEB = (
    ("mishra-deb/motor-drive", "motor_drive", "motor_drive_12_precedence_matrix.csv", 12, 8,
     80.3, ("tool", "direction")),
    ("mishra-deb/motor-drive-tools", "motor_drive", "motor_drive_12_precedence_matrix.csv", 12,
     8, 80.3, ("tool",)),
    ("mishra-deb/punching-machine", "punching_machine",
     "punching_machine_16_precedence_matrix.csv", 16, 6, 65.83, ("tool", "direction")),
    ("mishra-deb/punching-machine-tools", "punching_machine",
     "punching_machine_16_precedence_matrix.csv", 16, 6, 65.83, ("tool",)),
)
#: The parts table (tools and directions) of Mishra & Deb's products.
_PARTS_FILE = "mishra_deb/tools_directions_transcribed.csv"


def _mishra_deb_entries() -> list[SuiteEntry]:
    entries = []
    for name, _, precedence, parts, tools, strength, counted in _MISHRA_DEB:
        path = f"mishra_deb/{precedence}"
        entries.append(SuiteEntry(
            name=name, citation=MISHRA_DEB,
            files=(DataFile(path, MISHRA_DEB_FILES[path]),
                   DataFile(_PARTS_FILE, MISHRA_DEB_FILES[_PARTS_FILE])),
            importer="mishra-deb-csv", tasks=parts, order_strength=strength, tools=tools,
            setups=int("direction" in counted),
            reference=Reference("none", source="the papers report sequences, not a proven "
                                "optimum; counted: " + " + ".join(f"{c} changes"
                                                                  for c in counted))))
    return entries


#: Every entry by name, in listing order: by family, then by size.
ENTRIES: dict[str, SuiteEntry] = {e.name: e for family in (
    _salbp_entries(), _mishra_deb_entries(), _sop_entries())
    for e in sorted(family, key=lambda e: (e.tasks, e.name.lower()))}


def entry_names() -> list[str]:
    """The names of every entry, in listing order."""
    return list(ENTRIES)


def is_suite_name(text: str) -> bool:
    """Whether ``text`` is spelled as an entry name (``family/...`` of a known family)."""
    family, slash, rest = text.partition("/")
    return bool(slash and rest) and family.lower() in FAMILIES


def lookup(name: str) -> SuiteEntry:
    """The entry of ``name`` (exact, or the one entry that matches ignoring case); an unknown
    name raises :class:`~hrc_asp.errors.ProblemError` that suggests close ones."""
    if name in ENTRIES:
        return ENTRIES[name]
    folded = [e for e in ENTRIES if e.lower() == name.lower()]
    if len(folded) == 1:
        return ENTRIES[folded[0]]
    family, _, rest = name.lower().partition("/")
    # Within the family where one is named (its prefix would make every name look close).
    by_rest = {e.partition("/")[2].lower(): e for e in ENTRIES if e.startswith(family + "/")}
    if not by_rest:
        by_rest, rest = {e.lower(): e for e in ENTRIES}, name.lower()
    close = [by_rest[c] for c in difflib.get_close_matches(rest, by_rest, n=3, cutoff=0.6)]
    hint = f"did you mean {', '.join(close)}?" if close else \
        "'hrc-asp problems' lists the entries"
    raise ProblemError(f"{name}: no such suite entry ({hint})")


def data_folder(data_dir: str | Path | None = None) -> Path:
    """The data folder: ``data_dir``, else the one :data:`DATA_ENV` names; raises
    :class:`~hrc_asp.errors.ProblemError` when neither is given or it is no folder."""
    given = data_dir if data_dir is not None else os.environ.get(DATA_ENV) or None
    if given is None:
        raise ProblemError(f"no data folder: set {DATA_ENV} or pass --data-dir (the folder "
                           "of the published salbp/, sop/ and mishra_deb/ data)")
    folder = Path(given)
    how = "" if data_dir is not None else f" (from {DATA_ENV})"
    if not folder.is_dir():
        raise ProblemError(f"{folder}: no such data folder{how}")
    return folder


def sha256_file(path: Path) -> str:
    """The sha256 of a file's bytes, as hex."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def file_status(entry: SuiteEntry, data_dir: str | Path | None = None) -> str:
    """``"ok"``, ``"missing"`` (some file is not there), ``"checksum differs"`` or ``"no data
    folder"``: whether the entry can be loaded from the data folder."""
    try:
        folder = data_folder(data_dir)
    except ProblemError:
        return "no data folder"
    for file in entry.files:
        path = folder / file.path
        if not path.is_file():
            return "missing"
        if sha256_file(path) != file.sha256:
            return "checksum differs"
    return "ok"


def checked_paths(entry: SuiteEntry, data_dir: str | Path | None = None) -> tuple[Path, ...]:
    """The entry's files in the data folder, each checked against its sha256; a missing file
    or another checksum raises :class:`~hrc_asp.errors.ProblemError` (one line)."""
    folder = data_folder(data_dir)
    paths = []
    for file in entry.files:
        path = folder / file.path
        if not path.is_file():
            raise ProblemError(f"{entry.name}: {path}: no such file (looked in the data folder "
                               f"{folder}; the published {file.path} belongs there)")
        digest = sha256_file(path)
        if digest != file.sha256:
            raise ProblemError(f"{entry.name}: {path}: sha256 {digest[:16]}... differs from "
                               f"the published file's {file.sha256[:16]}...; refused")
        paths.append(path)
    return tuple(paths)


def _read_salbp(entry: SuiteEntry, paths: tuple[Path, ...]) -> AssemblyProblem:
    return derive_assembly(import_problem(paths[0]), entry.name)


def _read_sop(entry: SuiteEntry, paths: tuple[Path, ...]) -> AssemblyProblem:
    return import_problem(paths[0])


def _read_mishra_deb(entry: SuiteEntry, paths: tuple[Path, ...]) -> AssemblyProblem:
    _, product, _, _, _, _, counted = next(row for row in _MISHRA_DEB if row[0] == entry.name)
    return read_mishra_deb(paths[0], paths[1], product, setups=counted)


#: How each importer makes the entry's problem of its checked files.
_READERS: dict[str, Callable[[SuiteEntry, tuple[Path, ...]], AssemblyProblem]] = {
    "salbp-in2": _read_salbp, "tsplib-sop": _read_sop, "mishra-deb-csv": _read_mishra_deb}


@functools.lru_cache(maxsize=64)
def _build(name: str, paths: tuple[Path, ...]) -> AssemblyProblem:
    entry = ENTRIES[name]
    problem = _READERS[entry.importer](entry, paths)
    return problem.replace(name=entry.name, source=entry.name)


def load_entry(name: str, data_dir: str | Path | None = None) -> AssemblyProblem:
    """The problem of the suite entry ``name`` (see :func:`lookup`), read from the data folder
    (:func:`data_folder`) after checking every file's sha256; its name and source are the
    entry's name. Built once per process and folder (the files are checked every time)."""
    entry = lookup(name)
    return _build(entry.name, checked_paths(entry, data_dir))


def source_offset(entry: SuiteEntry, problem: AssemblyProblem) -> float:
    """What every sequence's time of the entry's problem holds besides the source's own
    objective, the same for every sequence: the tasks' base times for an SOP (whose objective
    is the path cost) and for Mishra & Deb's products (whose objective counts the changes); 0
    for the SALBP graphs (their derived problem is its own objective). A sequence time minus
    this is in the source's units, comparable with :attr:`SuiteEntry.reference`."""
    if entry.family in ("sop", "mishra-deb"):
        return sum(float(t.base_time) for t in problem.tasks)
    return 0.0


def _named_problem(text: str) -> AssemblyProblem | None:
    """For :func:`~hrc_asp.problem.io.load_problem`: an entry's problem when ``text`` is an
    entry's name (or spelled as one, for which an unknown name raises), else None."""
    if not is_suite_name(text) or text.endswith("+hrc"):
        return None  # NAME+hrc: hrc_asp.problem.hrc_data derives its HRC data
    if text not in ENTRIES and Path(text).exists():
        return None  # a file of that name: load_problem reads it
    return load_entry(text)


register_named_problems(_named_problem)
