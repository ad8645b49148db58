"""`mp4fba batch`: inputs, planning, resuming, and real Dask clusters over a synthetic corpus."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mp4fba import batch
from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.cli import main
from mp4fba.cli.batch import plan_tasks, run_task, split_arguments
from mp4fba.errors import Mp4fbaError
from mp4fba.formats.bapfile import write_bap
from mp4fba.formats.fapfile import write_fap

pytest.importorskip("distributed", reason="batch needs the [batch] extra (dask[distributed])")

REPO = Path(__file__).resolve().parents[1]
BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 9 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 -45 0
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.04
"""


def _face(seed: int, frames: int = 12) -> Track:
    """A small talking face: jaw and inner lips moving with a seed-dependent phase."""
    face = FaceTrack.empty(frames)
    t = np.arange(frames)
    for fap in (3, 4, 5, 19):
        face.mask[:, fap - 1] = True
        face.values[:, fap - 1] = (200 * np.sin(t / 3 + seed + fap)).astype(np.int64)
    return Track(fps=25.0, face=face, name=f"face{seed}")


def _body(seed: int, frames: int = 10) -> Track:
    """A small body motion: two shoulders swinging."""
    body = BodyTrack.empty(frames)
    t = np.arange(frames)
    for bap in (1, 2):
        body.mask[:, bap - 1] = True
        body.values[:, bap - 1] = (20000 * np.sin(t / 4 + seed)).astype(np.int64)
    return Track(fps=30.0, body=body, name=f"body{seed}")


def _bvh(seed: int) -> str:
    """A three-frame leg swing in a CMU-like naming."""
    rows = [f"0 90 0 0 0 {seed % 7} 0 {i * 5} 0 0 {i * 10} 0" for i in range(3)]
    return BVH + "\n".join(rows) + "\n"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[Path]]:
    """About 200 small inputs: faces, bodies, BVH takes, and broken files of each kind."""
    root = tmp_path_factory.mktemp("corpus")
    made: dict[str, list[Path]] = {"fap": [], "bap": [], "bvh": [], "broken": []}
    (root / "faces").mkdir()
    (root / "bodies" / "a").mkdir(parents=True)
    (root / "bodies" / "b").mkdir(parents=True)
    (root / "takes").mkdir()
    for i in range(80):
        path = root / "faces" / f"f{i:03d}.fap"
        write_fap(_face(i), path)
        made["fap"].append(path)
    for i in range(50):
        # the same names in two folders: the outputs must keep the folders apart
        path = root / "bodies" / ("a" if i % 2 else "b") / f"b{i // 2:03d}.bap"
        write_bap(_body(i), path)
        made["bap"].append(path)
    for i in range(50):
        path = root / "takes" / f"t{i:03d}.bvh"
        path.write_text(_bvh(i))
        made["bvh"].append(path)
    broken = {
        "faces/zz_truncated.fap": (made["fap"][0].read_text()[:120]),
        "faces/zz_garbage.fap": "this is not a FAP file\n",
        "bodies/a/zz_empty.bap": "",
        "takes/zz_cut_take.bvh": _bvh(1)[:200],
        "takes/zz_binary.bvh": "\x00\x01\x02HIERARCHY",
    }
    for name, text in broken.items():
        path = root / name
        path.write_text(text)
        made["broken"].append(path)
    made["root"] = [root]
    return made


def test_split_arguments_tells_inputs_batch_options_and_job_options_apart():
    args = split_arguments(
        "encode",
        [
            "takes/",
            "-o",
            "out/",
            "--fap-quant",
            "4",
            "x.fap",
            "--report=r.json",
            "--start-codes",
            "--workers",
            "3",
            "--force",
        ],
    )
    assert args.inputs == ["takes/", "x.fap"]
    assert args.job_options == ["--fap-quant", "4", "--start-codes"]
    assert (args.output, args.report, args.workers, args.force) == ("out/", "r.json", 3, True)


@pytest.mark.parametrize(
    "rest, sentence",
    [
        (["a.fap", "--no-such-option"], "the encode command has no option --no-such-option"),
        (["-o", "out"], "name at least one input"),
        (["a.fap", "--workers", "0"], "--workers takes a whole number of at least 1"),
        (["a.fap", "-o"], "-o needs a value"),
    ],
)
def test_split_arguments_refuses_with_a_sentence(rest, sentence):
    with pytest.raises(Mp4fbaError, match=sentence):
        split_arguments("encode", rest)


def test_inputs_from_a_directory_a_glob_and_a_list_file(corpus, tmp_path):
    root = corpus["root"][0]
    from_dir = batch.collect_inputs([str(root / "faces")], (".fap",))
    assert len(from_dir) == 82
    from_glob = batch.collect_inputs([str(root / "takes" / "t00*.bvh")])
    assert [str(i.name) for i in from_glob] == [f"t00{i}.bvh" for i in range(10)]
    assert from_dir[0].name == Path("f000.fap") and from_dir[0].path == root / "faces" / "f000.fap"
    listing = tmp_path / "list.txt"
    listing.write_text(
        f"# two takes\n{root / 'takes' / 't001.bvh'}\n\n"
        f"{os.path.relpath(root / 'takes' / 't002.bvh', tmp_path)}\n"
    )
    assert [str(i.name) for i in batch.collect_inputs([f"@{listing}"])] == ["t001.bvh", "t002.bvh"]
    listing.write_text("missing.bvh\n")
    with pytest.raises(Mp4fbaError, match=r"'missing\.bvh' is not a file") as error:
        batch.collect_inputs([f"@{listing}"])
    assert error.value.line == 1
    with pytest.raises(Mp4fbaError, match="no input files found"):
        batch.collect_inputs([str(root / "faces")], (".mp4",))


def test_outputs_keep_sub_folders_and_refuse_collisions(tmp_path):
    for name in ("a/x.bvh", "b/x.bvh", "c/x.bap"):
        (tmp_path / "in" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "in" / name).write_text("")
    inputs = batch.collect_inputs([str(tmp_path / "in")], (".bvh",))
    outs = batch.output_names(inputs, tmp_path / "out", ".bap")
    assert outs == [
        (tmp_path / "out" / "a" / "x.bap").resolve(),
        (tmp_path / "out" / "b" / "x.bap").resolve(),
    ]
    # the same file names named one by one would collide: refused before anything runs
    loose = batch.collect_inputs(
        [str(tmp_path / "in" / "a" / "x.bvh"), str(tmp_path / "in" / "c" / "x.bap")]
    )
    with pytest.raises(Mp4fbaError, match="would both be written to"):
        batch.output_names(loose, tmp_path / "out", ".fba")


def test_a_task_runs_the_command_and_records_its_sentence(corpus, tmp_path):
    good, bad = corpus["fap"][0], corpus["broken"][1]
    tasks = plan_tasks(
        "encode", batch.collect_inputs([str(good), str(bad)]), tmp_path, ["--fap-quant", "2"]
    )
    done, failed = run_task(tasks[0]), run_task(tasks[1])
    assert done.status == batch.DONE and Path(done.outputs[0]).stat().st_size > 0
    assert failed.status == batch.FAILED and failed.outputs == ()
    assert "the FAP header starts with the version number" in failed.message
    assert not list(tmp_path.glob("zz_garbage*"))  # nothing partial left behind


def _report(path: Path) -> dict:
    return json.loads(path.read_text())


def test_local_cluster_over_the_corpus_then_resume_and_force(corpus, tmp_path, capsys):
    root = corpus["root"][0]
    out = tmp_path / "out"
    status = main(
        [
            "batch",
            "encode",
            str(root / "faces"),
            str(root / "bodies"),
            str(root / "takes"),
            "-o",
            str(out),
            "--fap-quant",
            "4",
            "--workers",
            "2",
            "--no-progress",
        ]
    )
    assert status == 1  # the broken inputs failed; the rest went on
    report = _report(out / "report.json")
    counts = report["summary"]
    good = len(corpus["fap"]) + len(corpus["bap"]) + len(corpus["bvh"])
    assert (counts["total"], counts["done"], counts["failed"]) == (
        good + len(corpus["broken"]),
        good,
        len(corpus["broken"]),
    )
    assert counts["workers"] == 2
    by_input = {Path(r["input"]).name: r for r in report["inputs"]}
    for path in corpus["broken"]:
        record = by_input[path.name]
        assert record["status"] == "failed" and record["message"]
        assert not list(out.rglob(path.stem + ".fba"))
    for path in corpus["fap"] + corpus["bap"] + corpus["bvh"]:
        # each input is named relative to the directory it was found in
        target = (
            out / path.relative_to(path.parents[1] if path.parent.name in "ab" else path.parent)
        ).with_suffix(".fba")
        assert target.stat().st_size > 0, target
    # every input took one worker process of the two
    assert len({r["worker"] for r in report["inputs"]}) == 2
    err = capsys.readouterr().err
    assert "zz_garbage.fap:1:1: the FAP header starts with" in err
    html = (out / "report.html").read_text()
    assert html.count("<tr class=") == counts["total"] and 'href="f000.fba"' in html

    # a second run does nothing but skip; --force redoes them
    first = (out / "f000.fba").stat().st_mtime_ns
    main(
        [
            "batch",
            "encode",
            str(root / "faces"),
            "-o",
            str(out),
            "--fap-quant",
            "4",
            "--workers",
            "1",
            "--no-progress",
        ]
    )
    again = _report(out / "report.json")["summary"]
    assert again["skipped"] == len(corpus["fap"]) and "done" not in again
    assert (out / "f000.fba").stat().st_mtime_ns == first
    main(
        [
            "batch",
            "encode",
            str(root / "faces" / "f00*.fap"),
            "-o",
            str(out),
            "--fap-quant",
            "4",
            "--workers",
            "1",
            "--no-progress",
            "--force",
        ]
    )
    assert _report(out / "report.json")["summary"]["done"] == 10
    assert (out / "f000.fba").stat().st_mtime_ns > first


def test_check_and_mux_jobs_report_problems_per_input(corpus, tmp_path):
    streams = tmp_path / "streams"
    assert (
        main(
            [
                "batch",
                "encode",
                str(corpus["fap"][0].parent / "f01*.fap"),
                "-o",
                str(streams),
                "--workers",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    (streams / "zz_cut.fba").write_bytes((streams / "f010.fba").read_bytes()[:9])
    status = main(
        [
            "batch",
            "check",
            str(streams),
            "--report",
            str(tmp_path / "check.json"),
            "--workers",
            "2",
            "--no-progress",
        ]
    )
    report = _report(tmp_path / "check.json")
    assert status == 1
    states = {Path(r["input"]).name: r["status"] for r in report["inputs"]}
    assert states.pop("zz_cut.fba") in ("problems", "failed")
    assert set(states.values()) == {"done"} and len(states) == 10
    assert (
        main(
            [
                "batch",
                "mux",
                str(streams / "f01*.fba"),
                "-o",
                str(tmp_path / "mp4"),
                "--workers",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    assert len(list((tmp_path / "mp4").glob("f01*.mp4"))) == 10


def test_render_job_puts_contact_sheets_in_the_html_report(corpus, tmp_path):
    pytest.importorskip("moderngl")
    streams, movies = tmp_path / "streams", tmp_path / "mp4"
    main(
        [
            "batch",
            "encode",
            str(corpus["fap"][0].parent / "f00[12].fap"),
            "-o",
            str(streams),
            "--workers",
            "1",
            "--no-progress",
        ]
    )
    main(["batch", "mux", str(streams), "-o", str(movies), "--workers", "1", "--no-progress"])
    status = main(
        [
            "batch",
            "render",
            str(movies),
            "-o",
            str(tmp_path / "video"),
            "--size",
            "160x120",
            "--workers",
            "2",
            "--no-progress",
        ]
    )
    assert status == 0
    for name in ("f001", "f002"):
        assert (tmp_path / "video" / f"{name}.mp4").stat().st_size > 0
        assert (tmp_path / "video" / f"{name}.sheet.png").read_bytes()[:4] == b"\x89PNG"
    page = (tmp_path / "video" / "report.html").read_text()
    assert page.count('<img src="f00') == 2 and 'href="f001.sheet.png"' in page


def test_usage_errors_stop_before_any_worker(corpus, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["batch", "encode", str(corpus["fap"][0]), "-o", str(tmp_path), "--fap-quant", "many"])
    assert stop.value.code == 2
    assert "invalid int value: 'many'" in capsys.readouterr().err
    assert main(["batch", "encode", str(tmp_path / "none"), "-o", str(tmp_path)]) == 1
    (tmp_path / "file").write_text("")
    assert main(["batch", "encode", str(corpus["fap"][0]), "-o", str(tmp_path / "file")]) == 1
    assert "writes its outputs into a directory" in capsys.readouterr().err


@pytest.fixture
def scheduler(tmp_path):
    """A dask scheduler and one worker in their own processes on loopback."""
    file = tmp_path / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    common = ["--no-dashboard"]
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--scheduler-file",
                str(file),
                *common,
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert file.exists(), "the scheduler did not start within 60 s"
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "distributed.cli.dask_worker",
                    address,
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    *common,
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        from dask.distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


def test_an_existing_scheduler_runs_the_job(corpus, tmp_path, scheduler):
    inputs = corpus["bvh"][:20] + [corpus["broken"][3]]
    listing = tmp_path / "takes.txt"
    listing.write_text("".join(f"{p}\n" for p in inputs))
    status = main(
        [
            "batch",
            "bvh",
            f"@{listing}",
            "-o",
            str(tmp_path / "out"),
            "--scheduler",
            scheduler,
            "--no-progress",
        ]
    )
    report = _report(tmp_path / "out" / "report.json")
    assert status == 1
    assert report["summary"]["done"] == 20 and report["summary"]["failed"] == 1
    assert report["summary"]["workers"] == 1
    assert all((tmp_path / "out" / p.with_suffix(".bap").name).exists() for p in inputs[:20])


def test_an_unreachable_scheduler_is_one_sentence(corpus, tmp_path, capsys):
    status = main(
        [
            "batch",
            "bvh",
            str(corpus["bvh"][0]),
            "-o",
            str(tmp_path),
            "--scheduler",
            "tcp://127.0.0.1:9",
            "--no-progress",
        ]
    )
    assert status == 1
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in capsys.readouterr().err


def test_export_job_writes_a_valid_glb_per_scene(tmp_path):
    pytest.importorskip("pygltflib", reason="export needs the [export] extra")
    from mp4fba.export.gltf import glb_json

    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for name in ("face_fdp.xmt", "body_bdp.xmt"):
        (scenes / name).write_bytes((REPO / "examples" / name).read_bytes())
    (scenes / "zz_broken.xmt").write_text("<XMT-A><Body><Replace>")
    status = main(
        [
            "batch",
            "export",
            str(scenes),
            "-o",
            str(tmp_path / "glb"),
            "--workers",
            "2",
            "--no-progress",
        ]
    )
    report = _report(tmp_path / "glb" / "report.json")
    assert status == 1 and report["summary"]["done"] == 2 and report["summary"]["failed"] == 1
    for name in ("face_fdp", "body_bdp"):
        gltf = glb_json((tmp_path / "glb" / f"{name}.glb").read_bytes())
        assert gltf["asset"]["version"] == "2.0" and gltf["meshes"]
    broken = next(r for r in report["inputs"] if r["input"].endswith("zz_broken.xmt"))
    assert "zz_broken.xmt" in broken["message"] or "line" in broken["message"]
