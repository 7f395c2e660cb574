"""A sweep's result folder: manifest.json (the plan) and one Parquet file per finished chunk.

A chunk's file appears whole or not at all (written beside, then renamed), so whatever stopped a
sweep (Ctrl-C, a killed client, a lost machine), the folder holds finished chunks only, and
resuming computes the chunks that have no file. Each chunk file carries its plan's identity and its
index (Parquet metadata), and the manifest its plan's: a file copied from another sweep, or a
manifest edited so that it no longer agrees with its plan, is refused by name, never counted. The
folder is read column by column (pyarrow), so a report on ten million runs reads the few columns it
draws, not the whole table."""

import json
import os
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Set, Union

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .errors import ParameterError
from .chunks import completed
from .sweep_plan import Columns, SweepPlan, chunk_count, columns_of, plan_id, run_chunk

__all__ = [
    'FORMAT',
    'MANIFEST',
    'ResultFolder',
    'fill',
]

FORMAT = 2  # 2: chunks carry their plan's identity and index
MANIFEST = 'manifest.json'
PLAN_KEY, CHUNK_KEY = b'fjedr.plan', b'fjedr.chunk'  # a chunk file's Parquet metadata


def _difference(there: Any, here: Any, path: str = '') -> Optional[str]:
    """The first field in which two fingerprints differ, said as 'FIELD is A there, B here'."""
    if isinstance(there, dict) and isinstance(here, dict):
        for key in sorted(set(there) | set(here)):
            name = f'{path}.{key}' if path else key
            if key not in there or key not in here:
                return f'{name} is {"missing" if key not in there else there[key]!r} there, ' + (
                    f'{here[key]!r} here' if key in here else 'missing here'
                )
            found = _difference(there[key], here[key], name)
            if found:
                return found
        return None
    return None if there == here else f'{path} is {there!r} there, {here!r} here'


def _disagreement(manifest: Dict[str, Any]) -> Optional[str]:
    """What in a manifest does not follow from its plan, or None."""
    for key in ('plan', 'plan_id', 'chunks', 'columns', 'joint', 'window'):
        if key not in manifest:
            return f'it has no {key!r}'
    plan = manifest['plan']
    try:
        expected = {
            'plan_id': plan_id(plan),
            'chunks': chunk_count(plan),
            'columns': columns_of(plan, str(manifest['joint'])),
        }
    except (KeyError, TypeError, ValueError) as exc:
        return f'its plan is incomplete ({type(exc).__name__}: {exc})'
    for key, value in expected.items():
        if manifest[key] != value:
            return f'{key} is {manifest[key]!r}, its plan gives {value!r}'
    return None


class ResultFolder:
    def __init__(self, path: Union[str, Path], manifest: Dict[str, Any]) -> None:
        self.path = Path(path)
        self.manifest = manifest

    @classmethod
    def create(cls, path: Union[str, Path], plan: SweepPlan, resume: bool) -> 'ResultFolder':
        """The folder for `plan`: new (an absent or empty folder), or, with resume, the one that
        an interrupted run of the same plan left."""
        path = Path(path)
        manifest = {
            'format': FORMAT,
            'plan': plan.fingerprint(),
            'plan_id': plan_id(plan.fingerprint()),
            'chunks': plan.chunks,
            'columns': plan.column_names(),
            'joint': plan.joint,
            'window': list(plan.window),
        }
        if (path / MANIFEST).exists():
            if not resume:
                raise ParameterError(
                    '--out',
                    f'{path} already holds a sweep: pass --resume to finish it, or choose another '
                    'folder',
                )
            found = cls.open(path).manifest
            differs = _difference(found['plan'], manifest['plan'])
            if differs:
                raise ParameterError(
                    '--resume',
                    f'{path} holds another sweep ({differs}): resume it with the arguments that '
                    'started it, or choose another --out',
                )
            return cls(path, found)
        if resume:
            raise ParameterError('--resume', f'{path} holds no sweep to resume (no {MANIFEST})')
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise ParameterError(
                '--out', f"{path} exists and is not a sweep's folder: choose a new or empty one"
            )
        path.mkdir(parents=True, exist_ok=True)
        folder = cls(path, manifest)
        folder._write_whole(path / MANIFEST, json.dumps(manifest, indent=1).encode())
        return folder

    @classmethod
    def open(cls, path: Union[str, Path]) -> 'ResultFolder':
        path = Path(path)
        try:
            manifest = json.loads((path / MANIFEST).read_text(encoding='utf-8'))
        except FileNotFoundError:
            raise ParameterError(
                str(path), f"is not a sweep's result folder (no {MANIFEST})"
            ) from None
        except (OSError, ValueError) as exc:
            raise ParameterError(str(path / MANIFEST), f'cannot be read: {exc}') from None
        if not isinstance(manifest, dict):
            raise ParameterError(
                str(path / MANIFEST), f'is a JSON {type(manifest).__name__}, not a sweep manifest'
            )
        if manifest.get('format') != FORMAT:
            raise ParameterError(
                str(path / MANIFEST), f'has format {manifest.get("format")!r}, not {FORMAT}'
            )
        disagreement = _disagreement(manifest)
        if disagreement:
            raise ParameterError(
                str(path / MANIFEST),
                f'no longer agrees with the plan it holds ({disagreement}): it was edited; '
                'run the sweep again into a new folder',
            )
        return cls(path, manifest)

    @property
    def chunks(self) -> int:
        return int(self.manifest['chunks'])

    @property
    def runs(self) -> int:
        return int(self.manifest['plan']['runs'])

    @property
    def controllers(self) -> List[str]:
        return list(self.manifest['plan']['controllers'])

    @property
    def varied(self) -> List[str]:
        return [v[0] for v in self.manifest['plan']['vary']]

    def chunk_rows(self, index: int) -> int:
        size = int(self.manifest['plan']['chunk_runs'])
        return min(self.runs, (index + 1) * size) - index * size

    def chunk_path(self, index: int) -> Path:
        return self.path / f'chunk-{index:06d}.parquet'

    def done(self) -> Set[int]:
        """The chunks whose file is there with all its rows.

        Raises:
            ParameterError: a chunk file that is another plan's, or another chunk's.
        """
        found = set()
        for index in range(self.chunks):
            path = self.chunk_path(index)
            if path.exists():
                try:
                    parquet = pq.ParquetFile(path)
                    rows, metadata = parquet.metadata.num_rows, parquet.schema_arrow.metadata
                except (OSError, pa.ArrowException):
                    continue  # not a whole file: computed again
                self._check_belongs(path, index, metadata or {})
                if rows == self.chunk_rows(index):
                    found.add(index)
        return found

    def _check_belongs(self, path: Path, index: int, metadata: Dict[bytes, bytes]) -> None:
        plan = metadata.get(PLAN_KEY, b'').decode(errors='replace')
        chunk = metadata.get(CHUNK_KEY, b'').decode(errors='replace')
        if plan != self.manifest['plan_id']:
            raise ParameterError(
                str(path),
                f"is not a chunk of this folder's sweep (its plan is {plan[:12] or 'unnamed'}, "
                f"this sweep's {self.manifest['plan_id'][:12]}): it was copied from another "
                'sweep; remove it (resume then computes the chunk) or use the folder it came from',
            )
        if chunk != str(index):
            raise ParameterError(
                str(path),
                f'holds chunk {chunk or "?"} of this sweep, not chunk {index}: it was renamed; '
                'remove it (resume then computes the chunk)',
            )

    def missing(self) -> List[int]:
        done = self.done()
        return [i for i in range(self.chunks) if i not in done]

    def write(self, index: int, columns: Columns) -> None:
        table = pa.table({name: columns[name] for name in self.manifest['columns']})
        if table.num_rows != self.chunk_rows(index):
            raise ValueError(
                f'chunk {index} has {table.num_rows} rows, not {self.chunk_rows(index)}'
            )
        table = table.replace_schema_metadata(
            {PLAN_KEY: self.manifest['plan_id'].encode(), CHUNK_KEY: str(index).encode()}
        )
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        self._write_whole(self.chunk_path(index), sink.getvalue().to_pybytes())

    @staticmethod
    def _write_whole(path: Path, data: bytes) -> None:
        partial = path.with_name(f'.{path.name}.partial')
        with open(partial, 'wb') as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(partial, path)

    def tables(self, columns: Optional[Sequence[str]] = None) -> Iterator[pa.Table]:
        """The finished chunks' tables in run order, with only `columns` read."""
        for index in sorted(self.done()):
            yield pq.read_table(self.chunk_path(index), columns=list(columns) if columns else None)

    def column(self, name: str) -> np.ndarray:
        if name not in self.manifest['columns']:
            raise ParameterError(
                str(self.path),
                f'has no column {name!r}: it has {", ".join(self.manifest["columns"])}',
            )
        parts = [t.column(name).to_numpy() for t in self.tables([name])]
        return np.concatenate(parts) if parts else np.array([])


def fill(
    folder: ResultFolder,
    plan: SweepPlan,
    client: Optional[Any] = None,
    on_chunk: Optional[Callable[[int, int], None]] = None,
) -> int:
    """Compute the chunks the folder lacks (here, or on the client's cluster) and write each as it
    finishes; on_chunk(index, runs) after each. Returns the number of chunks computed."""
    count = 0
    for index, columns in completed(run_chunk, plan, folder.missing(), client):
        folder.write(index, columns)
        count += 1
        if on_chunk is not None:
            on_chunk(index, len(columns['run']))
    return count
