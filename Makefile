# ego2hands_ros: `make setup` then `make test`; `make demo` runs the main job.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: setup setup-browser test test-fast demo bench sample-bag clean help

help:
	@echo "make setup   - create $(VENV) and install everything (ROS 2 wheels, torch, opencv, mediapipe, the project + its messages)"
	@echo "make setup-browser - Debian's chromium + chromium-driver for the annotation tool's browser test (run by setup)"
	@echo "make test    - run the whole test suite"
	@echo "make demo    - play the real and the synthetic sample bags through the four nodes, record, evaluate"
	@echo "make bench   - run the quick benchmarks"

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip setuptools wheel

setup: $(PY) setup-browser
	$(PIP) install -r requirements.txt
	$(PIP) install --no-deps -r requirements-nodeps.txt
	$(PIP) install --no-build-isolation --no-deps -e .
	$(PY) -c "import rclpy, torch, cv2, mediapipe, ego2hands_msgs.msg, ego2hands_ros; print('ego2hands_ros setup OK')"

# The annotation tool's end-to-end test drives a real headless Chromium (test/test_annotate_browser.py skips
# without it). Installed here when we are root with apt-get; otherwise the command is printed.
BROWSER_PKGS := chromium chromium-driver
setup-browser:
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then \
		echo "chromium + chromedriver present"; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		DEBIAN_FRONTEND=noninteractive apt-get install -y $(BROWSER_PKGS) || \
		{ apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y $(BROWSER_PKGS); } || \
		echo "note: could not install $(BROWSER_PKGS): the browser test will be skipped"; \
	else \
		echo "note: the browser test needs chromium; install it with: sudo apt-get install $(BROWSER_PKGS)"; \
	fi

test:
	$(PY) -m pytest -q

test-fast:
	$(PY) -m pytest -q -m "not slow"

demo:
	$(VENV)/bin/ego2hands demo
	$(VENV)/bin/ego2hands demo --bag bags/sample

bench:
	$(VENV)/bin/ego2hands bench transport --quick
	$(VENV)/bin/ego2hands bench manofit --quick
	$(VENV)/bin/ego2hands bench vision
	$(VENV)/bin/ego2hands bench pipeline --quick

sample-bag:
	$(PY) bags/make_sample_bag.py
	$(PY) bags/make_holoassist_bag.py

clean:
	rm -rf build *.egg-info .pytest_cache
