"""Merging demonstration datasets: recorded participants and simulated drivers in one folder.

``preempt analyze`` and ``preempt train`` read one folder; to learn from recorded people and
simulated drivers together, their folders are merged into a new one of the same schema. Run
ids and driver ids are renumbered (in the order of the inputs) so they stay unique; every
driver's entry in ``population.drivers`` keeps where it came from (``source``, ``dataset``,
``original_driver_id``) and what its dataset said about it (the form of a participant, the
parameters of a simulated driver).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from preempt_base import InvalidInputError
from study.demonstrations import DemonstrationSet, Run, load_demonstrations, write_demonstrations

__all__ = ["merge_demonstrations"]


def _comparable(protocol: dict) -> dict:
    """The parts of a protocol that must agree for runs to be comparable."""
    return {k: protocol.get(k) for k in ("emergence_probability", "sample_rate_hz", "vehicle")}


def _check_places(sources: Sequence[str | os.PathLike], out: Path) -> None:
    """The merged folder is none of its sources, and no source lies inside another.

    An output inside a source would be deleted with it when the source is next rewritten (a
    new recording session replaces its folder whole); a source inside the output would be
    deleted when the output is replaced.
    """
    target = out.resolve()
    for source in sources:
        place = Path(source).resolve()
        if place == target:
            raise InvalidInputError(f"the merged dataset {out} must not be one of its sources")
        if target.is_relative_to(place):
            raise InvalidInputError(
                f"the merged dataset {out} must not lie inside its source {source}; "
                "choose a folder outside it"
            )
        if place.is_relative_to(target):
            raise InvalidInputError(
                f"the source {source} lies inside the merged dataset {out}; choose a folder outside it"
            )


def _check_distinct(sources: Sequence[str | os.PathLike], sets: Sequence[DemonstrationSet]) -> None:
    """No dataset given twice (by path or as a byte-identical copy), no participant in two.

    Either would count the same people twice: their runs would enter the analysis and the
    training as if from more drivers than drove.
    """
    seen: dict[object, str | os.PathLike] = {}
    for source, data in zip(sources, sets, strict=True):
        files = data.manifest.get("files") or {}
        content = tuple(str((files.get(name) or {}).get("sha256")) for name in ("runs.csv", "samples.csv"))
        for key in (Path(source).resolve(), content):
            if key in seen:
                raise InvalidInputError(
                    f"{source} is the same dataset as {seen[key]} (same folder or identical runs); "
                    "give each dataset once"
                )
            seen[key] = source
    owners: dict[str, str | os.PathLike] = {}
    twice: list[str] = []
    for source, data in zip(sources, sets, strict=True):
        for entry in (data.manifest.get("population") or {}).get("drivers", []):
            name = entry.get("participant") if isinstance(entry, dict) else None
            if not isinstance(name, str):
                continue  # a simulated driver: ids, not people, and renumbered on merging
            if name in owners and owners[name] != source:
                twice.append(f"{name!r} ({owners[name]} and {source})")
            owners.setdefault(name, source)
    if twice:
        raise InvalidInputError(
            "participant ids appear in more than one dataset: " + ", ".join(twice)
            + "; one person's session belongs in one dataset"
        )


def merge_demonstrations(
    sources: Sequence[str | os.PathLike], out_dir: str | os.PathLike, *, overwrite: bool = False
) -> Path:
    """Write the runs of several datasets into one new dataset (atomically); returns its folder.

    Parameters
    ----------
    sources
        Dataset folders (two or more), e.g. a recorded session and a simulated study.
    out_dir
        The merged dataset; must not exist unless ``overwrite``.
    overwrite
        Replace ``out_dir`` if it exists (as a whole, atomically).

    Raises
    ------
    InvalidInputError
        Fewer than two sources; the output is one of them, lies inside one or holds one; a
        dataset is given twice (the same folder or identical runs); a participant id appears
        in two datasets; the same scenario name is described differently; or the datasets
        used different cars, sample rates or emergence probabilities.
    ModelFileError
        A source does not load (see :func:`load_demonstrations`).
    """
    if len(sources) < 2:
        raise InvalidInputError(f"merging needs at least two datasets, got {len(sources)}")
    out = Path(out_dir)
    _check_places(sources, out)
    sets = [load_demonstrations(s) for s in sources]
    _check_distinct(sources, sets)
    first_protocol = _comparable(sets[0].manifest.get("protocol", {}))
    runs: list[Run] = []
    drivers: list[dict] = []
    scenarios: dict = {}
    kinds: list[str] = []
    notes: list[str] = []
    for path, data in zip(sources, sets, strict=True):
        protocol = _comparable(data.manifest.get("protocol", {}))
        if protocol != first_protocol:
            raise InvalidInputError(
                f"{path}: its protocol {protocol} differs from {sources[0]}'s {first_protocol}; "
                "runs of different cars, sample rates or emergence probabilities are not merged"
            )
        for name, described in (data.manifest.get("scenarios") or {}).items():
            if name in scenarios and scenarios[name] != described:
                raise InvalidInputError(
                    f"{path}: scenario {name!r} is described differently in another dataset"
                )
            scenarios[name] = described
        source = str(data.manifest.get("source", "unknown"))
        kinds.append(source)
        note = str(data.manifest.get("note", "")).strip()
        notes.append(f"{Path(path).name} ({source}): {note}" if note else f"{Path(path).name} ({source})")
        listed = {
            int(d["driver_id"]): d
            for d in (data.manifest.get("population", {}) or {}).get("drivers", [])
            if isinstance(d, dict) and "driver_id" in d
        }
        remap: dict[int, int] = {}
        for original in sorted(set(listed) | set(data.driver_ids())):
            remap[original] = len(drivers)
            entry = {k: v for k, v in listed.get(original, {}).items() if k != "driver_id"}
            drivers.append(
                {
                    "driver_id": remap[original],
                    "source": source,
                    "dataset": str(path),
                    "original_driver_id": original,
                    **entry,
                }
            )
        for run in data.runs:
            runs.append(replace(run, run_id=len(runs), driver_id=remap[run.driver_id]))
    kind = kinds[0] if len(set(kinds)) == 1 else "mixed"
    protocol = {
        **first_protocol,
        "merged": [
            {"dataset": str(p), **d.manifest.get("protocol", {})} for p, d in zip(sources, sets, strict=True)
        ],
    }
    return write_demonstrations(
        runs,
        out,
        scenarios=scenarios,
        source=kind,
        note="Merged datasets: " + "; ".join(notes),
        protocol=protocol,
        population={"drivers": drivers, "merged_from": [str(p) for p in sources]},
        overwrite=overwrite,
    )
