"""The app's log file: what it logs and what nobody caught, in any thread, rotated."""

from __future__ import annotations

import logging
import sys
import threading

import pytest

from spectrogui.log_file import LOG_NAME, install_log_file


@pytest.fixture
def log_home(tmp_path):
    uninstall = install_log_file(tmp_path)
    yield tmp_path
    uninstall()


def test_log_messages_go_to_the_log_file_in_the_home(log_home):
    logging.getLogger("spectrogui.test").info("recording to demo.sgsession")
    text = (log_home / LOG_NAME).read_text()
    assert "INFO" in text and "recording to demo.sgsession" in text


def test_an_uncaught_exception_is_written_with_its_traceback(tmp_path, monkeypatch):
    chained = []
    monkeypatch.setattr(sys, "excepthook", lambda *exc: chained.append(exc[0]))
    uninstall = install_log_file(tmp_path)
    try:
        raise ValueError("the spectrometer said no")
    except ValueError:
        sys.excepthook(*sys.exc_info())  # what Python does with an uncaught exception
    finally:
        uninstall()
    text = (tmp_path / LOG_NAME).read_text()
    assert "uncaught exception" in text and "ValueError: the spectrometer said no" in text
    assert "Traceback" in text
    assert chained == [ValueError]  # the previous hook still runs


def test_an_exception_in_a_thread_is_written_with_the_thread_name(tmp_path, monkeypatch):
    chained = []
    monkeypatch.setattr(threading, "excepthook", lambda args: chained.append(args.exc_type))
    uninstall = install_log_file(tmp_path)
    try:

        def boom():
            raise RuntimeError("reader thread died")

        t = threading.Thread(target=boom, name="spectrometer reader")
        t.start()
        t.join()
    finally:
        uninstall()
    text = (tmp_path / LOG_NAME).read_text()
    assert "uncaught exception in thread spectrometer reader" in text
    assert "RuntimeError: reader thread died" in text
    assert chained == [RuntimeError]  # the previous hook still runs


def test_uninstall_restores_the_hooks_and_stops_writing(tmp_path):
    before = (sys.excepthook, threading.excepthook)
    uninstall = install_log_file(tmp_path)
    assert sys.excepthook is not before[0]
    uninstall()
    assert (sys.excepthook, threading.excepthook) == before
    logging.getLogger("spectrogui.test").warning("after uninstall")
    assert "after uninstall" not in (tmp_path / LOG_NAME).read_text()


def test_the_log_rotates_and_keeps_three_old_files(tmp_path, monkeypatch):
    monkeypatch.setattr("spectrogui.log_file.MAX_BYTES", 2000)
    uninstall = install_log_file(tmp_path)
    try:
        for i in range(200):
            logging.getLogger("spectrogui.test").info("line %d %s", i, "x" * 40)
    finally:
        uninstall()
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [LOG_NAME, f"{LOG_NAME}.1", f"{LOG_NAME}.2", f"{LOG_NAME}.3"]
    assert "line 199" in (tmp_path / LOG_NAME).read_text()


def test_a_home_that_cannot_be_written_is_reported_not_raised(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    uninstall = install_log_file(blocker / "home")
    uninstall()
    assert "no log file" in capsys.readouterr().err
