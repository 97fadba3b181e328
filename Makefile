# ego2hands_ros: `make setup` then `make test`; `make demo` runs the main job.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: setup test test-fast demo bench sample-bag clean help

help:
	@echo "make setup   - create $(VENV) and install everything (ROS 2 wheels, torch, opencv, mediapipe, the project + its messages)"
	@echo "make test    - run the whole test suite"
	@echo "make demo    - play the sample bag through the four nodes, record the outputs, evaluate"
	@echo "make bench   - run the quick benchmarks"

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip setuptools wheel

setup: $(PY)
	$(PIP) install -r requirements.txt
	$(PIP) install --no-deps -r requirements-nodeps.txt
	$(PIP) install --no-build-isolation --no-deps -e .
	$(PY) -c "import rclpy, torch, cv2, mediapipe, ego2hands_msgs.msg, ego2hands_ros; print('ego2hands_ros setup OK')"

test:
	$(PY) -m pytest -q

test-fast:
	$(PY) -m pytest -q -m "not slow"

demo:
	$(VENV)/bin/ego2hands demo

bench:
	$(VENV)/bin/ego2hands bench transport --quick
	$(VENV)/bin/ego2hands bench manofit --quick
	$(VENV)/bin/ego2hands bench vision
	$(VENV)/bin/ego2hands bench pipeline --quick

sample-bag:
	$(PY) bags/make_sample_bag.py

clean:
	rm -rf build *.egg-info .pytest_cache
