"""The campaign dataset on disk: Parquet chunk files partitioned by policy and site, and what sits beside them.

Layout of ``output_dir`` (the side files start with ``_``, which Parquet readers skip, so
``pyarrow.dataset.dataset(output_dir, partitioning="hive")`` and ``pandas.read_parquet(output_dir)`` read
just the episodes)::

    _campaign.yaml       the spec as validated (every default filled in)
    _manifest.json       spec hash, code version, body identity, chunk count; written once
    _sites.parquet       per-site geometry and gravity (slope, g, long-end angle, ...)
    _runs.jsonl          one line per ``run``: when, code version, executor, chunks written / failed
    _failures.json       the chunks that failed in the last run, with their errors (absent when none)
    policy=<name>/site=<id>/e<restitution>-b<block>.parquet     one file per chunk (hive partitions)

A chunk file is written to a hidden temporary name in its own folder and renamed into place, so a
file under its final name is always complete: an interrupted run loses at most the chunks in flight,
and a rerun skips every chunk whose file exists. Chunk files hold no timestamps or host names, so
the same spec gives byte-identical files however and wherever it ran.
"""

from __future__ import annotations

import json
import os
import time
import uuid
from pathlib import Path
from typing import Any, Iterable

import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import yaml

from tmgym import version_info

from .chunks import Chunk
from .spec import CampaignSpec, file_sha256

MANIFEST = "_manifest.json"
SPEC_COPY = "_campaign.yaml"
SITES = "_sites.parquet"
RUN_LOG = "_runs.jsonl"
FAILURES = "_failures.json"
_TMP_PREFIX = ".tmp-"
#: The hive partition columns (kept out of the chunk files; pyarrow adds them back on reading).
PARTITIONING = ds.partitioning(pa.schema([("policy", pa.string()), ("site", pa.int64())]), flavor="hive")


class DatasetMismatch(RuntimeError):
    """The output folder holds a dataset written by another spec."""


def code_version() -> dict[str, Any]:
    """tmgym's version and, in a git checkout, the commit, ``git describe`` and whether the code had local changes
    (changes under reports/ do not count): :func:`tmgym.version_info.code_version`."""
    return version_info.code_version()


def chunk_path(root: Path, chunk: Chunk) -> Path:
    return Path(root) / f"{chunk.key}.parquet"


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f"{_TMP_PREFIX}{path.name}.{uuid.uuid4().hex}"
    try:
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def encode_chunk(chunk: Chunk, table: pa.Table) -> bytes:
    """One chunk's rows as the bytes of its Parquet file (the chunk's fields in the file metadata).

    Workers encode, so the driver only moves bytes to disk."""
    meta = dict(table.schema.metadata or {})
    meta[b"tmgym.chunk"] = json.dumps(chunk.as_dict(), sort_keys=True).encode()
    buf = pa.BufferOutputStream()
    pq.write_table(table.replace_schema_metadata(meta), buf, compression="zstd", use_dictionary=["status"])
    return buf.getvalue().to_pybytes()


def write_encoded(root: Path, chunk: Chunk, data: bytes) -> Path:
    """Write a chunk's encoded file atomically under its final name."""
    path = chunk_path(root, chunk)
    _atomic_write(path, lambda tmp: tmp.write_bytes(data))
    return path


def write_chunk(root: Path, chunk: Chunk, table: pa.Table) -> Path:
    """Encode and write one chunk's rows (see :func:`encode_chunk`, :func:`write_encoded`)."""
    return write_encoded(root, chunk, encode_chunk(chunk, table))


def written_keys(root: Path) -> set[str]:
    """Keys of the chunks whose files are in place (temporary files do not count)."""
    root = Path(root)
    keys = set()
    for pol in root.glob("policy=*"):
        for site in pol.glob("site=*"):
            for f in site.iterdir():
                if f.suffix == ".parquet" and not f.name.startswith("."):
                    keys.add(f"{pol.name}/{site.name}/{f.stem}")
    return keys


def remove_stale_temporaries(root: Path) -> int:
    """Delete temporary files left by a killed run; returns how many."""
    n = 0
    for f in Path(root).glob(f"policy=*/site=*/{_TMP_PREFIX}*"):
        f.unlink(missing_ok=True)
        n += 1
    return n


def read_chunk(path: Path) -> pa.Table:
    return pq.read_table(path)


def chunk_files(root: Path) -> list[Path]:
    """The chunk files in place, sorted (temporary files left out)."""
    return sorted(p for p in Path(root).glob("policy=*/site=*/*.parquet") if not p.name.startswith("."))


def read_dataset(root: Path, columns: list[str] | None = None, filter=None) -> pd.DataFrame:
    """All chunk rows as one DataFrame, with the partition columns ``policy`` and ``site`` added."""
    files = [str(p) for p in chunk_files(root)]
    if not files:
        raise FileNotFoundError(f"no chunk files under {root}: run the campaign first")
    dataset = ds.dataset(files, format="parquet", partitioning=PARTITIONING, partition_base_dir=str(root))
    return dataset.to_table(columns=columns, filter=filter).to_pandas()


# --- beside the data ---------------------------------------------------------------------------
def manifest_for(spec: CampaignSpec) -> dict[str, Any]:
    body: dict[str, Any] = {"spec": spec.body, "kind": spec.body_kind}
    shape = spec.shape_file
    if shape is not None:
        body.update(path=str(shape), sha256=file_sha256(shape))
    return {"name": spec.name, "spec_hash": spec.result_hash, "code_version": code_version(), "body": body,
            "n_chunks": spec.n_chunks, "n_trajectories": spec.n_trajectories,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "layout": "policy=<name>/site=<id>/e<restitution>-b<block>.parquet"}


def read_manifest(root: Path) -> dict[str, Any] | None:
    p = Path(root) / MANIFEST
    return json.loads(p.read_text()) if p.exists() else None


def prepare(root: Path, spec: CampaignSpec) -> dict[str, Any]:
    """Create the dataset folder (manifest, spec copy) or check that an existing one belongs to ``spec``."""
    root = Path(root)
    old = read_manifest(root)
    if old is not None:
        if old.get("spec_hash") != spec.result_hash:
            raise DatasetMismatch(
                f"{root} holds a campaign written by another spec ({old.get('name')!r}, hash "
                f"{str(old.get('spec_hash'))[:12]}; this spec is {spec.result_hash[:12]}): results would mix. "
                f"Use another output_dir (--output-dir) or delete the folder.")
        return old
    root.mkdir(parents=True, exist_ok=True)
    manifest = manifest_for(spec)
    _atomic_write(root / SPEC_COPY, lambda tmp: tmp.write_text(
        yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False)))
    _atomic_write(root / MANIFEST, lambda tmp: tmp.write_text(json.dumps(manifest, indent=2) + "\n"))
    return manifest


def write_sites(root: Path, table: pd.DataFrame) -> None:
    _atomic_write(Path(root) / SITES, lambda tmp: table.to_parquet(tmp, index=False))


def read_sites(root: Path) -> pd.DataFrame:
    return pd.read_parquet(Path(root) / SITES)


def append_run_log(root: Path, record: dict[str, Any]) -> None:
    with open(Path(root) / RUN_LOG, "a") as fh:
        fh.write(json.dumps(record, sort_keys=True) + "\n")


def write_failures(root: Path, failures: Iterable[dict[str, Any]]) -> None:
    """Record the failed chunks of this run (or remove the file when there are none)."""
    items = list(failures)
    path = Path(root) / FAILURES
    if not items:
        path.unlink(missing_ok=True)
        return
    _atomic_write(path, lambda tmp: tmp.write_text(json.dumps(items, indent=2) + "\n"))


def read_failures(root: Path) -> list[dict[str, Any]]:
    path = Path(root) / FAILURES
    return json.loads(path.read_text()) if path.exists() else []
