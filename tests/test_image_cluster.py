"""Image batches on a Dask cluster: the same files as on threads, byte for byte, failures
gathered the same way, a rerun resumed; and a plain error without Dask."""

from __future__ import annotations

import sys
from pathlib import Path

import distributed
import numpy as np
import pytest
from distributed import Client, LocalCluster, get_task_stream

import lensdist as ld
from lensdist.cli import main
from lensdist.image.batch import ImageTask
from lensdist.image.cluster import INSTALL_HINT, run_on_client

W, H = 64, 48
CAM = ld.Camera((W, H), 60.0, 60.0, 31.5, 23.5, model=ld.Brown(k=[-0.25, 0.05]), name="small")


def make_images(folder: Path) -> None:
    folder.mkdir()
    rng = np.random.default_rng(7)
    for i in range(4):
        ld.write_image(folder / f"p{i}.png", rng.integers(0, 256, (H, W, 3), dtype=np.uint8))
    ld.write_image(folder / "q.jpg", rng.integers(0, 256, (H, W), dtype=np.uint8))
    ld.write_image(folder / "t.tif", rng.random((H, W, 3)).astype(np.float32))
    (folder / "broken.png").write_bytes((folder / "p0.png").read_bytes()[:100])


def contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def client():
    with (
        LocalCluster(
            n_workers=2,
            processes=True,
            threads_per_worker=1,
            dashboard_address=None,
            silence_logs=40,  # logging.ERROR: worker start-up chatter is not the test's
        ) as cluster,
        Client(cluster) as c,
    ):
        yield c


def test_cluster_writes_the_local_files(client, tmp_path):
    make_images(tmp_path / "in")
    local = ld.undistort_images(tmp_path / "in", CAM, tmp_path / "local", jobs=2)
    with get_task_stream(client) as stream:
        far = ld.undistort_images(tmp_path / "in", CAM, tmp_path / "far", client=client)
    assert contents(tmp_path / "far") == contents(tmp_path / "local")
    assert len(far.written) == 6 and [Path(p).name for p, _ in far.failed] == ["broken.png"]
    assert Path(far.failed[0][0]) == tmp_path / "in" / "broken.png"
    assert "cannot decode" in far.failed[0][1]
    assert local.failed[0][1].split(": ", 1)[1] == far.failed[0][1].split(": ", 1)[1]
    # One task per image, spread over both workers.
    tasks = [t for t in stream.data if t["key"].startswith("process_image")]
    assert len(tasks) == 7 and len({t["worker"] for t in tasks}) == 2
    again = ld.undistort_images(tmp_path / "in", CAM, tmp_path / "far", client=client)
    assert len(again.skipped) == 6 and not again.written and len(again.failed) == 1


def test_cluster_distort_images(client, tmp_path):
    make_images(tmp_path / "in")
    ld.distort_images(tmp_path / "in", CAM, tmp_path / "local", jobs=1)
    ld.distort_images(tmp_path / "in", CAM, tmp_path / "far", client=client)
    assert contents(tmp_path / "far") == contents(tmp_path / "local")


def test_cli_scheduler(client, tmp_path, capsys):
    make_images(tmp_path / "in")
    ld.write(CAM, tmp_path / "cam.yml")
    address = client.scheduler.address
    rc = main(
        [
            "undistort-images",
            str(tmp_path / "cam.yml"),
            str(tmp_path / "in"),
            "-o",
            str(tmp_path / "out"),
            "--scheduler",
            address,
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 3 and "written 6, skipped 0, failed 1 of 7" in err[-1]
    assert [line for line in err if "failed: " in line and "broken.png" in line]


def test_lost_task_is_a_failed_image(monkeypatch):
    """A future that errors on the cluster (not in the task: a dead worker, a cancel) is a
    failed image, named, and the others are gathered."""

    class Future:
        def __init__(self, key, ok):
            self.key, self.ok = key, ok

        def result(self):
            if not self.ok:
                raise RuntimeError("worker died")
            return "done"

        def release(self):
            pass

    class FakeClient:
        def map(self, fn, tasks, pure):
            return [Future(i, i != 1) for i in range(len(tasks))]

        def cancel(self, futures):
            pass

    tasks = [ImageTask(f"/x/{i}.png", f"/y/{i}.png", CAM, CAM.pinhole(), True) for i in range(3)]
    got = {}
    monkeypatch.setattr(distributed, "as_completed", iter)  # the fakes are complete already
    run_on_client(FakeClient(), tasks, lambda i, o: got.__setitem__(i, o))
    assert got[0] == "done" and got[2] == "done"
    assert got[1].status == "failed" and "/x/1.png" in got[1].error
    assert "worker died" in got[1].error


def test_without_dask_the_error_says_what_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed → ImportError
    (tmp_path / "a.png").write_bytes(b"")  # an input that is there (a missing one is refused)
    with pytest.raises(ImportError, match="lensdist\\[dask\\]"):
        ld.undistort_images([tmp_path / "a.png"], CAM, tmp_path / "out", client=object())
    args = ["undistort-images", "x.yml", "a.png", "-o", str(tmp_path)]
    rc = main([*args, "--scheduler", "tcp://h:1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and INSTALL_HINT in err[0]
