"""Sessions through the window's loop: scripted and simulated drivers produce a study folder
that `preempt analyze` and `preempt train` accept; aborted runs and crashes leave the folder
loadable; an unplugged device pauses the run; --resume continues; replay and screenshots."""

from __future__ import annotations

import json

import numpy as np
import pytest

import preempt_cli
from preempt_base import InvalidInputError
from scenarios import STUDY_SCENARIO_NAMES, study_scenario
from study import DriverParams, StudyProtocol, drive_episode, load_demonstrations
from study.recorder import (
    Drive,
    DriveSettings,
    FirstPersonView,
    JoystickSource,
    ParticipantForm,
    Screenshot,
    ScriptedSource,
    SessionSettings,
    SimulatedDriverSource,
    default_calibration,
    participant_plan,
    replay,
    run_session,
)
from tests.study.recorder.conftest import ScriptedEvents, pygame

# Keep the speed (coasting is balanced by 0.4 / 3.4 of throttle) and swerve a little around the van.
COMMANDS = """t_s,steer,throttle,brake
0,0,0.1176,0
4,0.03,0.1176,0
5,-0.03,0.1176,0
6,0,0.1176,0
10.5,-0.03,0.1176,0
11.5,0.03,0.1176,0
12.5,0,0.1176,0
"""


def one_scenario(names=("van-near-uni",), emergence: float = 0.0, pilot: bool = False, seed: int = 3):
    protocol = StudyProtocol(scenario_names=tuple(names), emergence_probability=emergence)
    return SessionSettings(protocol=protocol, seed=seed, pilot=pilot)


def leftovers(folder) -> list[str]:
    """Temporary siblings a writer left behind."""
    return [p.name for p in folder.parent.iterdir() if p.name.startswith(".")]


@pytest.fixture
def commands(tmp_path):
    path = tmp_path / "commands.csv"
    path.write_text(COMMANDS)
    return path


def test_scripted_and_simulated_drivers_make_a_study_folder_analyze_and_train_accept(
    tmp_path, commands, window_factory
):
    out = tmp_path / "recorded"
    settings = one_scenario()
    window = window_factory()
    first = run_session(window, ScriptedSource(commands), out, ParticipantForm("P01", 4, 6), settings)
    second = run_session(
        window, SimulatedDriverSource(seed=2), out, ParticipantForm("P02", 20, 12.5), settings
    )
    assert (first.status, second.status) == ("complete", "complete")
    data = load_demonstrations(out)
    assert [r.scenario for r in data.runs] == ["van-near-uni", "van-near-uni"]
    assert [r.driver_id for r in data.runs] == [0, 1] and all(r.good for r in data.runs)
    assert data.manifest["source"] == "recorded"
    drivers = data.manifest["population"]["drivers"]
    assert [(d["participant"], d["experience_years"], d["hours_per_week"]) for d in drivers] == [
        ("P01", 4, 6),
        ("P02", 20, 12.5),
    ]
    assert [d["input"] for d in drivers] == ["script", "simulated"]
    scripted = data.runs[0]
    assert np.max(scripted.d_m) > 0.3  # the scripted swerve is in the recording
    np.testing.assert_allclose(np.diff(scripted.t_s), 0.1)

    report, models = tmp_path / "report", tmp_path / "models.json"
    assert preempt_cli.main(["analyze", str(out), "--out", str(report), "--no-plots"]) == 0
    assert (report / "table1.csv").exists()
    assert preempt_cli.main(["train", str(out), "--out", str(models)]) == 0
    assert [m["name"] for m in json.loads(models.read_text())["models"]] == ["van-near-uni"]


def test_a_simulated_driver_through_the_window_drives_exactly_as_in_the_study(window_factory):
    spec = study_scenario("truck-near-bi", 0.3)
    seed = 11
    reference = drive_episode(spec, DriverParams(), seed)
    drive = Drive(spec, seed, DriveSettings())
    source = SimulatedDriverSource(
        DriverParams(), np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
    )
    source.start_run(spec, drive.settings.vehicle)
    window = window_factory()
    outcome = window.drive(drive, source, FirstPersonView(drive.world, window.settings.view))
    assert outcome.completed
    np.testing.assert_allclose(outcome.record.states, reference.states, atol=1e-12)
    assert outcome.record.collision == reference.collision
    assert outcome.frames == len(reference.t_s) - 1  # one frame per control period


def test_an_aborted_run_leaves_the_folder_loadable_and_resume_finishes_it(tmp_path, window_factory):
    out = tmp_path / "session"
    settings = one_scenario(("van-far-uni", "truck-far-bi", "van-near-bi"), emergence=0.3, pilot=True)
    lines: list[str] = []
    since: list[int] = []

    def on_poll(frame: int) -> None:
        if any(line.startswith("recorded run") for line in lines) and not since:
            since.append(frame)

    def events() -> list:
        frame = events.polls  # type: ignore[attr-defined]
        events.polls += 1  # type: ignore[attr-defined]
        on_poll(frame)
        if since and frame - since[0] == 25:  # 2.5 s into the second recorded run
            return [pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE)]
        return []

    events.polls = 0  # type: ignore[attr-defined]
    window = window_factory(events=events)
    form = ParticipantForm("P03", 2, 1)
    result = run_session(window, SimulatedDriverSource(seed=4), out, form, settings, log=lines.append)
    assert result.status == "interrupted"
    data = load_demonstrations(out)
    entry = data.manifest["population"]["drivers"][0]
    assert len(data.runs) == 1 and entry["status"] == "in progress" and entry["pilot_done"]
    assert entry["completed"] == entry["order"][:1] and list(result.remaining) == entry["order"][1:]
    assert leftovers(out) == []

    with pytest.raises(InvalidInputError, match="pass --resume"):
        run_session(window_factory(), SimulatedDriverSource(), out, form, settings)
    resumed = run_session(
        window_factory(), SimulatedDriverSource(seed=5), out, None, settings, participant="P03", resume=True
    )
    assert resumed.status == "complete" and resumed.remaining == ()
    data = load_demonstrations(out)
    entry = data.manifest["population"]["drivers"][0]
    assert [r.scenario for r in data.runs] == entry["order"] == entry["completed"]
    assert entry["sessions"] == 2 and entry["status"] == "complete"
    assert sorted(entry["order"]) == sorted(settings.protocol.scenario_names)
    with pytest.raises(InvalidInputError, match="nothing to resume"):
        run_session(
            window_factory(), SimulatedDriverSource(), out, None, settings, participant="P03", resume=True
        )


def test_aborting_the_first_run_leaves_an_empty_loadable_folder(tmp_path, window_factory):
    out = tmp_path / "session"
    events = ScriptedEvents({5: [pygame.event.Event(pygame.QUIT)]})
    result = run_session(
        window_factory(events=events),
        SimulatedDriverSource(),
        out,
        ParticipantForm("P04", 1, 1),
        one_scenario(),
    )
    assert result.status == "interrupted"
    data = load_demonstrations(out)
    assert data.runs == () and data.manifest["population"]["drivers"][0]["participant"] == "P04"


def test_a_crash_while_writing_keeps_the_previous_folder(tmp_path, window_factory, monkeypatch):
    import study.demonstrations as demonstrations

    out = tmp_path / "session"
    settings = one_scenario(("van-far-uni", "truck-far-uni"))
    real = demonstrations._write_synced
    writes: list[str] = []

    def failing(path, text):
        writes.append(path.name)
        if path.name == "samples.csv" and len(writes) > 6:  # the second run's commit
            raise OSError("disk full")
        return real(path, text)

    monkeypatch.setattr(demonstrations, "_write_synced", failing)
    with pytest.raises(OSError, match="disk full"):
        run_session(window_factory(), SimulatedDriverSource(), out, ParticipantForm("P05", 1, 1), settings)
    data = load_demonstrations(out)
    assert len(data.runs) == 1
    assert leftovers(out) == []


def test_unplugging_the_wheel_pauses_the_run_without_corrupting_it(tmp_path, fake_joystick, window_factory):
    fake_joystick.axes[2] = 0.6  # a little throttle: travel 0.2
    removed = pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=fake_joystick.instance_id)
    added = pygame.event.Event(pygame.JOYDEVICEADDED, device_index=0)

    def floor_it(frame: int) -> None:
        if frame == 31:
            fake_joystick.axes[2] = -1.0  # pressed while unplugged: must have no effect yet

    events = ScriptedEvents({30: [removed], 60: [added]}, on_poll=floor_it)
    source = JoystickSource(fake_joystick, default_calibration("wheel"), open_device=lambda _i: fake_joystick)
    out = tmp_path / "session"
    result = run_session(
        window_factory(events=events), source, out, ParticipantForm("P06", 9, 2), one_scenario()
    )
    assert result.status == "complete"
    data = load_demonstrations(out)
    (run,) = data.runs
    assert data.manifest["population"]["drivers"][0]["pauses"] == 1
    np.testing.assert_allclose(np.diff(run.t_s), 0.1)
    steps = np.hypot(np.diff(run.x_m), np.diff(run.y_m))
    assert np.all(steps <= 0.1 * np.maximum(run.speed_mps[:-1], run.speed_mps[1:]) + 0.05)  # no jump
    # Speed grows only after the device came back (and the countdown ran).
    before = run.speed_mps[: 30 - 1]
    assert np.all(np.diff(before) < 0.1)
    assert run.speed_mps.max() > before.max() + 1.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"participant": ""}, "non-empty"),
        ({"participant": "a\nb"}, "one line"),
        ({"experience_years": -1.0}, "experience_years"),
        ({"hours_per_week": 200.0}, "hours_per_week"),
    ],
)
def test_the_form_is_validated(kwargs, match):
    fields = {"participant": "P1", "experience_years": 3.0, "hours_per_week": 5.0, **kwargs}
    with pytest.raises(InvalidInputError, match=match):
        ParticipantForm(**fields)


def test_the_plan_is_seeded_per_participant():
    protocol = StudyProtocol()
    order, seeds = participant_plan(protocol, 7, 0)
    assert sorted(order) == sorted(STUDY_SCENARIO_NAMES) and len(seeds) == 9
    assert participant_plan(protocol, 7, 0) == (order, seeds)
    orders = {tuple(participant_plan(protocol, 7, k)[0]) for k in range(6)}
    assert len(orders) > 1
    assert participant_plan(StudyProtocol(shuffle_order=False), 7, 3)[0] == list(STUDY_SCENARIO_NAMES)


def test_the_manifest_states_the_protocol(tmp_path, window_factory):
    out = tmp_path / "session"
    settings = SessionSettings(StudyProtocol(scenario_names=("van-far-uni",)), pilot=True)
    run_session(window_factory(), SimulatedDriverSource(), out, ParticipantForm("P07", 3, 3), settings)
    manifest = load_demonstrations(out).manifest
    protocol = manifest["protocol"]
    assert protocol["emergence_probability"] == 0.3 and protocol["pilot_recorded"] is False
    assert protocol["pilot_emergence_probability"] == 1.0 and protocol["recorder"]["pilot_crossers"] == 2
    assert protocol["recorder"]["control_period_s"] == 0.1
    assert manifest["scenarios"]["van-far-uni"]["pedestrians"][0]["emergence_probability"] == 0.3


@pytest.mark.parametrize("what", ["simulated dataset", "other folder", "other protocol"])
def test_refuses_folders_it_cannot_extend(tmp_path, window_factory, small_study, what):
    if what == "simulated dataset":
        out, match = small_study.path, "not written by `preempt record`"
    elif what == "other folder":
        out, match = tmp_path / "stuff", "is not a dataset"
        out.mkdir()
        (out / "notes.txt").write_text("hello")
    else:
        out, match = tmp_path / "session", "different protocol"
        run_session(
            window_factory(), SimulatedDriverSource(), out, ParticipantForm("P1", 1, 1), one_scenario()
        )
    with pytest.raises(InvalidInputError, match=match):
        run_session(
            window_factory(), SimulatedDriverSource(), out, ParticipantForm("P2", 1, 1), one_scenario(seed=9)
        )


def test_pilot_crossers_step_onto_the_road_as_the_car_comes():
    settings = SessionSettings()
    spec = study_scenario("van-far-uni", 1.0)
    drive = Drive(spec, 0, settings.drive, settings.pilot_crowd)
    crossers = drive.crowd.walkers[-settings.pilot_crowd.crossers :]
    start = [w.d_m for w in crossers]
    source = SimulatedDriverSource()
    source.start_run(spec, settings.drive.vehicle)
    while not drive.finished:
        drive.step(source.read(drive.context()))
    assert any(w.crossing or w.d_m != d for w, d in zip(crossers, start, strict=True))


def test_replay_and_screenshots(tmp_path, window_factory, small_study):
    out = tmp_path / "session"
    run_session(window_factory(), SimulatedDriverSource(), out, ParticipantForm("P08", 1, 1), one_scenario())
    (run,) = load_demonstrations(out).runs
    assert replay(window_factory(), out) == len(run.t_s)  # one frame per sample when not real time
    shot = tmp_path / "replay.png"
    frames = replay(window_factory(), out, [0], screenshot=Screenshot(shot, 2.0))
    assert frames == 21 and pygame.image.load(str(shot)).get_size() == (320, 180)
    assert replay(window_factory(), small_study.path, [0]) == len(small_study.runs[0].t_s)
    with pytest.raises(InvalidInputError, match="no runs with ids"):
        replay(window_factory(), out, [5])


def test_the_record_command(tmp_path, commands):
    out, shot, replayed = tmp_path / "cli", tmp_path / "view.png", tmp_path / "replayed.png"
    small = ["--width", "320", "--height", "180"]
    args = [
        "record",
        "--input",
        f"script:{commands}",
        "--fast",
        "--out",
        str(out),
        "--participant",
        "P09",
        "--years",
        "3",
        "--hours-per-week",
        "4",
        "--scenarios",
        "van-near-uni",
        "--no-pilot",
        *small,
    ]
    assert preempt_cli.main(args) == 0
    assert len(load_demonstrations(out).runs) == 1
    assert (
        preempt_cli.main(
            [
                "record",
                "--input",
                "script:simulated",
                "--fast",
                "--screenshot",
                str(shot),
                "--screenshot-at",
                "3",
                "--scenario",
                "van-near-bi",
                *small,
            ]
        )
        == 0
    )
    assert pygame.image.load(str(shot)).get_size() == (320, 180)
    assert (
        preempt_cli.main(
            [
                "record",
                "--replay",
                str(out),
                "--fast",
                "--screenshot",
                str(replayed),
                "--screenshot-at",
                "1",
                *small,
            ]
        )
        == 0
    )
    assert replayed.exists()
    merged = tmp_path / "merged"
    assert preempt_cli.main(["record", "--merge", str(out), str(out), "--out", str(merged)]) == 2  # once each
    assert not merged.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--input", "keyboard", "--fast", "--out", "X", "--participant", "P"], "only scripted inputs"),
        (
            ["--input", "script:simulated", "--fast", "--out", "X", "--participant", "P"],
            "--years and --hours",
        ),
        (["--input", "joystick", "--out", "X", "--participant", "P"], "--input must be one of"),
        (["--input", "keyboard", "--calibrate"], "--calibrate maps a joystick"),
        (["--merge", "A", "B"], "--merge needs --out"),
    ],
)
def test_record_command_errors(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert preempt_cli.main(["record", "--width", "160", "--height", "90", *args]) == 2
    assert message in capsys.readouterr().err


def test_frame_rate_benchmark_runs():
    from benchmarks import format_record_fps, time_record_fps

    timing = time_record_fps(160, 90, "van-near-uni", max_seconds=0.3)
    assert timing.frames > 0 and timing.fps > 0 and timing.video_driver == "dummy"
    assert "fps" in format_record_fps(timing)


def test_p_pauses_and_f12_saves_the_current_view(tmp_path):
    from study.recorder import SimulatorWindow, ViewSettings, WindowSettings

    def key(code):
        return [pygame.event.Event(pygame.KEYDOWN, key=code)]

    shot = tmp_path / "now.png"
    events = ScriptedEvents({10: key(pygame.K_p), 20: key(pygame.K_p), 30: key(pygame.K_F12)})
    settings = WindowSettings(
        ViewSettings(320, 180), realtime=False, interactive=False, resume_countdown_s=0.5
    )
    spec = study_scenario("van-far-uni", 0.0)
    drive = Drive(spec, 0, DriveSettings())
    source = SimulatedDriverSource()
    source.start_run(spec, drive.settings.vehicle)
    with SimulatorWindow(settings, events=events, screenshot_path=shot) as window:
        outcome = window.drive(drive, source, FirstPersonView(drive.world, settings.view))
    assert outcome.completed and outcome.pauses == 1
    assert outcome.paused_frames == 10 + 5  # paused from frame 10 to 20, then a 0.5 s countdown
    assert outcome.frames == len(outcome.record.t_s) - 1 + outcome.paused_frames
    np.testing.assert_allclose(np.diff(outcome.record.t_s), 0.1)
    assert pygame.image.load(str(shot)).get_size() == (320, 180)


def test_a_dataset_left_aside_by_an_interrupted_replace_is_not_overwritten(tmp_path, window_factory):
    out = tmp_path / "session"
    run_session(window_factory(), SimulatedDriverSource(), out, ParticipantForm("P1", 1, 1), one_scenario())
    out.rename(tmp_path / ".session.old-12345")  # as if the writer died between its two renames
    with pytest.raises(InvalidInputError, match="holds its last complete version"):
        run_session(
            window_factory(), SimulatedDriverSource(), out, ParticipantForm("P2", 1, 1), one_scenario()
        )
    assert not out.exists()


@pytest.mark.parametrize("frame_ms", [20, 250])
def test_real_time_pacing_does_not_change_the_drive(frame_ms):
    """Paced by a (fake) clock, the loop renders several frames per control period, or
    several periods per slow frame, and records exactly what the unpaced loop records."""
    from dataclasses import replace

    from study.recorder import SimulatorWindow, ViewSettings, WindowSettings

    spec = replace(study_scenario("van-near-bi", 0.3), max_duration_s=5.0)  # 50 control periods

    def drive_with(settings, **kwargs):
        drive = Drive(spec, 3, DriveSettings())
        source = SimulatedDriverSource(seed=1)
        source.start_run(spec, drive.settings.vehicle)
        with SimulatorWindow(settings, events=ScriptedEvents(), **kwargs) as window:
            outcome = window.drive(drive, source, FirstPersonView(drive.world, settings.view))
        return outcome

    view = ViewSettings(160, 90)
    fast = drive_with(WindowSettings(view, realtime=False, interactive=False))
    paced = drive_with(
        WindowSettings(view, realtime=True, interactive=False, max_fps=1000),
        frame_clock=lambda _fps: frame_ms,
    )
    np.testing.assert_array_equal(paced.record.states, fast.record.states)
    steps = len(fast.record.t_s) - 1
    if frame_ms < 100:
        # Every frame advances frame_ms of simulated time: about 100 / frame_ms frames a step.
        assert paced.frames == pytest.approx(steps * 100 / frame_ms, rel=0.05)
    else:
        # A slow frame catches up with several steps at once.
        assert paced.frames == pytest.approx(steps * 100 / frame_ms, abs=2)
