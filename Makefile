# Convenience entry points; each installs missing Debian packages first, then uses the CMake presets.
PRESET ?= release
BUILD := build/$(PRESET)

.PHONY: deps build python render test bench bench-python asan fuzz clean

deps:
	scripts/install-deps

build: deps
	cmake --preset $(PRESET) >/dev/null
	cmake --build --preset $(PRESET)

# Renders the default scene into out/ (id.png, depth.png, normal.png).
render: build
	$(BUILD)/raycast render -o out --stats

# Builds the Python package into the project's .venv (pip install . without build isolation).
python: deps
	scripts/python-build $(PRESET)

# Runs every test, C++ (ctest) and Python (pytest); the last line counts them all.
test: build python
	scripts/run-tests $(PRESET)

# The benchmark: generated scenes at 1920x1080, raycast against Embree 3 (a table and a JSON file).
bench: build
	$(BUILD)/raycast_bench --json $(BUILD)/raycast_bench.json

# The Python benchmark: raycast's package against Open3D, Mitsuba 3, embreex and trimesh,
# in its own environment (build/bench-venv); a table and build/bench-python/bench_python.json.
# BENCH_PYTHON_ARGS passes options (bench/python/bench_python.py --help).
bench-python: deps
	$$(bench/python/setup-env) bench/python/bench_python.py $(BENCH_PYTHON_ARGS)

# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer.
asan: deps
	cmake --preset asan >/dev/null
	cmake --build --preset asan
	ctest --preset asan

# Every libFuzzer target for FUZZ_SECONDS each (clang, ASan + UBSan).
FUZZ_SECONDS ?= 60
fuzz: deps
	scripts/fuzz $(FUZZ_SECONDS)

clean:
	rm -rf build out
