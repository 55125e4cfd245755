"""What a complete simulation store holds, recorded when it is finished and checked on open.

A store's files can be damaged after it was written (a chunk deleted or cut short by a failed
copy, a metadata file edited), and Zarr reads a missing chunk as its fill value: a deleted
chunk of ``frames/voltage`` would read as voltage 0, a real resting voltage. So
:class:`~mech2ep.data.store.StoreWriter` records, when it finishes a store, every file the
store holds: the root attributes get ::

    "integrity": {
      "format": 1,
      "checksum": "crc32",
      "files": {"frames/voltage/c/3/0": "1224 0a1b2c3d", ...},   # bytes, CRC-32 (hex)
      "chunks": {"frames/voltage": 100, "reference/scar": 0, ...}  # chunk files per array
    }

for every file but the root ``zarr.json`` itself (which holds the record). Chunks that Zarr
did not write (all fill value, e.g. an all-false ``reference/scar``) are not listed and read
as the fill value, as written. Three checks use the record:

- :func:`check_on_open` (every :func:`~mech2ep.data.store.open_store`): every recorded file
  exists with its recorded size, and every array's metadata is valid JSON with a numeric
  dtype and only the codecs a store uses (a ``pickle`` codec is refused, never run). One
  ``stat`` per file locally, one listing for an fsspec URL.
- :func:`verify_store` (``mech2ep dataset verify``): the same, plus every file's CRC-32 and no
  chunk file that the record does not list.
- :func:`read_failure`: a chunk that fails to decode anyway names the store, array and chunk.

A store written before records were kept opens as before and is "unverified"; ``dataset
verify`` then decodes every chunk of it instead.
"""

from __future__ import annotations

import json
import os
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mech2ep.data.remote import first_line, is_url, open_url
from mech2ep.errors import Mech2epError

__all__ = [
    "RECORD_KEY",
    "StoreFiles",
    "Verdict",
    "check_on_open",
    "damage",
    "make_record",
    "read_failure",
    "stores_under",
    "verify_store",
]

#: The root attribute that holds the record.
RECORD_KEY = "integrity"
FORMAT = 1
ROOT = "zarr.json"
#: Metadata file names: Zarr v3, and v2 arrays, groups and attributes.
METADATA = ("zarr.json", ".zarray", ".zgroup", ".zattrs")
#: Codecs a store may name (v3 names, v2 ids); anything else, ``pickle`` above all, is refused.
SAFE_CODECS = frozenset(
    {"bytes", "blosc", "zstd", "gzip", "zlib", "crc32c", "transpose", "lz4", "bz2", "lzma"}
)
#: Zarr v3 data types a store may hold: booleans, integers, floats.
NUMERIC_V3 = frozenset(
    {"bool", "float16", "float32", "float64"}
    | {f"{s}int{b}" for s in ("", "u") for b in (8, 16, 32, 64)}
)

State = Literal["ok", "unverified", "damaged"]


def crc(data: bytes) -> str:
    """CRC-32 of ``data`` as 8 hex digits."""
    return f"{zlib.crc32(data) & 0xFFFFFFFF:08x}"


# --- the files of a store, local or under an fsspec URL ---------------------------------------


class StoreFiles:
    """The files of one store by relative ``/`` name: a local directory or an fsspec URL."""

    def __init__(self, where: str | Path) -> None:
        self.where = str(where)
        self.fs: Any = None
        if is_url(self.where):
            self.fs, root = open_url(self.where)
            self.root = root.rstrip("/")
        else:
            self.root = str(Path(where))
        self._listing: dict[str, int] | None = None

    def listing(self) -> dict[str, int]:
        """Every file and its size in bytes (one walk, or one fsspec listing)."""
        if self._listing is None:
            self._listing = self._list_remote() if self.fs is not None else self._list_local()
        return self._listing

    def _list_local(self) -> dict[str, int]:
        found: dict[str, int] = {}
        for folder, _dirs, names in os.walk(self.root):
            rel = Path(folder).relative_to(self.root).as_posix()
            for name in names:
                key = name if rel == "." else f"{rel}/{name}"
                try:
                    found[key] = os.stat(os.path.join(folder, name)).st_size
                except OSError:
                    pass
        return found

    def _list_remote(self) -> dict[str, int]:
        try:
            self.fs.invalidate_cache(self.root)
            found = self.fs.find(self.root, detail=True)
        except FileNotFoundError:
            return {}
        except Exception as exc:
            raise Mech2epError(f"{self.where}: cannot list the store ({first_line(exc)})") from None
        prefix = f"{self.root.strip('/')}/"
        sizes = {}
        for path, info in found.items():
            name = str(path).strip("/")
            if name.startswith(prefix) and info.get("type", "file") == "file":
                sizes[name[len(prefix) :]] = int(info.get("size") or 0)
        return sizes

    def sizes(self, names: Iterable[str]) -> dict[str, int | None]:
        """Size in bytes of each named file (None: missing); locally one ``stat`` each."""
        if self.fs is not None:
            listed = self.listing()
            return {n: listed.get(n) for n in names}
        out: dict[str, int | None] = {}
        for name in names:
            try:
                out[name] = os.stat(os.path.join(self.root, name)).st_size
            except OSError:
                out[name] = None
        return out

    def read(self, names: list[str]) -> dict[str, bytes | None]:
        """The bytes of each named file (None: missing or unreadable)."""
        if self.fs is None:
            return {n: self._read_local(n) for n in names}
        paths = {f"{self.root}/{n}": n for n in names}
        try:
            data = self.fs.cat(list(paths), on_error="omit") if paths else {}
        except Exception as exc:
            raise Mech2epError(f"{self.where}: cannot read the store ({first_line(exc)})") from None
        by_name = {str(k).strip("/"): v for k, v in data.items()}
        return {n: by_name.get(p.strip("/")) for p, n in paths.items()}

    def _read_local(self, name: str) -> bytes | None:
        try:
            return Path(self.root, name).read_bytes()
        except OSError:
            return None

    def metadata_names(self) -> list[str]:
        """Every metadata file but the root's. Locally the walk does not enter an array's
        folder (its chunks), so it reads a handful of directories."""
        if self.fs is not None:
            names = self.listing()
        else:
            names = dict.fromkeys(_local_metadata(Path(self.root)), 0)
        return sorted(n for n in names if n.rsplit("/", 1)[-1] in METADATA and n != ROOT)


def _local_metadata(root: Path) -> list[str]:
    found = []
    for folder, dirs, names in os.walk(root):
        rel = Path(folder).relative_to(root).as_posix()
        here = [n for n in names if n in METADATA]
        found += [n if rel == "." else f"{rel}/{n}" for n in here]
        if rel != "." and (".zarray" in here or (ROOT in here and dirs == ["c"])):
            dirs[:] = []  # an array's folder: only its chunks below
    return found


def _is_v3_array(path: Path) -> bool:
    try:
        return bool(json.loads(path.read_bytes()).get("node_type") == "array")
    except (OSError, ValueError, AttributeError):
        return False


# --- the record -------------------------------------------------------------------------------


def make_record(root: Path) -> dict[str, Any]:
    """The record of the finished local store ``root``: size and CRC-32 of every file but the
    root ``zarr.json``, and the chunk files of each array."""
    files: dict[str, str] = {}
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        name = path.relative_to(root).as_posix()
        if name != ROOT:
            data = path.read_bytes()
            files[name] = f"{len(data)} {crc(data)}"
    arrays = _array_folders(files, lambda n: _is_v3_array(root / n))
    chunks = {a: 0 for a in arrays}
    for name in files:
        owner, tail = _owner(name, arrays)
        if owner in chunks and tail not in METADATA:
            chunks[owner] += 1
    return {"format": FORMAT, "checksum": "crc32", "files": files, "chunks": chunks}


def _array_folders(names: Iterable[str], is_v3_array: Callable[[str], bool]) -> list[str]:
    arrays = []
    for name in names:
        folder, _, base = name.rpartition("/")
        if base == ".zarray" or (base == ROOT and is_v3_array(name)):
            arrays.append(folder)
    return sorted(arrays)


def _owner(name: str, folders: Iterable[str]) -> tuple[str, str]:
    """(the deepest of ``folders`` holding file ``name``, the name below it)."""
    best = ""
    for folder in folders:
        if name.startswith(f"{folder}/") and len(folder) > len(best):
            best = folder
    return best, name[len(best) + 1 :] if best else name


def _chunk_id(tail: str) -> str:
    """``c/3/0`` (v3) or ``3.0`` (v2) → ``3.0``."""
    parts = tail.split("/")
    if parts[0] == "c":
        parts = parts[1:]
    return ".".join(parts) or "0"


@dataclass(frozen=True)
class Record:
    """A parsed record: file → (bytes, CRC-32), and the arrays it names."""

    files: dict[str, tuple[int, str]]
    arrays: list[str]

    @staticmethod
    def parse(data: Any) -> Record | None:
        """The record of a store's root attributes, None if it is not a record of ours."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            return None
        try:
            files = {str(k): (int(v.split()[0]), v.split()[1]) for k, v in data["files"].items()}
            arrays = sorted(str(a) for a in data["chunks"])
        except (KeyError, AttributeError, IndexError, ValueError, TypeError):
            return None
        return Record(files, arrays)

    def subject(self, name: str) -> str:
        """A file as a message names it: ``array frames/voltage cannot be read: chunk 3.0``."""
        return _subject(name, self.arrays)


def _subject(name: str, arrays: list[str]) -> str:
    owner, tail = _owner(name, arrays)
    if owner and tail not in METADATA:
        return f"array {owner} cannot be read: chunk {_chunk_id(tail)}"
    folder, _, base = name.rpartition("/")
    kind = "array" if folder in arrays else "group"
    return f"{kind} {folder} cannot be read: its {base}" if folder else name


# --- the checks -------------------------------------------------------------------------------


def size_problems(record: Record, sizes: dict[str, int | None]) -> list[str]:
    """Recorded files that are missing or of another size."""
    problems = []
    for name, (expected, _crc) in record.files.items():
        size = sizes.get(name)
        if size is None:
            problems.append(f"{record.subject(name)} is missing")
        elif size != expected:
            problems.append(
                f"{record.subject(name)} is damaged ({size} bytes, {expected} recorded)"
            )
    return problems


def metadata_problems(files: StoreFiles, names: list[str], arrays: list[str]) -> list[str]:
    """Metadata that is missing, not valid JSON, or an array's with a non-numeric dtype or a
    codec a store never uses. ``arrays`` name the array folders in messages."""
    problems = []
    for name, data in files.read(names).items():
        folder, _, base = name.rpartition("/")
        if data is None:
            problems.append(f"{_subject(name, arrays)} is missing")
            continue
        try:
            meta = json.loads(data)
        except (ValueError, UnicodeDecodeError) as exc:
            reason = getattr(exc, "msg", type(exc).__name__)
            problems.append(f"{_subject(name, arrays)} is not valid JSON ({reason})")
            continue
        if base == ".zarray" or (isinstance(meta, dict) and meta.get("node_type") == "array"):
            problems += _array_meta_problems(folder, meta)
    return problems


def guess_arrays(names: list[str]) -> list[str]:
    """Array folders among metadata files ``names`` without reading them: the folders that
    hold no other metadata below (a store's arrays are its leaves)."""
    folders = {n.rpartition("/")[0] for n in names} - {""}
    return sorted(f for f in folders if not any(g.startswith(f"{f}/") for g in folders))


def _array_meta_problems(name: str, meta: Any) -> list[str]:
    if not isinstance(meta, dict):
        return [f"array {name} cannot be read: its metadata is not a JSON object"]
    v2 = meta.get("zarr_format") == 2
    dtype = meta.get("dtype") if v2 else meta.get("data_type")
    if not _numeric(dtype, v2):
        return [
            f"array {name} has dtype {json.dumps(dtype)}; "
            "a simulation store holds only numbers and booleans"
        ]
    for codec in _codec_names(meta, v2):
        if codec not in SAFE_CODECS:
            return [
                f"array {name} cannot be read: it uses the codec {codec!r}, which a simulation "
                "store never uses (refused, not run)"
            ]
    return []


def _numeric(dtype: Any, v2: bool) -> bool:
    if not v2:
        return isinstance(dtype, str) and dtype in NUMERIC_V3
    if not isinstance(dtype, str):
        return False  # a structured (list) dtype
    try:
        return np.dtype(dtype).kind in "biuf"
    except TypeError:
        return False


def _codec_names(meta: dict[str, Any], v2: bool) -> list[str]:
    if v2:
        listed = [meta.get("compressor"), *(meta.get("filters") or [])]
        return [str(c.get("id")) if isinstance(c, dict) else "?" for c in listed if c is not None]
    return _v3_codec_names(meta.get("codecs"))


def _v3_codec_names(codecs: Any) -> list[str]:
    names: list[str] = []
    for codec in codecs if isinstance(codecs, list) else [codecs]:
        name = codec.get("name") if isinstance(codec, dict) else codec
        if name == "sharding_indexed" and isinstance(codec, dict):
            config = codec.get("configuration") or {}
            names += _v3_codec_names(config.get("codecs", []))
            names += _v3_codec_names(config.get("index_codecs", []))
        else:
            names.append(str(name))
    return names


def one_line(where: str, problems: list[str]) -> str:
    """The first problem, naming the store, and how many more there are."""
    more = len(problems) - 1
    noun = "problem" if more == 1 else "problems"
    tail = f" (and {more} more {noun}; mech2ep dataset verify lists them)" if more else ""
    return f"{where}: {problems[0]}{tail}"


def check_on_open(where: str | Path, attrs: dict[str, Any]) -> bool:
    """The cheap check of :func:`~mech2ep.data.store.open_store`: recorded files present with
    their sizes, array metadata valid. True if the store has a record, False if it is
    unverified (written before records were kept); :class:`Mech2epError` if damaged."""
    files = StoreFiles(where)
    record = Record.parse(attrs.get(RECORD_KEY))
    if attrs.get(RECORD_KEY) is not None and record is None:
        raise Mech2epError(f"{where}: its integrity record (root zarr.json) is not readable")
    names = files.metadata_names()
    arrays = record.arrays if record else guess_arrays(names)
    problems = metadata_problems(files, names, arrays)  # first: they say the most
    problems += size_problems(record, files.sizes(record.files)) if record else []
    if problems:
        raise Mech2epError(one_line(str(where), problems))
    return record is not None


def damage(where: str | Path) -> str | None:
    """The cheap check without opening Zarr (``dataset info``): None if the store is
    complete and passes :func:`check_on_open`, else the one line that says why not."""
    data = StoreFiles(where).read([ROOT])[ROOT]
    try:
        meta = json.loads(data) if data is not None else None
    except (ValueError, UnicodeDecodeError):
        meta = None
    attrs = meta.get("attributes") if isinstance(meta, dict) else None
    if not isinstance(attrs, dict):
        return f"{where}: not a simulation store"
    if attrs.get("status") != "complete":
        return f"{where}: the store is incomplete (status {attrs.get('status')!r})"
    try:
        check_on_open(where, attrs)
    except Mech2epError as exc:
        return str(exc)
    return None


# --- dataset verify ---------------------------------------------------------------------------


@dataclass
class Verdict:
    """The full check of one store."""

    where: str
    state: State
    problems: list[str] = field(default_factory=list)
    files: int = 0
    nbytes: int = 0

    @property
    def line(self) -> str:
        """One line: what was found, or the first problem."""
        if self.problems:
            more = len(self.problems) - 1
            return self.problems[0] + (f" (and {more} more)" if more else "")
        size = f"{self.files} files, {self.nbytes / 1e6:.1f} MB"
        if self.state == "ok":
            return f"{size}; every size and CRC-32 matches the record"
        return (
            f"{size}; no integrity record (written before records were kept), every chunk decodes"
        )


def verify_store(where: str | Path) -> Verdict:
    """Check one store fully: its record (sizes, CRC-32, no unrecorded chunk files) and
    metadata; a store without a record has every chunk decoded instead."""
    import zarr

    text = str(where)
    try:
        group = zarr.open_group(text, mode="r")
        attrs = dict(group.attrs)
    except Exception as exc:
        return Verdict(text, "damaged", [f"not a simulation store ({first_line(exc)})"])
    if attrs.get("status") != "complete":
        return Verdict(text, "damaged", [f"incomplete (status {attrs.get('status')!r})"])
    files = StoreFiles(where)
    listing = files.listing()
    verdict = Verdict(text, "ok", files=len(listing), nbytes=sum(listing.values()))
    record = Record.parse(attrs.get(RECORD_KEY))
    if record is None and attrs.get(RECORD_KEY) is not None:
        verdict.problems.append("its integrity record (root zarr.json) is not readable")
    names = files.metadata_names()
    arrays = record.arrays if record else guess_arrays(names)
    verdict.problems += metadata_problems(files, names, arrays)
    if record is not None:
        verdict.problems += size_problems(record, {n: listing.get(n) for n in record.files})
        verdict.problems += _checksum_problems(files, record, listing)
        verdict.problems += _unrecorded(record, listing)
    if record is None and not verdict.problems:
        verdict.state = "unverified"
        verdict.problems += _decode_problems(group, arrays)
    if verdict.problems:
        verdict.state = "damaged"
    return verdict


def _checksum_problems(files: StoreFiles, record: Record, listing: dict[str, int]) -> list[str]:
    """Recorded files of the recorded size whose CRC-32 differs, read 64 at a time."""
    names = [n for n, (size, _c) in record.files.items() if listing.get(n) == size]
    problems = []
    for start in range(0, len(names), 64):
        for name, data in files.read(names[start : start + 64]).items():
            if data is None:
                problems.append(f"{record.subject(name)} is unreadable")
            elif crc(data) != record.files[name][1]:
                problems.append(f"{record.subject(name)} is damaged (its CRC-32 differs)")
    return problems


def _unrecorded(record: Record, listing: dict[str, int]) -> list[str]:
    """Files inside a recorded array's folder that the record does not list: chunks that
    were not written with the store (they would be read as its data)."""
    problems = []
    for name in sorted(set(listing) - set(record.files)):
        owner, tail = _owner(name, record.arrays)
        if owner and tail not in METADATA:
            problems.append(f"{record.subject(name)} was not written with the store")
    return problems


def _decode_problems(group: Any, arrays: list[str]) -> list[str]:
    """Decode every chunk of every array (a store without a record); the failures."""
    problems = []
    for name in arrays:
        try:
            array = group[name]
        except Exception as exc:
            problems.append(f"array {name} cannot be read ({first_line(exc)})")
            continue
        found = _first_bad_chunk(array)
        if found is not None:
            problems.append(f"array {name} cannot be read: {found}")
    return problems


def _first_bad_chunk(array: Any) -> str | None:
    """``chunk 3.0 is damaged (reason)`` for the first chunk that fails to decode, or None."""
    for index in np.ndindex(*array.cdata_shape):
        try:
            array.blocks[index]
        except Exception as exc:
            return f"chunk {'.'.join(map(str, index)) or '0'} is damaged ({_reason(exc)})"
    return None


def _reason(exc: BaseException) -> str:
    text = first_line(exc)
    for codec in ("blosc", "zstd", "gzip", "zlib", "lz4"):
        if codec in text.lower():
            return f"{codec} decompression failed"
    return text[:120]


def read_failure(where: str, group: Any, name: str, exc: BaseException) -> str:
    """The one line for an array read that raised ``exc``: the store, the array and, when one
    chunk is to blame, that chunk (each chunk is decoded again to find it)."""
    try:
        array = group[name]
    except Exception as inner:
        return f"{where}: array {name} cannot be read ({first_line(inner)})"
    found = _first_bad_chunk(array)
    detail = found if found is not None else _reason(exc)
    return f"{where}: array {name} cannot be read: {detail}"


def stores_under(target: str | Path) -> list[str]:
    """The stores that ``dataset verify TARGET`` checks: TARGET itself if it is a store, else
    the stores of a dataset's ``sims/``, else every ``*.zarr`` below TARGET."""
    text = str(target)
    if is_url(text):
        return _url_stores(text)
    path = Path(target)
    if not path.exists():
        raise Mech2epError(f"{path}: no such file or directory")
    if path.suffix == ".zarr" or (path / ROOT).is_file() or (path / ".zgroup").is_file():
        return [str(path)]
    base = path / "sims" if (path / "sims").is_dir() else path
    found = base.glob("*.zarr") if base != path else path.rglob("*.zarr")
    stores = sorted(str(p) for p in found if p.is_dir() and not p.name.startswith("."))
    stores = [s for s in stores if not any(s.startswith(f"{o}{os.sep}") for o in stores)]
    if not stores:
        raise Mech2epError(f"{path}: no simulation stores (*.zarr) found there")
    return stores


def _url_stores(url: str) -> list[str]:
    fs, root = open_url(url)
    root = root.rstrip("/")
    try:
        if fs.exists(f"{root}/{ROOT}") or root.endswith(".zarr"):
            return [url]
        base = f"{root}/sims" if fs.isdir(f"{root}/sims") else root
        entries = [str(e).rstrip("/") for e in fs.ls(base, detail=False)]
    except FileNotFoundError:
        raise Mech2epError(f"{url}: no such dataset or store") from None
    except Exception as exc:
        raise Mech2epError(f"{url}: cannot list ({first_line(exc)})") from None
    names = sorted(e.rsplit("/", 1)[-1] for e in entries)
    stores = [
        str(fs.unstrip_protocol(f"{base}/{n}"))
        for n in names
        if n.endswith(".zarr") and not n.startswith(".")
    ]
    if not stores:
        raise Mech2epError(f"{url}: no simulation stores (*.zarr) found there")
    return stores
