"""The editor's File folder (lab/ui/world_files.py, lab/ui/uploads.py): names inside the lab's
worlds folder only, no overwrite without "Overwrite", a real download named as the world is, an
upload capped at 1 MB, and a refused upload that changes nothing and shows only its error."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from lab.sim import World
from lab.ui.app import LabApp
from tests.ui.helpers import wait_for
from tests.ui.wire import WireClient

TRAVERSALS = [
    "worlds/../../../elsewhere/sub/a.json",
    "../a.json",
    "sub/a.json",
    "/tmp/a.json",
    "~/a.json",
    "..json",
    "a\\b.json",
    "",
]


@pytest.mark.parametrize("name", TRAVERSALS)
def test_save_and_load_refuse_anything_but_a_name(app: LabApp, tmp_path: Path, notes, name):
    before = {p for p in tmp_path.rglob("*")}
    app.editor.file.value = name
    app.editor.save_button.value = True
    assert notes[-1][0] == "Save world" and "is not a world name" in notes[-1][1]
    app.editor.load_button.value = True
    assert notes[-1][0] == "Load world" and "is not a world name" in notes[-1][1]
    assert {p for p in tmp_path.rglob("*")} == before  # no folder made, no file written
    assert not Path("/tmp/a.json").exists() or name != "/tmp/a.json"


def test_save_never_overwrites_without_overwrite(app: LabApp, tmp_path: Path, notes) -> None:
    worlds = tmp_path / "worlds"
    app.editor.file.value = "mine.json"
    app.editor.save_button.value = True
    first = (worlds / "mine.json").read_text()
    app.editor.add_at("circle", 0.5, 0.5)
    app.editor.save_button.value = True
    assert "exists; tick 'Overwrite'" in notes[-1][1]
    assert (worlds / "mine.json").read_text() == first
    app.editor.overwrite.value = True
    app.editor.save_button.value = True
    assert (worlds / "mine.json").read_text() != first
    assert app.editor.overwrite.value is False  # one explicit overwrite per tick
    assert [p.name for p in worlds.iterdir()] == ["mine.json"]  # no temp file left


def test_symlinks_out_of_the_folder_are_refused(app: LabApp, tmp_path: Path, notes) -> None:
    worlds, outside = tmp_path / "worlds", tmp_path / "meta.json"
    worlds.mkdir()
    outside.write_text(json.dumps({"id": "secret-run", "token": "abc"}))
    os.symlink(outside, worlds / "link.json")
    app.editor.file.value = "link.json"
    app.editor.load_button.value = True
    assert "symbolic link" in notes[-1][1] and "secret" not in notes[-1][1]
    app.editor.overwrite.value = True
    app.editor.save_button.value = True
    assert "symbolic link" in notes[-1][1]
    assert json.loads(outside.read_text())["id"] == "secret-run"  # untouched


def test_a_bad_file_is_named_and_nothing_changes(app: LabApp, tmp_path: Path, notes) -> None:
    worlds = tmp_path / "worlds"
    worlds.mkdir()
    (worlds / "bad.json").write_text(json.dumps({"arena": {"width": -1, "height": 2}}))
    (worlds / "binary.json").write_bytes(b"\xff\xfe\x00")
    before = app.doc.data
    for name, why in (("bad", "arena.width: must be > 0"), ("binary", "not UTF-8")):
        app.editor.file.value = name
        app.editor.load_button.value = True
        assert notes[-1][1] == f"{worlds / (name + '.json')}: {why}" or why in notes[-1][1]
        assert app.doc.data == before


def _upload(page: WireClient, app: LabApp, name: str, content: bytes, transfer: str) -> None:
    """What a browser sends for an upload on the editor's button (viser 1.1's transfer)."""
    button = app.editor.upload_button._impl.uuid
    parts = [content[i : i + 512 * 1024] for i in range(0, len(content), 512 * 1024)]
    page.send({"type": "FileTransferStartUpload", "source_component_uuid": button,
               "transfer_uuid": transfer, "filename": name, "mime_type": "application/json",
               "size_bytes": len(content), "part_count": len(parts)})  # fmt: skip
    for i, part in enumerate(parts):
        page.send({"type": "FileTransferPart", "source_component_uuid": button,
                   "transfer_uuid": transfer, "part_index": i, "content": part})  # fmt: skip


def _notes(page: WireClient) -> list[dict]:
    return [m for _, m in page.messages if "Notification" in m["type"]]


def test_a_refused_upload_shows_only_its_error_and_keeps_the_selection(app: LabApp) -> None:
    url = f"http://127.0.0.1:{app.server.get_port()}"
    with WireClient(url, record=True) as page:
        wait_for(lambda: app.server.get_clients(), 10, "the page")
        app.editor.select("obstacle:0")
        before = app.doc.data
        _upload(page, app, "bad.json", b'{"arena": {"width": -1, "height": 1}}', "t-bad")
        page.wait_for(lambda: any(m["type"] == "RemoveNotificationMessage" for m in
                                  _notes(page)), 10, "the upload toast removed")  # fmt: skip
        removed = [m["uuid"] for m in _notes(page) if m["type"] == "RemoveNotificationMessage"]
        assert removed == ["upload-t-bad"]  # the browser's own "File uploaded successfully."
        page.wait_for(lambda: any(m.get("props", {}).get("color") == "red" for m in _notes(page)),
                      10, "the red error")  # fmt: skip
        (error,) = [m["props"] for m in _notes(page) if m.get("props", {}).get("color") == "red"]
        assert "bad.json: arena.width: must be > 0" in error["body"]
        assert app.editor.selected == "obstacle:0" and app.doc.data == before

        big = json.dumps({**World.preset("empty").to_dict(), "name": "x" * 1_100_000}).encode()
        _upload(page, app, "big.json", big, "t-big")
        page.wait_for(lambda: sum(m.get("props", {}).get("color") == "red" for m in _notes(page))
                      == 2, 20, "the size error")  # fmt: skip
        errors = [m["props"]["body"] for m in _notes(page) if m.get("props", {}).get("color")]
        assert "big.json: world files are limited to 1000 kB" in errors[-1]

        good = World.preset("escape").to_json().encode()
        _upload(page, app, "ok.json", good, "t-ok")
        # The doc holds the new world a moment before the upload handler clears the selection.
        wait_for(lambda: app.doc.data["name"] == "escape" and app.editor.selected is None, 10,
                 "the uploaded world, nothing selected")  # fmt: skip
        page.pump(0.5)
        removed = [m["uuid"] for m in _notes(page) if m["type"] == "RemoveNotificationMessage"]
        assert removed == ["upload-t-bad", "upload-t-big"]  # a good upload keeps its toast


def test_download_is_a_real_download_named_as_the_world(app: LabApp) -> None:
    url = f"http://127.0.0.1:{app.server.get_port()}"
    with WireClient(url, record=True) as page:
        page.wait_for(lambda: any(e.get("label") == "Download JSON" for e in page.gui.values()),
                      10, "the panel")  # fmt: skip

        def download() -> dict:
            page.messages.clear()
            page.click("Download JSON")
            page.wait_for(lambda: any(m["type"] == "FileTransferStartDownload"
                                      for _, m in page.messages), 10, "the download")  # fmt: skip
            return next(m for _, m in page.messages if m["type"] == "FileTransferStartDownload")

        start = download()
        assert start["filename"] == "cluttered.json" and start["save_immediately"] is True
        app.editor.add_at("circle", 0.5, 0.5)  # now "custom"
        assert app.editor.preset.value == "custom"
        assert download()["filename"] == "custom.json"
