"""A recording session: the paper's protocol for one participant, written run by run.

Protocol (:class:`~study.StudyProtocol`, as :func:`~study.run_study` uses it): an
unrecorded pilot run to get used to the car, in which the pedestrian behind the van always
walks out and people cross from the pathways, then the study's 8 scenarios in an order drawn
from the session seed and the participant's number, each with the 30 % emerging pedestrian and
pathways lined with moving people.

Recording: the folder is a demonstration dataset of the existing schema
(:mod:`study.demonstrations`, ``source = "recorded"``) from the moment the session starts.
After each completed run the whole dataset is rewritten by :func:`write_demonstrations`, which
writes a temporary sibling folder and renames it into place; so the folder always holds the
runs completed so far and nothing of an aborted run. The participant's form (driving
experience), run order, seeds and progress live in the manifest's ``population.drivers``
table; ``resume=True`` continues an interrupted session from there. A folder holds any number
of participants, one session each, and one session at a time: a session holds the folder's
:func:`~preempt_base.atomic.output_lock` from start to end, so a second one into the same folder is
refused at once instead of writing its runs over the first one's.
"""

from __future__ import annotations

import datetime
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from preempt_base import InvalidInputError
from preempt_base.atomic import output_lock
from preempt_base.validation import require_range
from scenarios.spec import ScenarioSpec, scenario_from_dict, study_scenario
from scenarios.world import World
from study.demonstrations import Run, load_demonstrations, write_demonstrations
from study.episode import EpisodeRecord
from study.recorder.crowd import Crowd, CrowdSettings
from study.recorder.drive import Drive, DriveSettings
from study.recorder.inputs import InputSource
from study.recorder.view import FirstPersonView, Hud
from study.recorder.window import DriveOutcome, Screenshot, SimulatorWindow
from study.runner import StudyProtocol, run_from_record

__all__ = [
    "RECORDED_NOTE",
    "ParticipantForm",
    "SessionResult",
    "SessionSettings",
    "participant_plan",
    "replay",
    "run_session",
    "screenshot_run",
]

RECORDED_NOTE = "Recorded with `preempt record`: people driving the simulator window."
_NAME_MAX = 64


@dataclass(frozen=True)
class ParticipantForm:
    """Who drives: the participant's id and the short driving-experience form."""

    participant: str
    """Participant id as the study names them (e.g. ``"P07"``)."""
    experience_years: float
    """Years since the driving licence [years]."""
    hours_per_week: float
    """Hours driven in a typical week [h/week]."""

    def __post_init__(self) -> None:
        if not isinstance(self.participant, str) or not self.participant.strip():
            raise InvalidInputError(f"participant id must be a non-empty string, got {self.participant!r}")
        if len(self.participant) > _NAME_MAX or any(c in self.participant for c in "\n\r\t"):
            raise InvalidInputError(
                f"participant id must be one line of at most {_NAME_MAX} characters, got {self.participant!r}"
            )
        require_range("experience_years", self.experience_years, 0.0, 80.0, low_inclusive=True, unit="years")
        require_range("hours_per_week", self.hours_per_week, 0.0, 112.0, low_inclusive=True, unit="h/week")


@dataclass(frozen=True)
class SessionSettings:
    """Everything a session needs besides the participant and the input device."""

    protocol: StudyProtocol = field(default_factory=StudyProtocol)
    """The study's protocol (scenarios, pilot, emergence probability, the car)."""
    seed: int = 0
    """Session seed: with the participant's number it fixes the run order and every run."""
    drive: DriveSettings = field(default_factory=DriveSettings)
    """Plant and pedal map; its car must be the protocol's."""
    crowd: CrowdSettings = field(default_factory=CrowdSettings)
    """People walking the pathways in recorded runs."""
    pilot_crowd: CrowdSettings = field(default_factory=lambda: CrowdSettings(crossers=2))
    """People in the pilot run, some of whom cross the road."""
    pilot: bool = True
    """Drive the unrecorded pilot run first."""

    def __post_init__(self) -> None:
        if not isinstance(self.protocol, StudyProtocol):
            raise InvalidInputError(f"protocol must be a StudyProtocol, got {type(self.protocol).__name__}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise InvalidInputError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.drive.vehicle != self.protocol.vehicle:
            raise InvalidInputError(
                "drive.vehicle must be the protocol's vehicle (the car every driver drives)"
            )

    def protocol_dict(self) -> dict:
        """The manifest's ``protocol`` table: the study protocol plus how the window drives."""
        return {
            **self.protocol.to_dict(),
            "session_seed": self.seed,
            "recorder": {
                **self.drive.to_dict(),
                "crowd_walkers_per_100m": self.crowd.walkers_per_100m,
                "pilot_crossers": self.pilot_crowd.crossers,
                "pilot_run": self.pilot,
            },
        }


def participant_plan(protocol: StudyProtocol, seed: int, driver_id: int) -> tuple[list[str], list[int]]:
    """Run order and seeds of a participant: ``(order, [pilot_seed, seed per run...])``.

    Parameters
    ----------
    protocol
        Scenarios and whether their order is shuffled.
    seed
        The session's seed.
    driver_id
        The participant's id.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(driver_id), 14]))
    order = list(protocol.scenario_names)
    if protocol.shuffle_order:
        rng.shuffle(order)
    seeds = [int(v) for v in rng.integers(0, 2**31 - 1, size=len(order) + 1)]
    return order, seeds


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


class _Store:
    """The dataset folder and the participant's entry in it."""

    def __init__(
        self,
        out_dir: Path,
        settings: SessionSettings,
        form: ParticipantForm | None,
        participant: str,
        resume: bool,
        source: InputSource,
    ) -> None:
        self.out = out_dir
        self.settings = settings
        protocol_dict = settings.protocol_dict()
        if (out_dir / "manifest.json").exists():
            data = load_demonstrations(out_dir)
            if data.manifest.get("source") != "recorded" or "recorder" not in data.manifest.get(
                "protocol", {}
            ):
                raise InvalidInputError(
                    f"{out_dir} is a dataset not written by `preempt record`; record into a new folder "
                    "and merge them with `preempt record --merge`"
                )
            stored = {k: v for k, v in data.manifest["protocol"].items() if k != "recorder"}
            wanted = {k: v for k, v in protocol_dict.items() if k != "recorder"}
            if stored != wanted:
                raise InvalidInputError(
                    f"{out_dir} was recorded with a different protocol or session seed "
                    f"({stored}); use the same settings or a new folder"
                )
            self.runs: list[Run] = list(data.runs)
            self.drivers: list[dict] = list(data.manifest.get("population", {}).get("drivers", []))
            self.scenarios: dict = dict(data.manifest.get("scenarios", {}))
        elif stale := sorted(out_dir.parent.glob(f".{out_dir.name}.old-*")):
            # The writer replaces a dataset by renaming the old folder aside first; a crash
            # between the two renames leaves only that copy. Do not start afresh over it.
            raise InvalidInputError(
                f"{out_dir} is missing but {stale[-1]} holds its last complete version (a write "
                f"was interrupted); rename it to {out_dir} and run again"
            )
        elif out_dir.exists() and any(out_dir.iterdir()):
            raise InvalidInputError(f"{out_dir} exists and is not a dataset; choose a new or empty folder")
        else:
            self.runs, self.drivers, self.scenarios = [], [], {}
        self.protocol = protocol_dict
        entry = next((d for d in self.drivers if d.get("participant") == participant), None)
        if entry is not None and not resume:
            state = (
                "complete"
                if entry.get("status") == "complete"
                else "interrupted; pass --resume to continue it"
            )
            raise InvalidInputError(
                f"participant {participant!r} already has a session in {out_dir} ({state})"
            )
        if entry is None and resume:
            raise InvalidInputError(f"participant {participant!r} has no session in {out_dir} to resume")
        if entry is not None and entry.get("status") == "complete":
            raise InvalidInputError(
                f"participant {participant!r} finished their session in {out_dir}; nothing to resume"
            )
        if entry is None:
            if form is None:
                raise InvalidInputError("a new participant needs the driving-experience form")
            ids = [int(d["driver_id"]) for d in self.drivers] + [r.driver_id for r in self.runs]
            driver_id = max(ids, default=-1) + 1
            order, seeds = participant_plan(settings.protocol, settings.seed, driver_id)
            entry = {
                "driver_id": driver_id,
                "participant": form.participant,
                "experience_years": form.experience_years,
                "hours_per_week": form.hours_per_week,
                "input": source.name,
                "device": source.device_name,
                "order": order,
                "pilot_seed": seeds[0],
                "run_seeds": dict(zip(order, seeds[1:], strict=True)),
                "pilot_done": not settings.pilot,
                "pilot_collision": None,
                "completed": [],
                "run_ids": {},
                "pauses": 0,
                "sessions": 1,
                "status": "in progress",
                "started_utc": _now(),
                "updated_utc": _now(),
            }
            self.drivers.append(entry)
        else:
            entry["sessions"] = int(entry.get("sessions", 1)) + 1
            entry.setdefault("resumed_with", []).append(f"{source.name}: {source.device_name}")
            entry["updated_utc"] = _now()
        self.entry = entry
        for name in settings.protocol.scenario_names:
            self.scenarios.setdefault(
                name, study_scenario(name, settings.protocol.emergence_probability).to_dict()
            )
        self.write()

    @property
    def remaining(self) -> list[str]:
        done = set(self.entry["completed"])
        return [name for name in self.entry["order"] if name not in done]

    def write(self) -> None:
        write_demonstrations(
            self.runs,
            self.out,
            scenarios=self.scenarios,
            source="recorded",
            note=RECORDED_NOTE,
            protocol=self.protocol,
            population={"drivers": self.drivers},
            overwrite=True,
        )

    def commit(self, name: str, spec: ScenarioSpec, record: EpisodeRecord, pauses: int) -> Run:
        run_id = max((r.run_id for r in self.runs), default=-1) + 1
        # The study's own conversion, so recorded and simulated runs are written alike.
        run = run_from_record(run_id, int(self.entry["driver_id"]), spec, record)
        self.runs.append(run)
        self.entry["completed"].append(name)
        self.entry["run_ids"][name] = run_id
        self.entry["pauses"] = int(self.entry.get("pauses", 0)) + pauses
        if not self.remaining:
            self.entry["status"] = "complete"
        self.entry["updated_utc"] = _now()
        self.write()
        return run


@dataclass(frozen=True)
class SessionResult:
    """What a session did."""

    path: Path
    """The dataset folder."""
    participant: str
    """Participant id."""
    driver_id: int
    """Their ``driver_id`` in the dataset."""
    recorded: tuple[int, ...]
    """Run ids recorded in this session."""
    status: str
    """``"complete"``, ``"interrupted"`` (aborted; resume later) or ``"screenshot"``."""
    remaining: tuple[str, ...]
    """Scenarios still to drive."""


def run_session(
    window: SimulatorWindow,
    source: InputSource,
    out_dir: str | os.PathLike,
    form: ParticipantForm | None,
    settings: SessionSettings | None = None,
    *,
    participant: str | None = None,
    resume: bool = False,
    log: Callable[[str], None] | None = None,
) -> SessionResult:
    """Run the protocol for one participant in ``window`` and record it into ``out_dir``.

    Parameters
    ----------
    window
        The simulator window.
    source
        Who drives (keyboard, wheel, gamepad, script, simulated driver).
    out_dir
        Dataset folder; created, or extended with a new participant, or (``resume``) the
        participant's interrupted session continued.
    form
        The participant's id and form (may be None when resuming; ``participant`` names them).
    resume
        Continue the participant's interrupted session.
    log
        Receives one line per event (run recorded, aborted); ``None`` for silence.
    settings
        Vehicle, view, control period and protocol of the session; the defaults when None.
    participant
        Id of the participant whose interrupted session ``resume`` continues (when ``form`` is
        None).

    Raises
    ------
    OutputError
        Another process records into (or otherwise writes) ``out_dir``: one session per
        folder at a time, so no session's runs are written over by another's.
    """
    settings = settings if settings is not None else SessionSettings()
    name = participant if participant is not None else (form.participant if form is not None else None)
    if name is None:
        raise InvalidInputError("run_session needs the participant's form or id")
    out = Path(out_dir)
    # The whole session holds the folder's lock, not only each rewrite: a second session
    # loading the folder between two of our rewrites would write its runs over ours.
    with output_lock(out):
        return _record(window, source, out, form, settings, name, resume, log)


def _record(
    window: SimulatorWindow,
    source: InputSource,
    out: Path,
    form: ParticipantForm | None,
    settings: SessionSettings,
    name: str,
    resume: bool,
    log: Callable[[str], None] | None,
) -> SessionResult:
    """The body of :func:`run_session`, run while holding the folder's lock."""
    store = _Store(out, settings, form, name, resume, source)
    say = log if log is not None else (lambda _line: None)
    protocol = settings.protocol
    driver_id = int(store.entry["driver_id"])
    recorded: list[int] = []

    def result(status: str) -> SessionResult:
        return SessionResult(out, name, driver_id, tuple(recorded), status, tuple(store.remaining))

    if not store.entry["pilot_done"]:
        pilot = study_scenario(protocol.pilot_scenario, protocol.pilot_emergence_probability)
        seed = int(store.entry["pilot_seed"])
        drive = Drive(pilot, seed, settings.drive, settings.pilot_crowd, crowd_seed=seed)
        outcome = _drive_one(
            window,
            drive,
            source,
            "Pilot run (not recorded)",
            "Pilot run: get used to the car",
            (
                "Drive along the street as you would; this run is not recorded.",
                "Press Enter or a button to start.",
            ),
            seed,
        )
        if not outcome.completed:
            say("pilot run aborted; nothing recorded")
            return result("interrupted")
        store.entry["pilot_done"] = True
        store.entry["pilot_collision"] = outcome.record.collision if outcome.record is not None else None
        store.write()
        say("pilot run done (not recorded)")
    order = list(store.entry["order"])
    for scenario in store.remaining:
        k = order.index(scenario) + 1
        spec = study_scenario(scenario, protocol.emergence_probability)
        seed = int(store.entry["run_seeds"][scenario])
        drive = Drive(spec, seed, settings.drive, settings.crowd, crowd_seed=seed)
        outcome = _drive_one(
            window,
            drive,
            source,
            f"Run {k} of {len(order)}",
            f"Run {k} of {len(order)}",
            ("Drive along the street as you would.", "Press Enter or a button to start."),
            seed,
        )
        if not outcome.completed or outcome.record is None:
            say(f"run {k} ({scenario}) aborted; nothing of it was written; resume with --resume")
            return result("interrupted")
        run = store.commit(scenario, spec, outcome.record, outcome.pauses)
        recorded.append(run.run_id)
        say(
            f"recorded run {run.run_id}: {scenario} ({len(run.t_s)} samples, "
            f"{'no collision' if run.good else 'collision: ' + str(run.collision)})"
        )
    return result("complete")


def _drive_one(
    window: SimulatorWindow,
    drive: Drive,
    source: InputSource,
    title: str,
    message: str,
    lines: Sequence[str],
    scenery_seed: int,
    screenshot: Screenshot | None = None,
) -> DriveOutcome:
    view = FirstPersonView(drive.world, window.settings.view, drive.crowd, scenery_seed=scenery_seed)
    source.start_run(drive.spec, drive.settings.vehicle)
    if not window.wait_for_start(view, drive.state, source, message, lines):
        return DriveOutcome("aborted", None, 0, 0, 0)
    return window.drive(drive, source, view, title, screenshot)


def screenshot_run(
    window: SimulatorWindow,
    source: InputSource,
    scenario: str,
    path: str | os.PathLike,
    at_s: float = 0.0,
    settings: SessionSettings | None = None,
    seed: int = 0,
) -> Path:
    """Drive ``scenario`` until ``at_s`` and save the view as PNG (nothing is recorded).

    Parameters
    ----------
    window
        The simulator window.
    source
        Who drives.
    scenario
        A study scenario's name.
    path
        The PNG file to write.
    at_s
        Position along the road at which the view is saved [m].
    settings
        Vehicle, view and control period; the defaults when None.
    seed
        Seed of the run (pedestrian and traffic).
    """
    settings = settings if settings is not None else SessionSettings()
    spec = study_scenario(scenario, settings.protocol.emergence_probability)
    drive = Drive(spec, seed, settings.drive, settings.crowd, crowd_seed=seed)
    view = FirstPersonView(drive.world, window.settings.view, drive.crowd, scenery_seed=seed)
    source.start_run(spec, settings.drive.vehicle)
    outcome = window.drive(drive, source, view, "", Screenshot(Path(path), at_s))
    if outcome.status != "screenshot":
        raise InvalidInputError(
            f"the run ended at {drive.t_s:.1f} s ({outcome.status}) before the screenshot time {at_s:g} s"
        )
    return Path(path)


# Replay -----------------------------------------------------------------------------------
def _replay_scene(manifest: dict, run: Run) -> tuple[ScenarioSpec, Crowd | None, int]:
    described = manifest.get("scenarios", {}).get(run.scenario)
    spec = scenario_from_dict(described) if isinstance(described, dict) else study_scenario(run.scenario)
    recorder = manifest.get("protocol", {}).get("recorder")
    drivers = manifest.get("population", {}).get("drivers", [])
    entry = next((d for d in drivers if d.get("driver_id") == run.driver_id and "run_seeds" in d), None)
    if isinstance(recorder, dict) and entry is not None and run.scenario in entry["run_seeds"]:
        seed = int(entry["run_seeds"][run.scenario])
        crowd_settings = CrowdSettings(walkers_per_100m=float(recorder.get("crowd_walkers_per_100m", 6.0)))
        crowd = Crowd(spec.road, (spec.ego_start_s_m - 30.0, spec.end_s_m + 80.0), seed, crowd_settings)
        return spec, crowd, seed
    return spec, None, run.run_id


def replay(
    window: SimulatorWindow,
    dataset: str | os.PathLike,
    run_ids: Sequence[int] | None = None,
    speed: float = 1.0,
    screenshot: Screenshot | None = None,
) -> int:
    """Play recorded runs back in the first-person view; returns the frames shown.

    The ego, the pedestrian and the oncoming cars are placed where the samples say (oncoming
    cars move with time only); the crowd of a recorded session is regenerated from its seed.
    Visibility is evaluated from each replayed pose, as in the live view. ``Esc`` stops.

    Parameters
    ----------
    window
        The simulator window.
    dataset
        A dataset folder.
    run_ids
        The runs to play; every run when None.
    speed
        Playback speed, 1 for real time.
    screenshot
        Save the view at a position and stop; None to play to the end.
    """
    require_range("speed", speed, 0.0, 100.0, unit="x")
    data = load_demonstrations(dataset)
    wanted = None if run_ids is None else {int(i) for i in run_ids}
    runs = [r for r in data.runs if wanted is None or r.run_id in wanted]
    if wanted is not None and len(runs) != len(wanted):
        missing = sorted(wanted - {r.run_id for r in runs})
        raise InvalidInputError(f"{dataset}: no runs with ids {missing}")
    names = {
        d.get("driver_id"): d.get("participant")
        for d in data.manifest.get("population", {}).get("drivers", [])
    }
    frames = 0
    dt = 0.1
    for run in runs:
        spec, crowd, scenery_seed = _replay_scene(data.manifest, run)
        world = World(spec, seed=0)
        view = FirstPersonView(world, window.settings.view, crowd, scenery_seed=scenery_seed)
        path = spec.road.reference_path
        who = names.get(run.driver_id) or f"driver {run.driver_id}"
        title = f"Replay: {who}, {run.scenario} (run {run.run_id})"
        t_end = float(run.t_s[-1])
        t = 0.0
        crowd_t = 0.0
        while t <= t_end + 1e-9:
            for event in window.poll_events():
                if window.is_quit(event):
                    return frames
            k = min(int(np.searchsorted(run.t_s, t, side="right")) - 1, len(run.t_s) - 1)
            k = max(k, 0)
            k1 = min(k + 1, len(run.t_s) - 1)
            span = float(run.t_s[k1] - run.t_s[k])
            a = 0.0 if span <= 0.0 else min(max((t - float(run.t_s[k])) / span, 0.0), 1.0)

            def lerp(values: np.ndarray, k: int = k, k1: int = k1, a: float = a) -> float:
                return float(values[k] + a * (values[k1] - values[k]))

            heading = float(run.heading_rad[k]) + a * math.remainder(
                float(run.heading_rad[k1] - run.heading_rad[k]), 2 * math.pi
            )
            pose = np.array([lerp(run.x_m), lerp(run.y_m), heading, lerp(run.speed_mps), 0.0])
            world.time_s = t
            if spec.pedestrians and math.isfinite(run.ped_x_m[k]):
                ps, pd = path.to_frenet(lerp(run.ped_x_m), lerp(run.ped_y_m))
                world.pedestrians[0].s_m, world.pedestrians[0].d_m = float(ps), float(pd)
                world.pedestrians[0].walking = bool(run.ped_walking[k] == 1.0)
            if crowd is not None:
                ego_s = float(path.to_frenet(pose[0], pose[1])[0])
                while crowd_t < t - 1e-9:
                    crowd.step(dt, ego_s, 0.0, pose[3])
                    crowd_t += dt
            window.show(view, pose, Hud(float(pose[3]), title=title))
            frames += 1
            if screenshot is not None and t >= screenshot.at_s - 1e-9:
                window.save_screenshot(screenshot.path)
                return frames
            frame_dt = window.tick() if window.settings.realtime else dt
            t += frame_dt * speed
    return frames
