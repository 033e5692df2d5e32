"""Reading a ``crowdtrack batch`` manifest (a folder, a CSV, a YAML file) and refusing a bad one before any work."""

from __future__ import annotations

from pathlib import Path

import pytest

from crowdtrack.errors import ConfigError, InputError
from crowdtrack.io.batch_manifest import BatchSource, SourceOptions, read_manifest
from crowdtrack.jobs.batch import plan_batch

TELEMETRY = Path(__file__).resolve().parents[1] / "fixtures" / "telemetry"


def _touch(path: Path, text: str = "x") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """Two loose videos (one with telemetry beside it), a sim clip and a MOT sequence."""
    root = tmp_path / "flights"
    _touch(root / "a.mp4")
    _touch(root / "a.srt", (TELEMETRY / "dji_mini2.srt").read_text())  # read before Ray starts: real files
    _touch(root / "b.MOV")
    _touch(root / "notes.txt")
    for name in ("clip", "seq"):
        _touch(root / name / "gt" / "gt.txt", "1,1,10,10,20,20,1,-1,-1,-1\n")
        _touch(root / name / "seqinfo.ini", "[Sequence]\nseqLength=1\n")
    _touch(root / "clip" / "clip.mp4")
    _touch(root / "clip" / "telemetry.csv", (TELEMETRY / "crowdtrack.csv").read_text())
    _touch(root / "seq" / "img1" / "000001.jpg")
    (root / "empty").mkdir()
    return root


def test_a_folder_gives_its_videos_clips_and_sequences_with_what_lies_beside_them(folder: Path) -> None:
    sources = {s.name: s for s in read_manifest(folder)}
    assert sorted(sources) == ["a", "b", "clip", "seq"]
    assert sources["a"] == BatchSource("a", folder / "a.mp4", folder / "a.srt")
    assert sources["b"].telemetry is None and sources["b"].gt is None
    assert sources["clip"] == BatchSource("clip", folder / "clip" / "clip.mp4", folder / "clip" / "telemetry.csv",
                                          gt=folder / "clip")
    assert sources["seq"].source == folder / "seq" / "img1" and sources["seq"].gt == folder / "seq"


def test_a_csv_gives_rows_with_paths_relative_to_it_and_their_options(folder: Path) -> None:
    manifest = _touch(folder / "list.csv", "source,name,telemetry,set,lag,report\n"
                                           "a.mp4,first,a.srt,gate.radius_px=12; confirmation.min_hits=3,0,false\n"
                                           "\n"
                                           "clip,,,,,\n")
    first, clip = read_manifest(manifest, SourceOptions(tracker="paper"))
    assert first == BatchSource("first", folder / "a.mp4", folder / "a.srt", options=SourceOptions(
        tracker="paper", overrides=("gate.radius_px=12", "confirmation.min_hits=3"), lag_s=0.0, report=False))
    assert clip.name == "clip" and clip.gt == folder / "clip" and clip.telemetry == folder / "clip" / "telemetry.csv"


def test_a_yaml_gives_its_sources_over_its_defaults(folder: Path) -> None:
    manifest = _touch(folder / "list.yaml", "defaults: {report: false, lag: 1}\nsources:\n  - a.mp4\n"
                                            "  - {source: b.MOV, lag: 0, set: [gate.radius_px=9]}\n")
    a, b = read_manifest(manifest)
    assert a.options == SourceOptions(report=False, lag_s=1.0)
    assert b.options == SourceOptions(report=False, lag_s=0.0, overrides=("gate.radius_px=9",))


@pytest.mark.parametrize(("text", "problem"), [
    pytest.param("source,colour\na.mp4,red\n", "list.csv:1: unknown column 'colour'", id="unknown-column"),
    pytest.param("name\nx\n", "has no 'source' column", id="no-source-column"),
    pytest.param("source\na.mp4\nmissing.mp4\n", "list.csv:3: source ", id="missing-file"),
    pytest.param("source,name\na.mp4,x\nb.MOV,x\n", "two sources are named 'x'", id="repeated-name"),
    pytest.param("source,name\na.mp4,../up\n", "cannot name a results folder", id="unsafe-name"),
    pytest.param("source,lag\na.mp4,soon\n", "lag must be a number", id="bad-number"),
    pytest.param("source,report\na.mp4,maybe\n", "report must be true or false", id="bad-flag"),
    pytest.param("source\n", "holds no source", id="empty"),
])
def test_a_bad_csv_manifest_is_refused_naming_the_file_and_row(folder: Path, text: str, problem: str) -> None:
    with pytest.raises(InputError) as err:
        read_manifest(_touch(folder / "list.csv", text))
    assert problem in str(err.value) and "\n" not in str(err.value)


def test_a_bad_option_of_a_source_is_refused_before_any_work_naming_the_source(folder: Path, tmp_path: Path) -> None:
    manifest = _touch(folder / "list.csv", "source,tracker\na.mp4,fastest\n")
    with pytest.raises(InputError, match="source a: --tracker: unknown tracker 'fastest'"):
        plan_batch(manifest, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_the_output_folder_is_new_a_batch_to_resume_or_one_to_overwrite(folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    with pytest.raises(InputError, match="holds no batch to resume"):
        plan_batch(folder, out, resume=True)
    with pytest.raises(ConfigError, match="--resume"):
        plan_batch(folder, out, resume=True, overwrite=True)
    _touch(out / "someone.txt")
    with pytest.raises(InputError, match="already holds files"):
        plan_batch(folder, out)
    with pytest.raises(InputError, match="not a crowdtrack run"):
        plan_batch(folder, out, overwrite=True)
    _touch(out / "batch.json", "{}")
    assert plan_batch(folder, out, overwrite=True).overwrite
    assert plan_batch(folder, out, resume=True).complete == frozenset()


def test_an_address_nothing_answers_at_is_refused_at_once() -> None:
    from crowdtrack.jobs._ray import _check_reachable

    with pytest.raises(ConfigError, match="--address: no Ray cluster answers at 127.0.0.1:1"):
        _check_reachable("127.0.0.1:1")
    with pytest.raises(ConfigError, match="expected auto, HOST:PORT"):
        _check_reachable("ray://head")


def test_resume_keeps_only_the_sources_done_with_the_same_inputs_and_options(folder: Path, tmp_path: Path) -> None:
    from crowdtrack.io.batch_records import write_record

    out = tmp_path / "out"
    _touch(out / "batch.json", "{}")
    sources = {s.name: s for s in plan_batch(folder, out, resume=True).sources}
    for name in ("a", "b", "clip"):
        _touch(out / name / "summary.json", "{}")
    write_record(out, "a", {"status": "done", "identity": sources["a"].identity()})
    write_record(out, "b", {"status": "failed", "identity": sources["b"].identity()})
    write_record(out, "clip", {"status": "done", "identity": sources["clip"].identity()})
    assert plan_batch(folder, out, resume=True).complete == {"a", "clip"}
    # the same batch with another option: nothing of it is complete
    assert plan_batch(folder, out, resume=True, defaults=SourceOptions(lag_s=0.0)).complete == frozenset()


def test_shipped_weights_are_named_in_a_manifest_unless_a_file_of_that_name_lies_beside_it(folder: Path) -> None:
    manifest = _touch(folder / "list.csv", "source,weights\na.mp4,fast\nb.MOV,mine.pt\n")
    _touch(folder / "mine.pt")
    fast, mine = read_manifest(manifest)
    assert fast.options.weights == Path("fast") and mine.options.weights == folder / "mine.pt"
    _touch(folder / "fast")
    assert read_manifest(manifest)[0].options.weights == folder / "fast"
