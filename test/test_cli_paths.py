"""Every input and output path of the file-driven commands: what cannot be
read or written is said before the work starts, with exit 2 and a message,
never a traceback; a reader that goes away (``| head``) stops a command
quietly."""

from __future__ import annotations

import io
import json
import pathlib

import pytest

from gough_dk_ros.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]
WORKSPACE = str(ROOT / "config" / "workspace_example.yaml")
MEASUREMENTS = str(ROOT / "config" / "calibration_example.yaml")


def _said(capsys, out: io.StringIO) -> str:
    """What a command said: on stderr, or as its JSON answer on stdout."""
    return capsys.readouterr().err + out.getvalue()


@pytest.fixture
def not_a_bag(tmp_path) -> str:
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "bag_0.db3").write_bytes(b"")
    return str(folder)


@pytest.mark.parametrize("command", ["replay", "play", "calibrate"])
def test_a_bag_folder_without_metadata_is_refused(capsys, tmp_path, not_a_bag, command) -> None:
    argv = [command, not_a_bag] + (["-o", str(tmp_path / "out.yaml")] if command == "calibrate" else [])
    out = io.StringIO()
    assert main(argv, stdout=out) == 2
    said = _said(capsys, out)
    assert "not a rosbag2 bag: the folder has no metadata.yaml" in said and "Traceback" not in said, said


def test_a_malformed_scheduler_address_is_refused(capsys) -> None:
    out = io.StringIO()
    assert main(["check-workspace", WORKSPACE, "--no-progress", "--scheduler", "not-an-address"], stdout=out) == 2
    said = _said(capsys, out)
    assert "--scheduler 'not-an-address': cannot connect" in said and "Traceback" not in said, said


def _outputs(tmp_path):
    folder = tmp_path / "folder"
    folder.mkdir()
    return {
        "a text plot": ("--plot", str(tmp_path / "x.txt"), "expected a file name ending in .png, .pdf, .svg"),
        "an empty plot path": ("--plot", "", "--plot: the path is empty"),
        "a folder as plot": ("--plot", str(folder), "expected a file name ending in"),
        "a plot in a missing folder": ("--plot", str(tmp_path / "no" / "x.png"), "does not exist"),
        "a plot under /proc": ("--plot", "/proc/gough_dk_test.png", "cannot be written"),
        "a folder as output": ("-o", str(folder), "is a folder; give a file name"),
        "an empty output path": ("-o", "", "--output: the path is empty"),
        "an output under /proc": ("-o", "/proc/gough_dk_test.yaml", "cannot be written"),
    }


OUTPUT_CASES = ["a text plot", "an empty plot path", "a folder as plot", "a plot in a missing folder", "a plot under /proc",
                "a folder as output", "an empty output path", "an output under /proc"]


@pytest.mark.parametrize("case", OUTPUT_CASES)
@pytest.mark.parametrize("command", ["replay", "check-workspace", "calibrate"])
def test_output_paths_are_checked_before_the_work(capsys, tmp_path, not_a_bag, command, case) -> None:
    """The bag given to replay is not a bag, and the workspace check would
    take seconds: an exit 2 naming the output shows the path was checked
    first."""
    option, path, message = _outputs(tmp_path)[case]
    takes = {"replay": "--plot", "check-workspace": "--plot", "calibrate": "-o"}[command]
    if option != takes:
        pytest.skip(f"{command} has no {option}")
    first = {"replay": ["replay", not_a_bag], "check-workspace": ["check-workspace", WORKSPACE, "--no-progress"],
             "calibrate": ["calibrate", MEASUREMENTS, "--no-progress"]}[command]
    out = io.StringIO()
    assert main(first + [option, path], stdout=out) == 2
    said = _said(capsys, out)
    assert message in said and "Traceback" not in said, said
    assert "metadata.yaml" not in said  # refused before the bag was opened
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "folder"]  # nothing written


class _GoneReader(io.StringIO):
    """A stdout whose reader has gone away."""

    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")


@pytest.mark.parametrize("argv", [
    ["ik"],
    ["check-workspace", WORKSPACE, "--no-progress", "--budget", "0.5"],
    ["calibrate", MEASUREMENTS, "--no-progress", "-o", "OUT"],
])
def test_a_reader_that_goes_away_stops_the_command_quietly(capsys, tmp_path, argv) -> None:
    argv = [str(tmp_path / "cal.yaml") if a == "OUT" else a for a in argv]
    home = json.dumps({"position": [0, 0, 0.512414], "orientation": [0, 0, 0, 1]}) + "\n"
    assert main(argv, stdin=io.StringIO(home), stdout=_GoneReader()) == 1
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["replay", "BAG", "--reset-after", "-1"], "--reset-after: expected a finite number >= 0"),
    (["replay", "BAG", "--reset-after", "nan"], "--reset-after: expected a finite number >= 0"),
    (["play", "BAG", "--wait", "-5"], "--wait: expected a finite number >= 0"),
    (["play", "BAG", "--rate", "0"], "--rate: expected a finite number > 0"),
    (["play", "BAG", "--rate", "inf"], "--rate: expected a finite number > 0"),
])
def test_bag_command_numbers_are_checked_before_the_bag(capsys, not_a_bag, argv, message) -> None:
    assert main([not_a_bag if a == "BAG" else a for a in argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "metadata.yaml" not in err, err
