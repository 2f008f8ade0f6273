# The two commands: `make run` and `make test`. Both create .venv on first use.
# The first Python 3.10-3.12 that actually runs (pyenv shims exist for versions not enabled).
PYTHON ?= $(shell for p in python3.11 python3.12 python3.10 python3; do \
  $$p -c 'import sys; sys.exit(not (3, 10) <= sys.version_info[:2] <= (3, 12))' 2>/dev/null \
  && { echo $$p; break; }; done)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: run test lint bench screenshot clean system-deps test-deps bundle bundle-test

$(STAMP): pyproject.toml
	@test -n "$(PYTHON)" || { echo "Python 3.10, 3.11 or 3.12 is needed (ur-rtde has no wheels beyond 3.12)."; exit 1; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

# Qt's desktop (xcb) plugin needs a few X libraries that minimal systems lack.
system-deps:
	@sh packaging/system-deps.sh

run: $(STAMP) system-deps
	@[ -n "$${DISPLAY:-}$${WAYLAND_DISPLAY:-}$${QT_QPA_PLATFORM:-}" ] || \
	  echo "No display found (DISPLAY is empty): run this on a desktop, or try 'xvfb-run make run'."
	$(PY) -m spectrogui $(ARGS)

# Test processes (pytest-xdist): four on two cores, as most tests wait on simulated or
# emulated devices (with two, the suite kept the two cores about 40 % busy), so more
# overlap the waits (idle 2-core machine: 5 min 10 s with three, 4 min 37 s with four);
# TEST_WORKERS=2 on a smaller machine. Tests sharing a module or
# session fixture (a trained model, an emulator) stay in one process, the others spread
# (tests/conftest.py). PYTHONDONTWRITEBYTECODE is cleared so the many child processes
# (`spectrogui record`, emulators) reuse compiled bytecode instead of compiling the
# package each time. PYTEST_ARGS="-n 0" runs everything in one process.
TEST_WORKERS ?= 4
test: $(STAMP) lint
	QT_QPA_PLATFORM=offscreen PYTHONDONTWRITEBYTECODE= $(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup $(PYTEST_ARGS)

# Style (ruff) and layer rules (import-linter contracts in pyproject.toml).
lint: $(STAMP)
	$(VENV)/bin/ruff check spectrogui tests bench packaging
	$(VENV)/bin/ruff format --check spectrogui tests bench packaging
	$(VENV)/bin/lint-imports

# Xvfb, xwininfo, desktop-file-validate for the desktop-entry and bundle tests.
test-deps:
	@sh packaging/test-deps.sh

# The one-folder app for PCs without Python: dist/spectrogui/spectrogui (PyInstaller). It is
# built from the wheel (installed into build/bundle/site), so it holds what the wheel ships.
BUNDLE_TOOLS := $(VENV)/.bundle-tools
$(BUNDLE_TOOLS): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bundle]'
	@touch $(BUNDLE_TOOLS)

bundle: $(BUNDLE_TOOLS) system-deps
	rm -rf build/bundle/wheel build/bundle/site dist/spectrogui
	@mkdir -p build/bundle
	$(PY) -m build --no-isolation --outdir build/bundle/wheel . >build/bundle-wheel.log 2>&1 \
	  || { cat build/bundle-wheel.log; exit 1; }
	$(PY) -m pip install --quiet --no-deps --no-index --target build/bundle/site build/bundle/wheel/spectrogui-*.whl
	PYTHONPATH=build/bundle/site SPECTROGUI_SITE=build/bundle/site $(VENV)/bin/pyinstaller \
	  --noconfirm --log-level WARN --distpath dist --workpath build/bundle/work packaging/spectrogui.spec
	@du -sh dist/spectrogui

# Starts the bundle under Xvfb: --version, its window, its ur_rtde worker; builds the sdist
# and wheel and runs them from a fresh venv (a few minutes with the build; not part of
# `make test`; CI runs both: .ci/run).
bundle-test: bundle test-deps
	$(PY) -m pytest -m bundle -p no:cacheprovider $(PYTEST_ARGS) tests/test_bundle.py tests/test_wheel_install.py

bench: $(STAMP)
	QT_QPA_PLATFORM=offscreen $(PY) bench/acquisition.py

# The user guide's pictures (docs/guide/*.png, docs/screenshot.png) at 1366x768, under Xvfb
# when it is installed (make test-deps), offscreen otherwise; a few minutes.
screenshot: $(STAMP)
	$(PY) packaging/screenshot.py docs/guide

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache
